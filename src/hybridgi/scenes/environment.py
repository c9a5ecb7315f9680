"""Default environments: the built-in `studio` map and `--envmap FILE|studio|none` (docs/lights.md,
"Default environment").

A glTF asset usually carries no light: glance viewers (the Khronos sample viewer, three.js, Blender's
material preview) show it under an environment of their own. `with_environment` does the same for a
glTF/GLB scene without a light source (policy "auto"), and warns that any other scene without an emitter
renders black (Mitsuba and pbrt add nothing either).

The studio map is procedural (NumPy, no binary asset), neutral grey (R = G = B, so it does not tint the
asset), in the envmap's lat-long convention (lights/envmap.h: theta = pi v from +y, phi = 2 pi u; y up,
as glTF): a soft vertical gradient, brighter above than below, plus three soft rectangular softboxes (a key,
a fill and a rim light). It is scaled so that an upward-facing surface receives an irradiance of pi
(a white diffuse floor facing up has radiance 1); `studio_irradiance` gives the figures (docs/lights.md).
It becomes an ordinary `EnvmapKernel`, importance-sampled like any envmap.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import SceneError, SceneWarning
from ..scene.graph import EnvmapKernel, Node, Scene, Texture
from ..scene.storage import scene_emitters

STUDIO_SIZE = (128, 256)  # (H, W): 1.4 degrees a texel, enough for softboxes of 25-40 degrees
GLTF_EXTS = (".gltf", ".glb")
SURFACE_EMITTERS = ("area", "shape")  # light records of emitting surfaces (the core's names)

# Softboxes: (azimuth phi, elevation above the horizon, width, height) in degrees, radiance relative to the
# zenith of the gradient. Key upper front-right, a dimmer fill on the left, a rim light behind and above.
_SOFTBOXES = ((40.0, 35.0, 40.0, 25.0, 6.0), (-70.0, 20.0, 30.0, 30.0, 2.5), (180.0, 55.0, 50.0, 18.0, 4.0))
_EDGE = 6.0  # degrees over which a softbox's edge falls off (a smoothstep)


def _smooth(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _directions(h: int, w: int):
    """theta (from +y), phi of the texel centres, and the solid angle of each texel."""
    v = (np.arange(h) + 0.5) / h
    u = (np.arange(w) + 0.5) / w
    theta, phi = np.meshgrid(np.pi * v, 2.0 * np.pi * u, indexing="ij")
    d_omega = (np.pi / h) * (2.0 * np.pi / w) * np.sin(theta)
    return theta, phi, d_omega


def _raw_studio(h: int, w: int) -> np.ndarray:
    theta, phi, _ = _directions(h, w)
    cos_t = np.cos(theta)
    # gradient: 0.15 at the nadir, 1 at the zenith, a smooth blend through the horizon
    grad = 0.15 + 0.85 * _smooth(0.5 + 0.75 * cos_t)
    elev = 90.0 - np.degrees(theta)
    az = np.degrees(phi)
    out = grad
    for a0, e0, bw, bh, rad in _SOFTBOXES:
        da = (az - a0 + 180.0) % 360.0 - 180.0  # wrapped azimuth difference
        fa = _smooth((bw / 2 + _EDGE / 2 - np.abs(da)) / _EDGE)
        fe = _smooth((bh / 2 + _EDGE / 2 - np.abs(elev - e0)) / _EDGE)
        out = out + rad * fa * fe
    return out


def _irradiance(lum: np.ndarray, normal) -> float:
    """E = integral of L cos over the hemisphere around `normal` (a midpoint sum over the texels)."""
    h, w = lum.shape
    theta, phi, d_omega = _directions(h, w)
    st = np.sin(theta)
    d = np.stack([np.sin(phi) * st, np.cos(theta), -np.cos(phi) * st], -1)  # lights/envmap.h local_dir
    c = np.clip(d @ np.asarray(normal, np.float64), 0.0, None)
    return float((lum * c * d_omega).sum())


def studio_envmap(height: int = STUDIO_SIZE[0], width: int = STUDIO_SIZE[1]) -> np.ndarray:
    """The studio environment as a lat-long (H, W, 3) float32 image (R = G = B), scaled so that the
    irradiance on an upward-facing surface is pi."""
    if height < 4 or width < 8:
        raise SceneError(f"studio environment: at least 8x4 texels, got {width}x{height}")
    lum = _raw_studio(height, width)
    lum = lum * (np.pi / _irradiance(lum, (0.0, 1.0, 0.0)))
    return np.repeat(lum[..., None], 3, axis=2).astype(np.float32)


def studio_irradiance() -> dict:
    """The studio map's irradiance on surfaces facing up, down, and sideways (+x, +z), and its mean radiance."""
    lum = studio_envmap()[..., 0].astype(np.float64)
    _, _, d_omega = _directions(*lum.shape)
    return {"up": _irradiance(lum, (0, 1, 0)), "down": _irradiance(lum, (0, -1, 0)),
            "+x": _irradiance(lum, (1, 0, 0)), "+z": _irradiance(lum, (0, 0, 1)),
            "mean_radiance": float((lum * d_omega).sum() / (4 * np.pi))}


