"""The closed sets are declared once (issue #16): each type's Python module (scene/bxdfs/,
scene/lights/, scene/integrators/, scene/analytic/) is what the schema, the checks and the
records derive from, and it agrees with the core's own tables. CPU-only: no rendering."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.errors import SceneError
from hybridgi.loaders import schema as schema_mod
from hybridgi.scene.analytic import SHAPE_TYPES
from hybridgi.scene.bxdfs import COMPONENT_TYPES, register
from hybridgi.scene.bxdfs.base import ComponentType, Positive
from hybridgi.scene.integrators import INTEGRATOR_TYPES
from hybridgi.scene.lights import LIGHT_TYPES
from hybridgi.scene.storage import record_dtypes


def _committed() -> tuple[str, dict]:
    text = schema_mod.SCHEMA_PATH.read_text(encoding="utf-8")
    return text, json.loads(text)


def test_committed_schema_is_the_generated_one():
    text, base = _committed()
    assert schema_mod.dumps(schema_mod.build_schema(base)) == text, \
        "schema/scene.schema.json is stale: python -m hybridgi.loaders.schema --write"
    assert schema_mod.main([]) == 0


def test_a_new_component_type_reaches_the_schema_and_is_caught_when_stale():
    """Negative control: a registry change makes the committed schema stale, and the new type's
    name and parameter appear in the generated one."""
    text, base = _committed()

    @register
    class Fuzz(ComponentType):
        name = "fuzz_test_only"
        params = {"fuzziness": Positive(0.5)}

    try:
        new = schema_mod.build_schema(base)
        assert schema_mod.dumps(new) != text
        comp = new["$defs"]["component"]["properties"]
        assert "fuzz_test_only" in comp["type"]["enum"] and "fuzziness" in comp
        c = hg.Component("fuzz_test_only", 0.5, {"fuzziness": 2.0})
        assert c.params == {"fuzziness": 2.0}
        with pytest.raises(SceneError, match="fuzziness must be positive"):
            hg.Component("fuzz_test_only", 0.5, {"fuzziness": -1.0})
    finally:
        del COMPONENT_TYPES["fuzz_test_only"]
    assert schema_mod.dumps(schema_mod.build_schema(base)) == text


def test_component_registry_matches_the_core():
    core = record_dtypes()["components"]  # name -> C++ tag (bsdfs/component.h)
    assert list(COMPONENT_TYPES) == sorted(core, key=core.get)


def test_light_registry_matches_the_core():
    consts = record_dtypes()["constants"]
    for name, cls in LIGHT_TYPES.items():
        assert cls.core_type in consts, f"light '{name}': the core has no {cls.core_type}"
    tags = [consts[c.core_type] for c in LIGHT_TYPES.values()]
    assert len(set(tags)) == len(tags)


def _core_layouts():
    from hybridgi._core import record_layouts
    return record_layouts()


def test_shape_and_integrator_registries_match_the_core():
    core_shapes = record_dtypes()["shapes"]
    for name, cls in SHAPE_TYPES.items():
        k = cls.__new__(cls)
        assert getattr(k, "core_type", name) in core_shapes or name in core_shapes, name
    core = record_dtypes()["integrators"]
    assert list(INTEGRATOR_TYPES) == sorted(core, key=core.get) == ["raycast", "whitted", "path", "bdpt", "volpath", "dvr"]
    lights = record_dtypes()["lights"]
    consts = record_dtypes()["constants"]
    assert all(consts["LIGHT_" + n.upper()] == t for n, t in lights.items())


GEN = Path(__file__).resolve().parents[1] / "cpp" / "tools" / "gen_registry.py"


def _gen(tmp_path, files: dict) -> subprocess.CompletedProcess:
    inc = tmp_path / "include"
    for rel, text in files.items():
        (inc / "hybridgi" / rel).parent.mkdir(parents=True, exist_ok=True)
        (inc / "hybridgi" / rel).write_text(text)
    return subprocess.run([sys.executable, str(GEN), str(inc), str(tmp_path / "out")], capture_output=True, text=True)


def test_the_generator_collects_each_type_from_its_file(tmp_path):
    r = _gen(tmp_path, {"bsdfs/b.h": 'HG_REGISTER(component, kB, 1, "b", B);\n',
                        "bsdfs/a.h": '// a component\nHG_REGISTER(component, kA, 0, "a", A);\n'})
    assert r.returncode == 0, r.stderr
    gen = tmp_path / "out" / "hybridgi" / "generated"
    types = (gen / "component_types.h").read_text()
    assert "kA = 0," in types and "kB = 1," in types and "kComponentTypeCount = 2" in types
    assert '{"a", 0u}, {"b", 1u}' in types
    assert (gen / "component_list.h").read_text().endswith('#include "hybridgi/bsdfs/a.h"\n#include "hybridgi/bsdfs/b.h"\n')
    assert "kLightTypeCount = 0" in (gen / "light_types.h").read_text()


@pytest.mark.parametrize("files, msg", [
    ({"bsdfs/a.h": 'HG_REGISTER(component, kA, 0, "a", A);', "bsdfs/b.h": 'HG_REGISTER(component, kB, 0, "b", B);'},
     "tags must be 0..1 once each"),
    ({"bsdfs/a.h": 'HG_REGISTER(component, kA, 1, "a", A);'}, "tags must be 0..0"),
    ({"bsdfs/a.h": 'HG_REGISTER(component, kA, 0, "a", A);', "bsdfs/b.h": 'HG_REGISTER(component, kB, 1, "a", B);'},
     "name(s) registered twice: a"),
    ({"lights/a.h": 'HG_REGISTER(component, kA, 0, "a", A);'}, "in the lights/ folder"),
])
def test_the_generator_rejects_bad_registrations(tmp_path, files, msg):
    r = _gen(tmp_path, files)
    assert r.returncode != 0 and msg in r.stderr, r.stderr


def test_every_light_type_round_trips_through_its_own_spec(tmp_path):
    """Each light module reads (from_spec) what it writes (spec)."""
    kernels = {"point": hg.PointLightKernel((1, 2, 3)), "spot": hg.SpotLightKernel(5, 30, 10),
               "directional": hg.DirectionalLightKernel(2), "constant": hg.ConstantLightKernel(0.5),
               "sunsky": hg.SunskyKernel((0, 0.5, 1), turbidity=4, sun_model="uniform")}
    assert set(kernels) == set(LIGHT_TYPES) - {"envmap"}  # envmap refers to an image file

    class Ctx:
        path, base = "$.kernels.k", tmp_path

        @staticmethod
        def guard(path, fn, *a, **kw):
            return fn(*a, **kw)

    for name, k in kernels.items():
        spec = k.spec()
        assert spec["type"] == name
        back = LIGHT_TYPES[name].from_spec(spec, Ctx)
        a, b = vars(back), vars(k)
        assert a.keys() == b.keys(), name
        for f in a:  # sun_direction is renormalised on reading: equal to the last bit or two
            assert a[f] == b[f] if isinstance(a[f], str) else np.allclose(a[f], b[f], rtol=1e-15), (name, f)


def test_light_records_come_from_the_type():
    lay = record_dtypes()
    consts = lay["constants"]
    from hybridgi.scene.lights import light_record
    from hybridgi.scene.storage import light_view
    m = np.eye(4)
    m[:3, 3] = (1, 2, 3)
    n = hg.Node("spot", kernel=hg.SpotLightKernel(4.0, 40.0, 20.0), transform=m)
    rec = np.array([light_record(n, lay)], lay["LightRecord"])
    assert rec["type"][0] == consts["LIGHT_SPOT"]
    r = light_view(rec, "spot")[0]
    assert np.allclose(r["position"], (1, 2, 3)) and np.allclose(r["axis"], (0, 0, 1))
    assert np.isclose(r["cutoff"], np.radians(40.0)) and np.isclose(r["beam"], np.radians(20.0))
    assert np.allclose(r["intensity"], 4.0)


def test_each_light_type_has_its_own_payload_from_the_core():
    """The payload dtypes are the core's (record_layouts()["light_payloads"], one per registered
    light type, from the HG_<NAME>_LIGHT_FIELDS list in its file), laid inside LightRecord's
    payload words; no type reuses another's meaning under a generic name."""
    raw = _core_layouts()
    lay = record_dtypes()
    size, head = raw["LightRecord"]
    assert [f[0] for f in head] == ["type", "flags", "payload"] and size == 128
    payload_off = head[2][1]
    payload_bytes = head[2][3] * 4
    assert set(raw["light_payloads"]) == set(lay["lights"])  # every light type, by its registered name
    for name, (psize, fields) in raw["light_payloads"].items():
        assert 0 < psize <= payload_bytes, name
        assert all(o + 4 * k <= psize for _, o, _, k in fields), name
        full = lay["light_records"][name]
        assert full.itemsize == size and full.names[:2] == ("type", "flags")
        for f, off, _fmt, _k in fields:
            assert full.fields[f][1] == payload_off + off, (name, f)
    names = {n: {f[0] for f in p[1]} for n, p in raw["light_payloads"].items()}
    for name in ("point", "spot", "directional", "envmap", "sky"):
        assert not (names[name] & {"value", "frame", "width", "height"}), (name, names[name])
    assert {"turbidity", "sky_scale", "sun_scale", "ground_albedo", "sun_direction"} <= names["sky"]
    assert {"intensity", "position"} <= names["point"] and "irradiance" in names["directional"]
    assert "radiance" in names["area"] and "radiance" in names["shape"] and "scale" in names["envmap"]
    # A name several types use means one thing: same format and size everywhere, and only these
    # (a new shared name must be added here on purpose).
    by_name = {}
    for n, (_, fields) in raw["light_payloads"].items():
        for f, _off, fmt, k in fields:
            by_name.setdefault(f, set()).add((fmt, k))
    assert all(len(v) == 1 for v in by_name.values()), by_name
    shared = {f for f in by_name if sum(f in v for v in names.values()) > 1}
    assert shared == {"radiance", "radiance_texture", "position", "intensity", "to_world"}, shared


def test_fill_with_a_field_its_type_does_not_declare_is_refused():
    """A light module writing a name its C++ payload does not have gets a SceneError naming the
    type and its fields (negative control: the same module with the right name works)."""
    from hybridgi.scene.lights import light_record

    class Wrong(hg.PointLightKernel):
        def fill(self, r, m, c):
            r["value"] = self.intensity  # the old shared field: no longer any type's

    lay = record_dtypes()
    with pytest.raises(SceneError, match=r"light type 'point': its record has no field 'value'.*intensity"):
        light_record(hg.Node("p", kernel=Wrong(1.0)), lay)
    ok = light_record(hg.Node("p", kernel=hg.PointLightKernel(1.0)), lay)
    assert ok["type"] == lay["constants"]["LIGHT_POINT"]