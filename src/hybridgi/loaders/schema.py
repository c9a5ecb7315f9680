"""The JSON Schema of the scene format, with its per-type parts derived from the type registries
(scene/bxdfs/, scene/lights/, scene/integrators/, scene/analytic/): the component, light, shape
and integrator enums, the component parameters and the light and shape kernel objects; and the
named options' enums (camera filter, integrator mis/sampler/light_selection, bvh builder/update)
from the core's tables (scene.graph, cpp/src/bindings/options.h). The rest
(document layout, nodes, meshes, textures, SDF programs) is written by hand in the committed
schema/scene.schema.json; `build_schema` recomputes the derived parts over it, and a test fails
when the committed file differs from the result.

    python -m hybridgi.loaders.schema          # exit 1 if the committed schema is stale
    python -m hybridgi.loaders.schema --write  # regenerate it
"""
from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

from ..scene.analytic import SHAPE_TYPES
from ..scene.bxdfs import COMPONENT_TYPES
from ..scene.bxdfs.base import CHANNELS
from ..scene.graph import BVH_BUILDERS, BVH_UPDATES, FILTERS, LIGHT_SELECTIONS, MIS_HEURISTICS, SAMPLERS
from ..scene.integrators import INTEGRATOR_TYPES
from ..scene.lights import LIGHT_TYPES
from ..scene.media import MEDIUM_TYPES
from ..scene.phases import PHASE_TYPES

SCHEMA_PATH = Path(__file__).resolve().parent.parent / "schema" / "scene.schema.json"
MESH_KERNELS = ("rectangle", "cube", "mesh")  # triangle kernels: the built-ins and mesh data/files


def _expected(frag: dict, defs: dict) -> str:
    if "x-expected" in frag:
        return frag["x-expected"]
    ref = frag.get("$ref", "")
    return defs.get(ref.rsplit("/", 1)[-1], {}).get("x-expected", "a valid value")


def _one_of(names) -> str:
    names = [f'"{n}"' for n in names]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


def _component(base: dict, defs: dict) -> dict:
    props = {"type": {"enum": list(COMPONENT_TYPES),
                      "x-expected": f"one of {', '.join(COMPONENT_TYPES)}"},
             "weight": base["properties"]["weight"]}
    frags: dict[str, list] = {}
    textured = {"$ref": "#/$defs/textured_param"}
    for t in COMPONENT_TYPES.values():
        for k, q in t.params.items():
            for f in ([q.schema, textured] if t.texturable(k) else [q.schema]):
                if f not in frags.setdefault(k, []):
                    frags[k].append(f)
    for k, fs in frags.items():  # a name several types use with different forms accepts any of them
        props[k] = fs[0] if len(fs) == 1 else {"anyOf": fs, "x-expected": " or ".join(_expected(f, defs) for f in fs)}
    props["weight_texture"] = base["properties"]["weight_texture"]
    props["weight_factor"] = textured  # Component.weight_factor: one channel (checked by the component)
    return {**base, "properties": props}


_FLIP = {"type": "boolean", "x-expected": "true or false"}


def _block(name: str, schema: dict, extra: dict) -> dict:
    then = {"properties": {"type": True, **schema.get("properties", {}), **extra}}
    if schema.get("required"):
        then["required"] = list(schema["required"])
    then["additionalProperties"] = False
    return {"if": {"properties": {"type": {"const": name}}, "required": ["type"]}, "then": then}


def _kernel(base: dict) -> dict:
    """Kernel objects: the triangle built-ins and meshes by hand, then one block per light type and
    per shape kind from its module's `schema`."""
    hand = ({"enum": ["cube"]}, {"const": "mesh"})
    blocks = [b for b in base["allOf"] if b["if"]["properties"]["type"] in hand]
    blocks += [_block(n, cls.schema, {}) for n, cls in LIGHT_TYPES.items()]
    blocks += [_block(n, cls.schema, {"flip_normals": _FLIP}) for n, cls in SHAPE_TYPES.items()]
    types = list(dict.fromkeys([*MESH_KERNELS, *LIGHT_TYPES, *SHAPE_TYPES]))  # "rectangle" is both
    return {**base, "properties": {**base["properties"], "type": {"enum": types}}, "allOf": blocks}


def _integrator(base: dict) -> dict:
    props = dict(base["properties"])
    props["type"] = {"enum": list(INTEGRATOR_TYPES), "x-expected": _one_of(INTEGRATOR_TYPES)}
    for k, names in (("light_selection", LIGHT_SELECTIONS), ("sampler", SAMPLERS), ("mis", MIS_HEURISTICS)):
        props[k] = {"enum": list(names), "x-expected": _one_of(names)}
    return {**base, "properties": props}


def _enums(base: dict, enums: dict) -> dict:
    """`base` with the enum of each named property replaced (the core's option names)."""
    props = dict(base["properties"])
    for k, names in enums.items():
        props[k] = {**props[k], "enum": list(names)}
    return {**base, "properties": props}


def _textured_param() -> dict:
    """A parameter bound to a texture (scene/bxdfs/base.py TexturedParam)."""
    return {"type": "object", "additionalProperties": False, "required": ["texture"],
            "x-expected": 'a textured parameter {"texture": name, "channel": ..., "scale": ..., "offset": ...}',
            "properties": {"texture": {"type": "string", "x-expected": "the name of a texture in $.textures"},
                           "channel": {"enum": [*CHANNELS, "rgb"]},
                           "scale": {"type": "number", "x-expected": "a number"},
                           "offset": {"type": "number", "x-expected": "a number"},
                           "square": {"type": "boolean", "x-expected": "true or false"}}}


def _medium() -> dict:
    """A $.media entry: the medium types and the union of their parameters (each type's module
    checks its own, with errors naming the medium and field), and the phase function."""
    params = {k: {"x-expected": "the medium parameter's value (docs/media.md)"}
              for t in MEDIUM_TYPES.values() for k in t.params}
    return {"type": "object", "additionalProperties": False, "required": ["type"],
            "properties": {"type": {"enum": list(MEDIUM_TYPES)}, "phase": {"$ref": "#/$defs/phase"}, **params}}


def _phase() -> dict:
    params = {k: {"type": "number", "x-expected": "a number"} for t in PHASE_TYPES.values() for k in t.params}
    return {"type": "object", "additionalProperties": False,
            "properties": {"type": {"enum": list(PHASE_TYPES)}, **params}}


def build_schema(base: dict) -> dict:
    s = copy.deepcopy(base)
    d = s["$defs"]
    d["textured_param"] = _textured_param()
    d["component"] = _component(d["component"], d)
    d["kernel"] = _kernel(d["kernel"])
    d["integrator"] = _integrator(d["integrator"])
    d["camera"] = _enums(d["camera"], {"filter": FILTERS})
    d["bvh"] = _enums(d["bvh"], {"builder": BVH_BUILDERS, "update": BVH_UPDATES})
    d["medium"] = _medium()
    d["phase"] = _phase()
    return s


def dumps(schema: dict) -> str:
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = SCHEMA_PATH.read_text(encoding="utf-8")
    new = dumps(build_schema(json.loads(text)))
    if "--write" in argv:
        SCHEMA_PATH.write_text(new, encoding="utf-8")
        return 0
    if new != text:
        print(f"{SCHEMA_PATH} is stale: run python -m hybridgi.loaders.schema --write", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
