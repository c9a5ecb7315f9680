"""The closed sets are declared once (issue #16): each type's Python module (scene/bxdfs/,
scene/lights/, scene/integrators/, scene/analytic/) is what the schema, the checks and the
records derive from, and it agrees with the core's own tables. CPU-only: no rendering."""
import copy
import json

import numpy as np
import pytest

import hybridgi as hg
from hybridgi.errors import SceneError
from hybridgi.loaders import schema as schema_mod
from hybridgi.scene.analytic import SHAPE_TYPES
from hybridgi.scene.bxdfs import COMPONENT_TYPES, register
from hybridgi.scene.bxdfs._base import ComponentType, Positive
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


def test_shape_and_integrator_registries_match_the_core():
    core_shapes = record_dtypes()["shapes"]
    for name, cls in SHAPE_TYPES.items():
        k = cls.__new__(cls)
        assert getattr(k, "core_type", name) in core_shapes or name in core_shapes, name
    assert list(INTEGRATOR_TYPES) == ["raycast", "whitted", "path", "bdpt"]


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
    dtype, consts = record_dtypes()["LightRecord"], record_dtypes()["constants"]
    from hybridgi.scene.lights import light_record
    m = np.eye(4)
    m[:3, 3] = (1, 2, 3)
    n = hg.Node("spot", kernel=hg.SpotLightKernel(4.0, 40.0, 20.0), transform=m)
    r = light_record(n, dtype, consts)
    assert r["type"] == consts["LIGHT_SPOT"]
    assert np.allclose(r["position"], (1, 2, 3)) and np.allclose(r["direction"], (0, 0, 1))
    assert np.isclose(r["cutoff"], np.radians(40.0)) and np.isclose(r["beam"], np.radians(20.0))
    assert np.allclose(r["value"], 4.0)