def environment_kernel(envmap: str | Path) -> EnvmapKernel:
    """The EnvmapKernel of `envmap`: "studio" or a lat-long image file (.exr, .hdr, .pfm, .png, ...)."""
    if str(envmap) == "studio":
        return EnvmapKernel(Texture(texels=studio_envmap(), name="studio"))
    p = Path(envmap)
    if not p.is_file():
        raise SceneError(f"--envmap {envmap}: no such file (expected an image file .exr/.hdr/.pfm/.png, "
                         f"'studio' or 'none')")
    try:
        tex = Texture(file=p, name=p.name)
    except SceneError as e:
        raise SceneError(f"--envmap {envmap}: {str(e).removeprefix(str(p) + ': ')}") from None
    return EnvmapKernel(tex)


def set_environment(scene: Scene, envmap) -> Scene:
    """Replace the scene's environment light (constant, envmap or sky) by `envmap` (see environment_kernel)."""
    kernel = environment_kernel(envmap)
    for n in [n for n in scene.root.walk() if getattr(n.kernel, "environment", False)]:
        scene.remove_node(n)
    scene.add_node(Node("environment", kernel))
    return scene


def with_environment(scene, envmap=None, source=None):
    """Apply the `--envmap` choice to a loaded scene (in place; also returned).

    envmap: "auto" (the CLI's default): a glTF/GLB scene (`source` names the file) with no light source
    other than emissive surfaces gets the studio environment, with a SceneWarning saying so; any other
    scene with no emitter at all gets a SceneWarning that it renders black. "none": the scene as it is
    (only the no-light warning). "studio" or an image file: replaces (or adds) the scene's environment.
    None: nothing at all (load_file's default)."""
    if envmap is None:
        return scene
    name = str(source) if source is not None else getattr(scene, "name", "scene")
    envmap = str(envmap)
    if envmap not in ("auto", "none"):
        if not isinstance(scene, Scene):
            raise SceneError(f"{name}: --envmap {envmap}: scene arrays (.npz) have no scene graph to add a light "
                             f"to (use the scene file)")
        return set_environment(scene, envmap)
    found = scene_emitters(scene)
    gltf = source is not None and Path(str(source)).suffix.lower() in GLTF_EXTS
    lights = {k: n for k, n in found.items() if k not in SURFACE_EMITTERS}
    if envmap == "auto" and gltf and not lights and isinstance(scene, Scene):
        set_environment(scene, "studio")
        glow = " (its emissive surfaces are kept)" if found else ""
        warnings.warn(SceneWarning(f"{name}: the glTF file has no lights; rendering it under the default studio "
                                   f"environment{glow} (--envmap none: without it; --envmap FILE: another one)"),
                      stacklevel=2)
    elif not found:
        warnings.warn(SceneWarning(f"{name}: the scene has no light (no emitter, light or emissive medium): "
                                   f"it will render black"), stacklevel=2)
    return scene
