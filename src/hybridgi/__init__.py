"""hybridgi: interactive physically based global illumination for hybrid scenes.

    import hybridgi
    scene = hybridgi.cornell_box()            # or hybridgi.load_file("scene.json")
    img = hybridgi.render(scene, spp=64)      # (H, W, 3) float32, linear RGB
    hybridgi.write_image("out.exr", img)
"""
from .errors import HybridGIError, MemoryLimitError, SceneError, SceneWarning
from .scene.animation import Animation
from .scene.graph import (AreaEmitter, BvhSettings, Camera, Component, ConstantLightKernel, DirectionalLightKernel, EnvmapKernel, Integrator, Material, MeshKernel,
                          Node, PointLightKernel, Scene, SpotLightKernel, SunskyKernel, Texture, TexturedParam)
from .math.transform import look_at
from .codecs.display import Image
from .render import Session, SerializedScene, load_scene_arrays, save_scene_arrays
from .render import render as _render_local
from .scene.analytic.julia import JuliaKernel
from .scene.analytic.mandelbulb import MandelbulbKernel
from .scene.analytic.sdf import SdfKernel

__version__ = "0.1.0"


def render(scene, spp: int = 16, seed: int = 0, max_depth=None, threads=None, device: str = "cpu", passes: int = 1,
           cluster=None, workers=None):
    """Render `spp` samples per pixel and return the (H, W, 3) float32 image. `cluster` None renders in this
    process; True starts an embedded Ray cluster on loopback with `workers` workers, an address ('auto',
    'host:port', 'ray://host:port') attaches to one (hybridgi.cluster, docs/cluster.md). Either way the image
    is the same, bit for bit (bdpt: to double rounding)."""
    if cluster is None or cluster is False:
        if workers is not None:
            raise SceneError("render: workers is for cluster rendering (give cluster=True or an address)")
        return _render_local(scene, spp, seed=seed, max_depth=max_depth, threads=threads, device=device, passes=passes)
    from .cluster import render_cluster
    res = render_cluster(scene, spp=spp, address=None if cluster is True else cluster, workers=workers,
                         device=device, seed=seed, max_depth=max_depth)
    return res.image()


def load_file(path, envmap=None, **kw) -> Scene:
    """Load a scene file, format by extension (JSON: docs/scene-format.md); errors name the file and field.
    envmap (the CLI's --envmap; docs/lights.md, "Default environment"): None (default) loads the file as it
    is; "auto" gives a glTF/GLB file without lights the built-in studio environment and warns (a SceneWarning)
    that any other scene without an emitter renders black; "studio" or an image file (.exr, .hdr, .pfm,
    .png) replaces the scene's environment light; "none" keeps the scene and only warns when it has no light."""
    from .loaders import load_file as _load
    return with_environment(_load(path, **kw), envmap, source=path)


def with_environment(scene, envmap="auto", source=None):
    """Apply an envmap choice ("auto", "studio", "none" or an image file; see load_file) to a loaded scene
    in place, and return it; `source` (the scene's file name) decides the glTF default of "auto"."""
    from .scenes.environment import with_environment as _w
    return _w(scene, envmap, source=source)


def load_dict(d, base_dir=None) -> Scene:
    """Build a scene from a Python dict with the same schema as the JSON files."""
    from .loaders.json_scene import load_dict as _load
    return _load(d, base_dir=base_dir)


def cornell_box() -> Scene:
    """The default scene: the Cornell box exactly as Mitsuba 3's `mitsuba.cornell_box()`."""
    from .scenes import cornell_box as _cb
    return _cb()


def denoise(image, albedo=None, normal=None, *, device: str = "auto", hdr: bool = True, clean_aux: bool = False,
            prefilter=None, quality: str = "high"):
    """The (H, W, 3) linear image denoised by Intel Open Image Denoise, guided by the first-hit albedo and
    normal where given (hybridgi.denoising.denoise has the details; docs/denoise.md). Needs the optional extra:
    pip install hybridgi[denoise]."""
    from .denoising import denoise as _d
    return _d(image, albedo, normal, device=device, hdr=hdr, clean_aux=clean_aux, prefilter=prefilter,
              quality=quality)


def write_image(path, rgb, channels=None, tonemap: str = "srgb", exposure: float = 0.0) -> None:
    """Write linear RGB as float EXR or tone-mapped sRGB PNG/JPEG, by extension; `channels`
    (name -> (H, W) array) are extra EXR channels. PNG/JPEG go through `exposure` (stops) and the tone
    curve `tonemap` ("srgb", "reinhard", "aces", "agx"; hybridgi.codecs.display); EXR stays linear."""
    from .codecs.image import write_image as _w
    _w(path, rgb, channels, tonemap=tonemap, exposure=exposure)


__all__ = ["Animation", "AreaEmitter", "BvhSettings", "Camera", "Component", "ConstantLightKernel", "DirectionalLightKernel", "EnvmapKernel", "HybridGIError", "Image", "Integrator", "JuliaKernel", "Material",
           "MandelbulbKernel", "MemoryLimitError", "MeshKernel", "Node", "PointLightKernel", "SpotLightKernel", "SunskyKernel", "Texture", "TexturedParam", "Scene", "SceneError", "SceneWarning", "SdfKernel", "SerializedScene", "Session", "cornell_box", "denoise", "load_dict",
           "load_file", "load_scene_arrays", "look_at", "render", "save_scene_arrays", "with_environment", "write_image"]
