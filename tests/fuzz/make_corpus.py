"""Write the seed corpus of every fuzz target into tests/fuzz/corpus/<target>/ (small valid files, made here
by hybridgi's own writers or the formats' libraries, plus tests/data/bezier/teapot; README.md there).

    PYTHONPATH=src python tests/fuzz/make_corpus.py [TARGET...]     (default: every target)
"""
from __future__ import annotations

import base64
import gzip
import io
import json
import shutil
import struct
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import targets  # noqa: E402

CORPUS = HERE / "corpus"
DATA = HERE.parent / "data"

CAM = targets.CAMERA
BOX_OBJ = """# a unit quad and a triangle
mtllib m.mtl
v -1 -1 0
v 1 -1 0
v 1 1 0
v -1 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
usemtl red
f 1/1/1 2/2/1 3/3/1 4/4/1
o tri
v 0 0 0.5
usemtl lamp
f 1//1 2//1 5//1
"""
BOX_MTL = """newmtl red
Kd 0.8 0.1 0.1
newmtl lamp
Kd 0 0 0
Ke 2 2 2
"""


def ply_files():
    import plyfile
    v = np.array([(-1, -1, 0, 0, 0, 1, 0, 0), (1, -1, 0, 0, 0, 1, 1, 0), (1, 1, 0, 0, 0, 1, 1, 1),
                  (-1, 1, 0, 0, 0, 1, 0, 1)],
                 dtype=[(c, "f4") for c in ("x", "y", "z", "nx", "ny", "nz", "u", "v")])
    f = np.empty(2, dtype=[("vertex_indices", object)])
    f["vertex_indices"][0] = np.array([0, 1, 2, 3], np.int32)
    f["vertex_indices"][1] = np.array([0, 2, 3], np.int32)
    out = {}
    for text, name in ((True, "ascii.ply"), (False, "binary_le.ply")):
        el = [plyfile.PlyElement.describe(v, "vertex"), plyfile.PlyElement.describe(f, "face")]
        b = io.BytesIO()
        plyfile.PlyData(el, text=text).write(b)
        out[name] = b.getvalue()
    el = [plyfile.PlyElement.describe(v, "vertex"), plyfile.PlyElement.describe(f, "face")]
    b = io.BytesIO()
    plyfile.PlyData(el, text=False, byte_order=">").write(b)
    out["binary_be.ply"] = b.getvalue()
    return out


def gltf_doc(bin_uri=None):
    pos = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32)
    nrm = np.array([[0, 0, 1]] * 3, np.float32)
    idx = np.array([0, 1, 2, 0], np.uint16)  # padded to 4 bytes
    blob = pos.tobytes() + nrm.tobytes() + idx.tobytes()
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0, 0, 4]}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01, "aspectRatio": 1}}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.5, 0.2, 1], "metallicFactor": 0.2},
                       "emissiveFactor": [0.5, 0.5, 0.5]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": 0}]}],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 36},
                        {"buffer": 0, "byteOffset": 72, "byteLength": 6}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [-1, -1, 0], "max": [1, 1, 0]},
                      {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
                      {"bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR"}],
    }
    if bin_uri is not None:
        doc["buffers"][0]["uri"] = bin_uri(blob)
    return doc, blob


def glb(doc, blob):
    j = json.dumps(doc).encode()
    j += b" " * (-len(j) % 4)
    blob += b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(j), 0x4E4F534A) + j + struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


XML_MAIN = """<scene version="3.0.0">
  <include filename="inc.xml"/>
  <default name="spp" value="1"/>
  <integrator type="path"><integer name="max_depth" value="3"/></integrator>
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0, 0.5, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
  </sensor>
  <shape type="rectangle"><ref id="red"/></shape>
  <shape type="sphere"><float name="radius" value="0.3"/><point name="center" x="0" y="0" z="0.5"/>
    <bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf></shape>
  <emitter type="point"><point name="position" x="0" y="1" z="2"/><rgb name="intensity" value="3"/></emitter>
</scene>
"""
XML_INC = """<scene version="3.0.0">
  <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.8, 0.1, 0.1"/></bsdf>
  <shape type="cube"><transform name="to_world"><scale value="0.2"/><translate x="0.5"/></transform>
    <emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>
</scene>
"""


