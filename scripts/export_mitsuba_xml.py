#!/usr/bin/env python3
"""hybridgi JSON scene -> Mitsuba 3 XML, for the subset the media examples use, so that Mitsuba and hybridgi
(`hybridgi.load_file` of the XML) render the very same file while the JSON stays the one source of truth.

Writes bench/scenes/media/smoke_room.xml and aquarium.xml from the built-in scenes' JSON
(src/hybridgi/scenes/); tests/test_media_examples.py fails when a committed XML is stale.

    /work/main/.venv/bin/python scripts/export_mitsuba_xml.py [--check]

Subset: perspective camera (look_at / translate / rotate / scale / matrix transforms, box filter), the
`volpath` and `path` integrators, `diffuse` materials and one-component `null` / `dielectric` bsdfs, the
rectangle, cube, sphere and mesh-file kernels, area emitters, homogeneous media and heterogeneous media
with a `.vol` density (filling the file's box: Mitsuba's `use_grid_bbox`) under a grey sigma_t, isotropic
and Henyey-Greenstein phase functions, nodes' interior/exterior and the camera's medium. Anything else is
a ValueError naming the JSON field.
"""
import argparse
import json
import os
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

ROOT = Path(__file__).resolve().parents[1]
EXPORTS = {"smoke_room": ROOT / "src/hybridgi/scenes/smoke_room.json",
           "aquarium": ROOT / "src/hybridgi/scenes/aquarium.json"}
OUT_DIR = ROOT / "bench/scenes/media"
SPP = 64  # the sensor's sample_count (the CLI's default spp); the bench passes its own


def _num(x) -> str:
    return repr(float(x)) if not float(x).is_integer() else str(int(x)) if abs(x) < 1e15 else repr(float(x))


def _vec(v) -> str:
    return ", ".join(_num(x) for x in v)


def _rgb(name, v) -> str:
    v = [v] * 3 if isinstance(v, (int, float)) else v
    return f'<rgb name="{name}" value="{_vec(v)}"/>'


def _transform(ops, where, name="to_world", ind="    ") -> list[str]:
    """JSON ops compose as M = op_1 op_2 ... op_n (the first is outermost); Mitsuba XML applies each op
    after the previous ones (M = op_n ... op_1), so the list is written reversed."""
    if not ops:
        return []
    if isinstance(ops, dict):
        ops = [ops]
    out = [f'{ind}<transform name="{name}">']
    for op in reversed(ops):
        (k, v), = op.items()
        if k == "translate":
            out.append(f'{ind}    <translate x="{_num(v[0])}" y="{_num(v[1])}" z="{_num(v[2])}"/>')
        elif k == "scale":
            v = [v] * 3 if isinstance(v, (int, float)) else v
            out.append(f'{ind}    <scale x="{_num(v[0])}" y="{_num(v[1])}" z="{_num(v[2])}"/>')
        elif k == "rotate":
            a = v["axis"]
            out.append(f'{ind}    <rotate x="{_num(a[0])}" y="{_num(a[1])}" z="{_num(a[2])}" angle="{_num(v["angle"])}"/>')
        elif k == "look_at":
            up = f' up="{_vec(v["up"])}"' if "up" in v else ""
            out.append(f'{ind}    <lookat origin="{_vec(v["origin"])}" target="{_vec(v["target"])}"{up}/>')
        elif k == "matrix":
            flat = [x for row in v for x in row] if isinstance(v[0], (list, tuple)) else v
            out.append(f'{ind}    <matrix value="{" ".join(_num(x) for x in flat)}"/>')
        else:
            raise ValueError(f"{where}: transform op {k!r} is not exported")
    out.append(f"{ind}</transform>")
    return out


def _phase(ph, where, ind) -> list[str]:
    t = ph.get("type", "isotropic")
    if t == "isotropic":
        return [f'{ind}<phase type="isotropic"/>']
    if t == "henyey_greenstein":
        return [f'{ind}<phase type="hg">', f'{ind}    <float name="g" value="{_num(ph.get("g", 0.0))}"/>',
                f"{ind}</phase>"]
    raise ValueError(f"{where}.phase: type {t!r} has no Mitsuba translator here")


