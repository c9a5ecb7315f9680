"""A pytest plugin for scripts/mutate.py (issue #20, item 7): scales one part of every scene the
tests render by a factor, on the Python side, where the storages pack the records for the core
(no C++ rebuild). Loaded only by that script (`-p mutation_plugin`), never by conftest.py.

HG_MUTATE="<part>=<factor>", part one of:
  bxdf:<type>   the weight (reflectance / albedo) of every component of that type (scene/bxdfs/<type>.py)
  emitter       the radiance of every area emitter (meshes and shapes)
  light:<type>  the strength of every light kernel of that type (scene/lights/<type>.py: the
                fields of STRENGTH_FIELDS its payload has, e.g. intensity, or sky_scale and sun_scale)
  texture       the RGB texels of every material texture (not envmaps or emitter textures)
Without HG_MUTATE the plugin changes nothing."""
from __future__ import annotations

import os

import numpy as np

from hybridgi.errors import HybridGIError

STRENGTH_FIELDS = ("intensity", "irradiance", "radiance", "scale", "sky_scale", "sun_scale")


def parse(spec: str) -> tuple[str, float]:
    part, sep, factor = spec.partition("=")
    try:
        f = float(factor)
    except ValueError:
        f = float("nan")
    if not sep or not np.isfinite(f) or f <= 0:
        raise HybridGIError(f"HG_MUTATE: expected '<part>=<positive factor>', got {spec!r}")
    kind, _, name = part.partition(":")
    if kind not in ("bxdf", "emitter", "light", "texture") or (kind in ("bxdf", "light")) != bool(name):
        raise HybridGIError(f"HG_MUTATE: part must be bxdf:<type>, emitter, light:<type> or texture, got {part!r}")
    return part, f


def install(part: str, f: float) -> None:
    """Wrap the packing functions the part goes through."""
    from hybridgi.scene import storage
    kind, _, name = part.partition(":")
    if kind in ("bxdf", "texture"):
        records = storage.MaterialStorage.records

        def mutated_records(self, extra_textures=()):
            rec, comps, trec, texels = records(self, extra_textures)
            lay = storage.record_dtypes()
            if kind == "bxdf":
                types = lay["components"]
                if name not in types:
                    raise HybridGIError(f"HG_MUTATE: no component type {name!r} (have {', '.join(types)})")
                side = (comps["flags"] & lay["constants"]["COMPONENT_SIDE_DATA"]) != 0
                sel = (comps["type"] == types[name]) & ~side
                comps["weight"][sel] *= f
            else:
                extra = {self.texture_index[id(t)] for t in extra_textures if id(t) in self.texture_index}
                texels = texels.copy()
                for j, t in enumerate(trec):
                    if j not in extra:
                        n = int(t["width"]) * int(t["height"]) * 4
                        block = texels[int(t["offset"]):int(t["offset"]) + n].reshape(-1, 4)
                        block[:, :3] *= f
            return rec, comps, trec, texels

        storage.MaterialStorage.records = mutated_records
    elif kind == "emitter":
        build = storage.LightStorage.build

        def mutated_build(self):
            rec, lt = build(self)
            c = storage.record_dtypes()["constants"]
            for i in range(len(rec)):
                for t, pname in ((c["LIGHT_AREA"], "area"), (c["LIGHT_SHAPE"], "shape")):
                    if rec["type"][i] == t:
                        storage.light_view(rec[i:i + 1], pname)["radiance"] *= f
            return rec, lt

        storage.LightStorage.build = mutated_build
    else:
        import hybridgi.scene.lights  # noqa: F401  (fills the registry)
        from hybridgi.scene.lights.base import LIGHT_TYPES
        if name not in LIGHT_TYPES:
            raise HybridGIError(f"HG_MUTATE: no light type {name!r} (have {', '.join(LIGHT_TYPES)})")
        cls = LIGHT_TYPES[name]
        fill = cls.fill

        def mutated_fill(self, r, m, c):
            fill(self, r, m, c)
            fields = [k for k in STRENGTH_FIELDS if k in r._rec.dtype.names]
            if not fields:
                raise HybridGIError(f"HG_MUTATE: light {name!r} has none of the fields {STRENGTH_FIELDS}")
            for k in fields:
                r[k] = r[k] * f

        cls.fill = mutated_fill


def pytest_configure(config):
    spec = os.environ.get("HG_MUTATE")
    if spec:
        part, f = parse(spec)
        install(part, f)
        config._hg_mutation = (part, f)


def pytest_report_header(config):
    m = getattr(config, "_hg_mutation", None)
    return f"hybridgi mutation: {m[0]} x {m[1]}" if m else "hybridgi mutation: none"