VDB_SEEDS = """
import sys, numpy as np
try:
    import pyopenvdb as vdb
except ImportError:  # OpenVDB >= 11
    import openvdb as vdb
out = sys.argv[1]
ramp = np.arange(24, dtype=np.float32).reshape(2, 3, 4) / 24.0
g = vdb.FloatGrid(); g.name = 'density'  # the 4x3x2 ramp across two leaf nodes (y = -2..0)
g.copyFromArray(ramp, ijk=(1, -2, 3)); g.transform = vdb.createLinearTransform(voxelSize=0.5)
vdb.write(out + '/float.vdb', grids=[g])
a = vdb.FloatGrid(); a.name = 'smoke'  # one leaf, a sheared and translated affine transform
a.copyFromArray(ramp, ijk=(0, 0, 0))
a.transform = vdb.createLinearTransform(np.array([[0.5, 0, 0, 0], [0, 1, 0, 0], [0.2, 0, 2, 0], [1, 2, 3, 1]]))
vdb.write(out + '/affine.vdb', grids=[a])
v = vdb.Vec3SGrid(); v.name = 'velocity'  # two grids: 'density' is the default, the vec3s one is refused if chosen
v.copyFromArray(np.ones((2, 2, 2, 3), np.float32), ijk=(0, 0, 0))
d = vdb.FloatGrid(); d.name = 'density'
d.copyFromArray(ramp, ijk=(0, 0, 0)); d.transform = vdb.createLinearTransform(voxelSize=0.5)
vdb.write(out + '/two.vdb', grids=[d, v])
s = vdb.createLevelSetSphere(radius=1.0, center=(2, 2, 2), voxelSize=0.5, halfWidth=1.5)  # inside one leaf
s.name = 'sphere'
vdb.write(out + '/levelset.vdb', grids=[s])
"""


def vdb_files(tmp: Path) -> dict[str, bytes] | None:
    """The volume_vdb seeds, written by OpenVDB itself through the interpreter that has its Python module
    (codecs.volume_files.OPENVDB_PYTHON); None where there is none (the committed seeds are kept)."""
    import subprocess
    from hybridgi.codecs.volume_files import _openvdb_interpreter
    exe = _openvdb_interpreter()
    if exe is None:
        print("volume_vdb: no interpreter imports OpenVDB's Python module; its committed seeds are kept")
        return None
    (tmp / "vdb").mkdir()
    subprocess.run([exe, "-c", VDB_SEEDS, str(tmp / "vdb")], check=True)
    return {f.name: f.read_bytes() for f in sorted((tmp / "vdb").iterdir())}