def json_to_xml(json_path: Path, xml_dir: Path) -> str:
    """The XML text for json_path, with file references relative to xml_dir (where it will be written)."""
    return json_to_xml_dict(json.loads(Path(json_path).read_text()), json_path, xml_dir)


def json_to_xml_dict(j: dict, json_path: Path, xml_dir: Path) -> str:
    """json_to_xml of the scene dict j read from json_path (its files are relative to json_path's folder)."""
    json_path = Path(json_path)

    def rel(f):
        return os.path.relpath((json_path.parent / f).resolve(), Path(xml_dir).resolve())

    src = os.path.relpath(json_path.resolve(), ROOT)
    L = [f"<!-- Generated from {src} by scripts/export_mitsuba_xml.py: edit the JSON and rerun the script.",
         "     Rendered by Mitsuba 3 and by hybridgi.load_file in bench/bench_volpath.py. -->",
         '<scene version="3.0.0">',
         f'    <default name="spp" value="{SPP}"/>',
         f'    <default name="width" value="{j.get("camera", {}).get("width", 256)}"/>',
         f'    <default name="height" value="{j.get("camera", {}).get("height", 256)}"/>']
    it = j.get("integrator", {})
    t = it.get("type", "path")
    if t not in ("volpath", "path"):
        raise ValueError(f"$.integrator.type: {t!r} is not exported")
    L += [f'    <integrator type="{t}">', f'        <integer name="max_depth" value="{it.get("max_depth", 8)}"/>',
          f'        <integer name="rr_depth" value="{it.get("rr_depth", 5)}"/>']
    if it.get("hide_emitters"):
        L.append('        <boolean name="hide_emitters" value="true"/>')
    L += ["    </integrator>", ""]

    for name, m in j.get("media", {}).items():
        w = f"$.media.{name}"
        mt = m["type"]
        L.append(f'    <medium type="{mt}" id={quoteattr(name)}>')
        scale = float(m.get("scale", 1.0))
        if mt == "homogeneous":
            L.append("        " + _rgb("sigma_t", m.get("sigma_t", 1.0)))
        elif mt == "heterogeneous":
            if not isinstance(m.get("density"), str) or "to_world" in m:
                raise ValueError(f"{w}: only a .vol density filling its file's box is exported")
            st = m.get("sigma_t", 1.0)
            if not isinstance(st, (int, float)):
                raise ValueError(f"{w}.sigma_t: a grid's sigma_t must be grey to export (Mitsuba scales "
                                 "a grid by one float)")
            scale *= st  # sigma_t(x) = scale * sigma_t * density(x)
            L += ['        <volume name="sigma_t" type="gridvolume">',
                  f'            <string name="filename" value={quoteattr(rel(m["density"]))}/>',
                  '            <boolean name="use_grid_bbox" value="true"/>', "        </volume>"]
        else:
            raise ValueError(f"{w}.type: {mt!r} is not exported")
        if "sigma_s" in m or not isinstance(m.get("albedo", 0.75), (int, float, list)):
            raise ValueError(f"{w}: give albedo as a colour to export")
        L.append("        " + _rgb("albedo", m.get("albedo", 0.75)))
        L.append(f'        <float name="scale" value="{_num(scale)}"/>')
        if m.get("emission", 0) not in (0, [0, 0, 0]):
            raise ValueError(f"{w}.emission: not exported")
        L += _phase(m.get("phase", {}), w, "        ")
        L += ["    </medium>", ""]

    cam = j.get("camera", {})
    L += ['    <sensor type="perspective">', f'        <float name="fov" value="{_num(cam.get("fov", 39.3077))}"/>',
          f'        <string name="fov_axis" value="{cam.get("fov_axis", "smaller")}"/>']
    L += _transform(cam.get("to_world"), "$.camera.to_world", ind="        ")
    if "medium" in cam:
        L.append(f'        <ref id={quoteattr(cam["medium"])}/>')
    if cam.get("filter", "box") != "box":
        raise ValueError("$.camera.filter: only the box filter is exported")
    L += ['        <sampler type="independent">', f'            <integer name="sample_count" value="$spp"/>',
          "        </sampler>", '        <film type="hdrfilm">',
          '            <integer name="width" value="$width"/>',
          '            <integer name="height" value="$height"/>',
          '            <rfilter type="box"/>', "        </film>", "    </sensor>", ""]

    for name, m in j.get("materials", {}).items():
        w = f"$.materials.{name}"
        if m.get("type", "diffuse") == "diffuse":
            body = [f'<bsdf type="diffuse">', "    " + _rgb("reflectance", m.get("reflectance", 0.5)), "</bsdf>"]
        else:
            comps = m.get("components", [])
            c = comps[0] if len(comps) == 1 else {}
            if c.get("type") == "null":
                body = ['<bsdf type="null"/>']
            elif c.get("type") == "dielectric" and c.get("weight", 1) in (1, [1, 1, 1]):
                body = ['<bsdf type="dielectric">', f'    <float name="int_ior" value="{_num(c.get("eta", 1.5))}"/>',
                        '    <float name="ext_ior" value="1"/>', "</bsdf>"]  # Mitsuba's eta = int_ior / ext_ior
            else:
                raise ValueError(f"{w}: only diffuse, null and dielectric materials are exported")
        if m.get("two_sided"):
            body = ['<bsdf type="twosided">'] + ["    " + b for b in body] + ["</bsdf>"]
        body[0] = body[0].replace("<bsdf ", f"<bsdf id={quoteattr(name)} ", 1)
        L += ["    " + b for b in body]
    L.append("")

    kernels = j.get("kernels", {})

    def node(n, path, parent_ops, mat):
        nonlocal L
        ops = parent_ops + (n.get("transform") or [])
        mat = n.get("material", mat)
        if "kernel" in n:
            k = kernels[n["kernel"]]
            kt = k["type"]
            extra = []
            if kt in ("rectangle", "cube"):
                st = kt
            elif kt == "sphere":
                st = "sphere"
                extra = [f'        <point name="center" value="{_vec(k.get("center", [0, 0, 0]))}"/>',
                         f'        <float name="radius" value="{_num(k.get("radius", 1.0))}"/>']
            elif kt == "mesh" and "file" in k and Path(k["file"]).suffix.lower() in (".obj", ".ply"):
                st = Path(k["file"]).suffix[1:].lower()
                extra = [f'        <string name="filename" value={quoteattr(rel(k["file"]))}/>']
                if k.get("face_normals"):
                    extra.append('        <boolean name="face_normals" value="true"/>')
            else:
                raise ValueError(f"{path}.kernel: {kt!r} is not exported")
            if k.get("flip_normals"):
                extra.append('        <boolean name="flip_normals" value="true"/>')
            L.append(f'    <shape type="{st}" id={quoteattr(n.get("name", path))}>')
            L.extend(extra)
            L.extend(_transform(ops, f"{path}.transform", ind="        "))
            if mat:
                L.append(f'        <ref id={quoteattr(mat)}/>')
            for side in ("interior", "exterior"):
                if side in n:
                    L.append(f'        <ref name="{side}" id={quoteattr(n[side])}/>')
            if "emitter" in n:
                e = n["emitter"]
                if e.get("two_sided") or "radiance_texture" in e:
                    raise ValueError(f"{path}.emitter: only one-sided untextured area emitters are exported")
                L += ['        <emitter type="area">', "            " + _rgb("radiance", e["radiance"]),
                      "        </emitter>"]
            L.append("    </shape>")
        for i, c in enumerate(n.get("children", [])):
            node(c, f"{path}.children[{i}]", ops, mat)

    for i, n in enumerate(j.get("nodes", [])):
        node(n, f"$.nodes[{i}]", [], None)
    L.append("</scene>")
    ids = [x.split(' id="', 1)[1].split('"', 1)[0] for x in L if ' id="' in x and "<ref " not in x]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:  # Mitsuba's ids are one namespace: materials, media and shapes
        raise ValueError(f"{json_path}: names used twice among materials, media and nodes: {', '.join(dup)}")
    return "\n".join(L) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only report whether the committed files are current")
    a = ap.parse_args()
    stale = []
    for name, src in EXPORTS.items():
        out = OUT_DIR / f"{name}.xml"
        text = json_to_xml(src, OUT_DIR)
        if a.check:
            if not out.exists() or out.read_text() != text:
                stale.append(str(out))
        else:
            OUT_DIR.mkdir(parents=True, exist_ok=True)
            out.write_text(text)
            print(f"wrote {out}")
    if stale:
        sys.exit("stale: " + ", ".join(stale))


if __name__ == "__main__":
    main()
