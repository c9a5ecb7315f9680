"""The glTF extensions hybridgi understands: one handler per (extension, place), registered with

    @extension("KHR_materials_emissive_strength", "material")
    def emissive_strength(imp, ext, path, emission): ...

Places and what their handlers get and return (`imp` is the importer, `ext` the extension's object,
checked to be a JSON object, `path` its glTF JSON path):

- "document": `fn(imp)`, once, when the extension is in extensionsUsed or extensionsRequired;
- "node": `fn(imp, ext, path)` -> a light kernel for the node, or None;
- "material": `fn(imp, ext, path, emission)` -> the emitted radiance (RGB array); a handler that changes
  the material itself records its values in `imp.material_ext` (reset per material), which
  gltf_materials.py reads after the handlers ran (transmission, volume, ior);
- "textureInfo": `fn(imp, ext, path)` -> None.

Every registered name is supported: a file may require it (extensionsRequired); the others are an
error there and a warning in extensionsUsed. The importer calls the handlers of a place for each
extension an object carries.
"""
from __future__ import annotations

import math

import numpy as np

from ..scene.graph import DirectionalLightKernel, PointLightKernel, SpotLightKernel
from .gltf_container import _short

EXTENSIONS: dict[str, dict[str, object]] = {}  # name -> {place: handler}
PLACES = ("document", "node", "material", "textureInfo")


def extension(name: str, place: str):
    """Register the decorated function as what the importer does with extension `name` at `place`."""
    if place not in PLACES:
        raise ValueError(f"unknown place {place!r} (expected one of {', '.join(PLACES)})")

    def register(fn):
        EXTENSIONS.setdefault(name, {})[place] = fn
        return fn
    return register


def supported() -> list[str]:
    return sorted(EXTENSIONS)


def hooks(place: str) -> list[tuple[str, object]]:
    """(name, handler) of every extension with a handler at `place`, by name."""
    return [(n, h[place]) for n, h in sorted(EXTENSIONS.items()) if place in h]


@extension("KHR_mesh_quantization", "document")
def mesh_quantization(imp):
    """Integer positions, normals and texture coordinates become valid accessor types."""
    imp.quantized = True


@extension("KHR_materials_emissive_strength", "material")
def emissive_strength(imp, ext, path, emission):
    return emission * imp.field(ext, "emissiveStrength", path, "number", 1.0, lo=0)


@extension("KHR_texture_transform", "textureInfo")
def texture_transform(imp, ext, path):
    """uv' = T R S (u, v, 1) with the spec's matrices (offset, rotation in radians counter-clockwise in
    the image, scale), as the texture's uv_transform: glTF's uv (0, 0) is the image's top-left corner, as
    hybridgi's. `texCoord` here overrides the textureInfo's."""
    ox, oy = imp.field(ext, "offset", path, "numbers", np.zeros(2), n=2)
    r = imp.field(ext, "rotation", path, "number", 0.0)
    sx, sy = imp.field(ext, "scale", path, "numbers", np.ones(2), n=2)
    c, s = math.cos(r), math.sin(r)
    m = np.array([[1, 0, ox], [0, 1, oy], [0, 0, 1]]) @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) @ \
        np.diag([sx, sy, 1.0])
    if not np.array_equal(m, np.eye(3)):
        imp.texture_ext["uv_transform"] = m
    if "texCoord" in ext:
        imp.texture_ext["texCoord"] = imp.field(ext, "texCoord", path, "int", lo=0)


@extension("KHR_lights_punctual", "node")
def lights_punctual(imp, ext, ep):
    """point -> PointLightKernel(intensity * color), spot -> SpotLightKernel (cutoff = outerConeAngle, beam
    = innerConeAngle), directional -> DirectionalLightKernel; candela read as W/sr and lux as W/m^2 per
    RGB channel. One kernel per glTF light, shared by the nodes that use it."""
    li = imp.field(ext, "light", ep, "int", lo=0)
    top = imp.extension(imp.d, "$", "KHR_lights_punctual") or {}
    lights = imp.field(top, "lights", "$.extensions.KHR_lights_punctual", "list", [])
    if li >= len(lights):
        imp.fail(f"{ep}.light", f"index {li} is out of range: $.extensions.KHR_lights_punctual.lights has "
                 f"{len(lights)} entries")
    if li in imp.light_kernels:
        return imp.light_kernels[li]
    lp = f"$.extensions.KHR_lights_punctual.lights[{li}]"
    L = lights[li]
    if not isinstance(L, dict):
        imp.fail(lp, f"expected an object, got {_short(L)}")
    t = imp.field(L, "type", lp, "str")
    if t not in ("point", "spot", "directional"):
        imp.fail(f"{lp}.type", f"expected \"point\", \"spot\" or \"directional\", got {_short(t)}")
    color = imp.field(L, "color", lp, "numbers", np.ones(3), n=3, lo=0, hi=1)
    intensity = imp.field(L, "intensity", lp, "number", 1.0, lo=0)
    if t == "point":
        k = PointLightKernel(color * intensity)  # candela read as W/sr per RGB channel
    elif t == "spot":
        sp = imp.field(L, "spot", lp, "object", {})
        inner = imp.field(sp, "innerConeAngle", f"{lp}.spot", "number", 0.0, lo=0)
        outer = imp.field(sp, "outerConeAngle", f"{lp}.spot", "number", math.pi / 4, lo=0)
        if not (0 <= inner < outer <= math.pi / 2):
            imp.fail(f"{lp}.spot", f"expected 0 <= innerConeAngle < outerConeAngle <= pi/2, got {inner}, {outer}")
        k = SpotLightKernel(color * intensity, math.degrees(outer), math.degrees(inner))
    else:
        k = DirectionalLightKernel(color * intensity)  # lux read as W/m^2
    imp.light_kernels[li] = k
    return k