def main():
    from hybridgi.codecs.image import write_image
    from hybridgi.codecs.mitsuba_vol import write_vol
    from hybridgi.film import FilmSums, write_checkpoint
    from hybridgi.io.serialized import write_serialized
    import hybridgi
    out: dict[str, dict[str, bytes]] = {t: {} for t in targets.ALL}
    tmp = Path(tempfile.mkdtemp())

    scene = {"materials": {"white": {"reflectance": 0.7}},
             "kernels": {"r": {"type": "rectangle"}, "s": {"type": "sphere", "radius": 0.4},
                         "lamp": {"type": "point", "intensity": 3}},
             "nodes": [{"kernel": "r", "material": "white"}, {"kernel": "s", "transform": [{"translate": [0, 0, 0.5]}]},
                       {"kernel": "lamp", "transform": [{"translate": [0, 1, 2]}]}],
             "integrator": {"type": "path", "max_depth": 3}, "camera": CAM}
    out["json"]["scene.json"] = json.dumps(scene, indent=1).encode()
    scene2 = {"kernels": {"c": {"type": "cube"}}, "nodes": [{"kernel": "c", "emitter": {"type": "area", "radiance": 1}}],
              "integrator": {"type": "bdpt"}, "camera": CAM}
    out["json"]["emitter_bdpt.json"] = json.dumps(scene2).encode()

    out["obj"]["quad_mtl.obj"] = BOX_OBJ.encode() + targets.SPLIT + BOX_MTL.encode()
    out["obj"]["tri.obj"] = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    out["ply"].update(ply_files())

    doc, blob = gltf_doc(lambda b: "data:application/octet-stream;base64," + base64.b64encode(b).decode())
    out["gltf"]["tri.gltf"] = json.dumps(doc).encode()
    d2, b2 = gltf_doc()
    out["glb"]["tri.glb"] = glb(d2, b2)

    out["mitsuba_xml"]["include.xml"] = XML_MAIN.encode() + targets.SPLIT + XML_INC.encode()

    quad = {"positions": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], "indices": [[0, 1, 2], [0, 2, 3]],
            "normals": [[0, 0, 1]] * 4, "uvs": [[0, 0], [1, 0], [1, 1], [0, 1]], "name": "quad"}
    write_serialized(tmp / "a.serialized", [quad, {"positions": quad["positions"][:3], "indices": [[0, 1, 2]]}])
    out["serialized"]["two.serialized"] = (tmp / "a.serialized").read_bytes()
    write_serialized(tmp / "b.serialized", [quad], double=True)
    out["serialized"]["double.serialized"] = (tmp / "b.serialized").read_bytes()

    out["bezier"]["teapot"] = (DATA / "bezier" / "teapot").read_bytes()
    one = ["1"] + [",".join(str(i) for i in range(1, 17))] + ["16"] + [
        f"{x},{y},{0.3 * (x - 1.5) * (y - 1.5)}" for y in range(4) for x in range(4)]
    out["bezier"]["one_patch"] = ("\n".join(one) + "\n").encode()

    img = np.linspace(0.0, 1.0, 4 * 3 * 3, dtype=np.float32).reshape(4, 3, 3)
    for ext, t in ((".png", "image_png"), (".jpg", "image_jpeg"), (".exr", "image_exr"), (".pfm", "image_pfm")):
        write_image(tmp / ("i" + ext), img * 2.0 if ext in (".exr", ".pfm") else img)
        out[t]["small" + ext] = (tmp / ("i" + ext)).read_bytes()
    import imagecodecs
    out["image_hdr"]["small.hdr"] = imagecodecs.rgbe_encode(img * 4.0)
    out["image_pfm"]["grey.pfm"] = b"Pf\n2 2\n-1.0\n" + np.array([0.1, 0.2, 0.3, 0.4], "<f4").tobytes()
    out["image_png"]["patches.png"] = (DATA / "textures" / "patches.png").read_bytes()

    vol = (np.arange(4 * 3 * 2, dtype=np.float32).reshape(2, 3, 4) / 24.0)
    write_vol(tmp / "v.vol", vol)
    out["volume_vol"]["small.vol"] = (tmp / "v.vol").read_bytes()
    import nrrd
    nrrd.write(str(tmp / "v.nrrd"), np.ascontiguousarray(vol.transpose(2, 1, 0)),
               {"space": "left-posterior-superior", "space directions": np.eye(3) * 0.5, "space origin": [0, 0, 0]})
    out["volume_nrrd"]["small.nrrd"] = (tmp / "v.nrrd").read_bytes()
    nrrd.write(str(tmp / "g.nrrd"), (vol * 200).astype(np.uint8).transpose(2, 1, 0), {"encoding": "gzip"})
    out["volume_nrrd"]["gzip.nrrd"] = (tmp / "g.nrrd").read_bytes()
    import nibabel
    nibabel.save(nibabel.Nifti1Image((vol * 100).astype(np.int16).transpose(2, 1, 0), np.diag([2.0, 1, 1, 1])),
                 str(tmp / "v.nii"))
    out["volume_nifti"]["small.nii"] = (tmp / "v.nii").read_bytes()
    b = io.BytesIO()
    np.save(b, vol)
    out["volume_npy"]["small.npy"] = b.getvalue()
    b = io.BytesIO()
    np.savez(b, values=vol, to_world=np.diag([1.0, 2.0, 1.0, 1.0]))
    out["volume_npz"]["small.npz"] = b.getvalue()
    # NanoVDB (Warp's reader, in process), written by Warp. Zip-compressed: uncompressed, even this grid is
    # 600 KB (NanoVDB's upper nodes are dense 32^3 tables), past the fuzzer's 64 KB inputs; mutations reach
    # the file and grid headers, and the codec's checks
    from hybridgi.codecs._nanovdb_warp import from_dense
    from_dense(vol, (1, -2, 3), np.diag([0.5, 0.5, 0.5, 1.0])).save_to_nvdb(str(tmp / "v.nvdb"), codec="zip")
    out["volume_nvdb"]["fog_zip.nvdb"] = (tmp / "v.nvdb").read_bytes()
    vdb = vdb_files(tmp)
    if vdb is not None:
        out["volume_vdb"] = vdb
    out["volume_raw"]["u8.raw"] = struct.pack("<HHHH", 4, 3, 2, 0) + (vol * 255).astype(np.uint8).tobytes()
    out["volume_raw"]["f32_be.raw"] = struct.pack("<HHHH", 4, 3, 2, 6 | 8) + vol.astype(">f4").tobytes()

    s = hybridgi.load_dict(scene)
    hybridgi.save_scene_arrays(s, tmp / "s.npz")
    out["scene_npz"]["scene.npz"] = (tmp / "s.npz").read_bytes()

    sums = FilmSums.zeros(4, 3)
    sums.sum_lo[...] = 7
    sums.count[...] = 2
    fp = dict(targets._ckpt_fingerprint(), job={"spp": 8, "batch_spp": 2, "tile": None})
    write_checkpoint(tmp / "c.npz", sums, {"fingerprint": fp, "done": [[0, 2]]})
    out["checkpoint"]["ckpt.npz"] = (tmp / "c.npz").read_bytes()

    out["core_arrays"]["zeros"] = b"\0" * 32
    out["core_arrays"]["ones"] = b"\x01" * 64
    out["core_arrays"]["ramp"] = bytes(range(256))

    only = sys.argv[1:]  # some targets only: the others' committed files stay as they are
    if only:
        out = {t: out[t] for t in only if t in out}
    if CORPUS.exists():
        for d in CORPUS.iterdir():
            if d.is_dir() and (d.name in out or not only and d.name not in targets.OPENVDB_TARGETS):
                shutil.rmtree(d)
    for t, files in out.items():
        (CORPUS / t).mkdir(parents=True, exist_ok=True)
        for n, data in files.items():
            (CORPUS / t / n).write_bytes(data)
    shutil.rmtree(tmp)
    for t in out:
        for f in sorted((CORPUS / t).iterdir()):
            try:
                r = targets.run(t, f.read_bytes())
            except Exception as e:  # a finding: reported, the corpus is written anyway
                r = f"FINDING {type(e).__name__}: {e}"
            print(f"{t}/{f.name}: {len(f.read_bytes())} bytes, {r}")


if __name__ == "__main__":
    main()