@extension("KHR_materials_transmission", "material")
def transmission(imp, ext, path, emission):
    """transmissionFactor t: the dielectric part becomes (1 - t) diffuse + t specular transmission
    (gltf_materials.py, Materials.transmissive). transmissionTexture is not applied (warned)."""
    imp.material_ext["transmission"] = imp.field(ext, "transmissionFactor", path, "number", 0.0, lo=0, hi=1)
    if "transmissionTexture" in ext:
        imp.field(ext, "transmissionTexture", path, "object")
        imp.warn(f"{path}.transmissionTexture", "transmission textures are not applied yet: "
                 "transmissionFactor is used everywhere")
    return emission


@extension("KHR_materials_volume", "material")
def volume(imp, ext, path, emission):
    """The medium inside a transmissive material: attenuationDistance d (> 0, default infinity: no medium),
    attenuationColor c (in [0, 1], default white), thicknessFactor (>= 0, default 0: thin-walled, no medium).
    The thickness only says *whether* there is a volume: a ray tracer meets the real geometry, so the factor's
    value and thicknessTexture (a rasterizer's stand-in for the distance through the mesh) are not used."""
    thickness = imp.field(ext, "thicknessFactor", path, "number", 0.0, lo=0)
    d = imp.field(ext, "attenuationDistance", path, "number", math.inf)
    if not d > 0:
        imp.fail(f"{path}.attenuationDistance", f"expected a distance > 0 (the glTF default is infinity: no "
                 f"attenuation), got {_short(ext['attenuationDistance'])}")
    color = imp.field(ext, "attenuationColor", path, "numbers", np.ones(3), n=3, lo=0, hi=1)
    if "thicknessTexture" in ext:
        imp.field(ext, "thicknessTexture", path, "object")  # not needed: the geometry gives the distance
    imp.material_ext["volume"] = {"thickness": thickness, "distance": d, "color": color}
    return emission


@extension("KHR_materials_ior", "material")
def ior(imp, ext, path, emission):
    """The dielectric's index of refraction (default 1.5): the transmissive dielectric's eta, and the opaque
    model's F0 = ((ior - 1) / (ior + 1))^2 (gltf_materials.py, dielectric_f0). The spec allows ior = 0
    (infinite: F0 = 1, for converted specular-glossiness materials) on opaque materials only."""
    v = imp.field(ext, "ior", path, "number", 1.5, lo=0)
    if 0 < v < 1:
        imp.fail(f"{path}.ior", f"expected an index of refraction >= 1 (or 0, glTF's infinite IOR), got {v:.6g}")
    imp.material_ext["ior"] = v
    return emission


@extension("KHR_materials_specular", "material")
def specular(imp, ext, path, emission):
    """specularFactor s (x specularTexture's A) and specularColorFactor sc of the opaque model's dielectric
    F0 = s min(F0_ior sc, 1) (gltf_materials.py). specularTexture is per texel where the weights have a free
    weight factor (gltf_materials.py, metal_rough), else averaged (warned); specularColorTexture's RGB would
    enter through min() and the diffuse's max F0, which no weight texture or factor can express: averaged
    into its factor (warned)."""
    s = imp.field(ext, "specularFactor", path, "number", 1.0, lo=0, hi=1)
    sc = imp.field(ext, "specularColorFactor", path, "numbers", np.ones(3), n=3, lo=0)
    st = imp.texture(ext, "specularTexture", path, srgb=False) if "specularTexture" in ext else None
    if "specularColorTexture" in ext:
        t = imp.texture(ext, "specularColorTexture", path, srgb=True)
        if t is not None:
            mean = t[0][..., :3].reshape(-1, 3).astype(np.float64).mean(axis=0)
            sc = sc * mean
            imp.warn(f"{path}.specularColorTexture", f"material '{imp.material_name}': a per-texel specular colour "
                     f"is not supported: specularColorTexture is averaged into the factor ({_fmt(mean)})")
    imp.material_ext["specular"] = {"factor": s, "color": sc, "texture": st, "path": path}
    return emission


@extension("KHR_materials_clearcoat", "material")
def clearcoat(imp, ext, path, emission):
    """clearcoatFactor (x clearcoatTexture's R) and clearcoatRoughnessFactor (x clearcoatRoughnessTexture's
    G): a white GGX lobe of weight 0.04 cc over the base attenuated by 1 - 0.04 cc (gltf_materials.py,
    clearcoat_base). clearcoatNormalTexture is not applied: the coat uses the base's shading normal."""
    cc = {"factor": imp.field(ext, "clearcoatFactor", path, "number", 0.0, lo=0, hi=1),
          "roughness": imp.field(ext, "clearcoatRoughnessFactor", path, "number", 0.0, lo=0, hi=1),
          "texture": None, "roughness_texture": None, "path": path}
    if "clearcoatTexture" in ext:
        cc["texture"] = imp.texture(ext, "clearcoatTexture", path, srgb=False)
    if "clearcoatRoughnessTexture" in ext:
        cc["roughness_texture"] = imp.texture(ext, "clearcoatRoughnessTexture", path, srgb=False)
    if "clearcoatNormalTexture" in ext:
        imp.field(ext, "clearcoatNormalTexture", path, "object")
        imp.warn(f"{path}.clearcoatNormalTexture", f"material '{imp.material_name}': a clearcoat normal map is "
                 "not supported: ignored (the coat uses the base's normal and normal map)")
    imp.material_ext["clearcoat"] = cc
    return emission


def _fmt(v) -> str:
    return ", ".join(f"{x:.4g}" for x in np.atleast_1d(v))
