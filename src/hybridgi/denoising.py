"""Denoising with Intel Open Image Denoise (OIDN 2.x, through PyPI's `pyoidn`; the optional extra `denoise`).

`denoise(image, albedo, normal)` runs OIDN's "RT" filter (the one trained on path-traced images) on a linear
HDR image, with the first-hit albedo and normal as auxiliary inputs when given (docs/denoise.md). The
renderer's AOVs are averaged over the pixel's samples, so at low spp they are noisy too; OIDN's guidance for
that case (OIDN README, "RT" filter, parameter `cleanAux`, and its example "Denoising with prefiltering") is
to denoise the albedo and the normal first, each with its own RT filter, and then filter the colour with
`cleanAux` on: the best quality, for about three times the work. That is the default here (`prefilter`);
`prefilter=False` hands them to OIDN as noisy (`cleanAux` off: faster, blurrier), `clean_aux=True` says they
are noise-free already (used as they are).

Devices: "cpu" (OIDN's CPU device, the images shared with it, no copy), "cuda" (OIDN's CUDA device) or
"auto" (the input's own device if it lives on a GPU, else CUDA where OIDN finds a supported CUDA device,
else the CPU). A CUDA-resident input (anything with `__dlpack__` on a CUDA device, e.g. a PyTorch tensor;
PyTorch is needed to hold it) is denoised where it is, with OIDN's device bound to PyTorch's current stream
and the result a tensor on the same device: no host round trip. A host array denoised on "cuda" is copied
to the GPU and back (OIDN's CUDA device cannot read host memory). Inputs are never modified.

Layer: between errors and everything else (numpy and errors only), so render, viewer and cli may use it.
"""
from __future__ import annotations

import threading

import numpy as np

from .errors import HybridGIError, MissingExtraError, SceneError

QUALITIES = ("high", "balanced", "fast")  # OIDN's filter qualities (balanced and fast: GPUs mainly)
DEVICES = ("cpu", "cuda", "auto")
INSTALL = "pip install hybridgi[denoise]"
_KDL_CUDA = 2  # DLPack's kDLCUDA device type

_lock = threading.RLock()  # OIDN devices and filters are reused; one call at a time uses them
_devices: dict = {}        # key -> _Device
_cuda_ok = None            # cached: does OIDN find a supported CUDA device 0


def _oidn():
    """The pyoidn module, or one clear error naming the extra."""
    try:
        import pyoidn
    except ImportError as e:
        raise MissingExtraError(f"denoising needs Intel Open Image Denoise's Python binding pyoidn, an optional "
                                f"dependency: {INSTALL} ({e})") from None
    except OSError as e:  # installed, but its bundled OIDN libraries do not load here
        raise MissingExtraError(f"pyoidn is installed but Open Image Denoise's libraries do not load ({e}); "
                                f"reinstall it: {INSTALL}") from None
    return pyoidn


def available() -> bool:
    """Whether denoising can run here (pyoidn imports and its CPU device is supported)."""
    try:
        return bool(_oidn().Device.is_cpu_available())
    except (MissingExtraError, OSError):
        return False


def cuda_supported() -> bool:
    """Whether OIDN's CUDA device supports CUDA device 0 here (False without pyoidn or a GPU)."""
    global _cuda_ok
    if _cuda_ok is None:
        try:
            _cuda_ok = bool(_oidn().Device.is_cuda_available(0))
        except (MissingExtraError, OSError, AttributeError):
            _cuda_ok = False
    return _cuda_ok


# ------------------------------------------------------------------------------------------ input checks
def _on_cuda(x) -> bool:
    """x lives on a CUDA device (DLPack's device type kDLCUDA)."""
    f = getattr(x, "__dlpack_device__", None)
    if f is None or isinstance(x, np.ndarray):
        return False
    try:
        return int(f()[0]) == _KDL_CUDA
    except Exception:  # noqa: BLE001 - a foreign object's protocol; not a CUDA array then
        return False


def _where(mask: np.ndarray) -> str:
    y, x = np.argwhere(mask)[0][:2]
    return f"{int(mask.sum())} value(s), the first at pixel (x={int(x)}, y={int(y)})"


def _host(name: str, a, shape=None) -> np.ndarray:
    """A host image as a C-contiguous float32 (H, W, 3) array; errors name the argument and what is wrong."""
    try:
        arr = np.asarray(a)
    except Exception as e:  # noqa: BLE001 - anything np.asarray refuses
        raise SceneError(f"denoise: {name} must be an (H, W, 3) array, got {type(a).__name__} ({e})") from None
    if arr.dtype.kind != "f":
        raise SceneError(f"denoise: {name} must be floating point (linear RGB: float16, float32 or float64), "
                         f"got {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise SceneError(f"denoise: {name} must have shape (H, W, 3), got {arr.shape}")
    if shape is not None and arr.shape != shape:
        raise SceneError(f"denoise: {name} has shape {arr.shape}, the image {shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    bad = ~np.isfinite(arr)
    if bad.any():
        raise SceneError(f"denoise: {name} has NaN or infinite values ({_where(bad.any(axis=2))})")
    return arr


def _check_range(name: str, arr: np.ndarray, hdr: bool) -> None:
    if hdr and (arr < 0).any():
        raise SceneError(f"denoise: {name} has negative values ({_where((arr < 0).any(axis=2))}); OIDN's HDR "
                         f"mode takes non-negative linear radiance")
    if not hdr and ((arr < 0) | (arr > 1)).any():
        raise SceneError(f"denoise: {name} has values outside [0, 1] "
                         f"({_where(((arr < 0) | (arr > 1)).any(axis=2))}); give hdr=True for linear radiance")


def _choice(value, values, name):
    if not isinstance(value, str) or value not in values:
        raise SceneError(f"denoise: {name} must be one of {', '.join(map(repr, values))}, got {value!r}")
    return value


def _flag(value, name):
    if not isinstance(value, (bool, np.bool_)):
        raise SceneError(f"denoise: {name} must be True or False, got {value!r}")
    return bool(value)


# ------------------------------------------------------------------------------------------ OIDN state
class _Device:
    """One committed OIDN device and its filters, reused across calls (creating a device and committing a
    filter of a new size are the expensive steps). Used under _lock only."""

    def __init__(self, oidn, kind: str, torch_device=None, stream=None):
        self.oidn = oidn
        if kind == "cpu":
            self.dev = oidn.Device(oidn.OIDN_DEVICE_TYPE_CPU)
        elif torch_device is not None:  # bound to the tensor's device and PyTorch's stream
            self.dev = oidn.Device.from_torch(torch_device, stream)
        else:
            self.dev = oidn.Device(oidn.OIDN_DEVICE_TYPE_CUDA)
        self.check("creating the device")
        self.dev.commit()
        self.check("committing the device")
        self.filters: dict = {}

    def check(self, what: str) -> None:
        msg = self.dev.get_error()
        if msg is not None:
            raise HybridGIError(f"denoise: OIDN failed {what}: {msg}")

    def filter(self, role: str):
        f = self.filters.get(role)
        if f is None:
            f = self.oidn.Filter(self.dev, self.oidn.OIDN_FILTER_TYPE_RT)
            self.check("creating a filter")
            self.filters[role] = f
        return f

    def run(self, role: str, images: dict, w: int, h: int, hdr: bool, clean_aux: bool, quality: str) -> None:
        """One RT filter execution; images: slot -> ndarray, tensor or pyoidn Buffer (all float3)."""
        o = self.oidn
        f = self.filter(role)
        for slot in ("color", "albedo", "normal"):
            if slot not in images:
                f.unset_image(slot)
        for slot, data in images.items():
            if isinstance(data, o.Buffer):
                f.set_image(slot, data, o.OIDN_FORMAT_FLOAT3, w, h)
            else:
                f.set_image(slot, data, o.OIDN_FORMAT_FLOAT3)
        if "color" in images:
            f.set_bool("hdr", hdr)
            f.set_bool("cleanAux", clean_aux)
        f.set_quality({"high": o.OIDN_QUALITY_HIGH, "balanced": o.OIDN_QUALITY_BALANCED,
                       "fast": o.OIDN_QUALITY_FAST}[quality])
        self.check(f"setting up the {role} filter")
        f.commit()
        self.check(f"committing the {role} filter")
        f.execute()
        self.check(f"running the {role} filter")


def _device(oidn, key, **kw) -> _Device:
    d = _devices.get(key)
    if d is None:
        d = _devices[key] = _Device(oidn, key[0], **kw)
    return d


def _pass_images(dev: _Device, color, albedo, normal, out, w, h, hdr, clean_aux, prefilter, quality):
    """The filters on images the device can address: prefilter the aux buffers in place (OIDN's example
    "Denoising with prefiltering"), then the colour, with cleanAux when they are clean or prefiltered."""
    if albedo is not None and prefilter:
        dev.run("albedo", {"albedo": albedo, "output": albedo}, w, h, hdr, False, quality)
        if normal is not None:
            dev.run("normal", {"normal": normal, "output": normal}, w, h, hdr, False, quality)
    imgs = {"color": color, "output": out}
    if albedo is not None:
        imgs["albedo"] = albedo
    if normal is not None:
        imgs["normal"] = normal
    dev.run("color", imgs, w, h, hdr, clean_aux or (prefilter and albedo is not None), quality)


# ------------------------------------------------------------------------------------------ the API
def denoise(image, albedo=None, normal=None, *, device: str = "auto", hdr: bool = True, clean_aux: bool = False,
            prefilter: bool | None = None, quality: str = "high"):
    """The image denoised by OIDN's RT filter: (H, W, 3) float32 linear RGB (a host array; a CUDA-resident
    input gives a tensor on its device). `albedo` (reflectance, [0, 1]) and `normal` (world or camera space,
    [-1, 1]) are the first non-specular hit's, averaged over the pixel like the image; both optional, but a
    normal needs the albedo (OIDN's rule); values outside those ranges are clipped. `hdr`: linear radiance
    (non-negative, any range; the default) or an image in [0, 1]. `clean_aux`: the aux buffers are noise-free
    (used as they are); otherwise `prefilter` (default True) denoises each first, OIDN's recommendation for
    noisy aux buffers, and False hands them to OIDN as noisy. `quality`: "high" (default), "balanced",
    "fast". `device`: "cpu", "cuda" or "auto" (module docstring). NaN or infinite inputs, negative radiance
    and mismatched shapes are SceneErrors; OIDN's own failures HybridGIErrors; a missing pyoidn names
    `pip install hybridgi[denoise]`."""
    device = _choice(device, DEVICES, "device")
    quality = _choice(quality, QUALITIES, "quality")
    hdr, clean_aux = _flag(hdr, "hdr"), _flag(clean_aux, "clean_aux")
    if prefilter is None:
        prefilter = not clean_aux
    prefilter = _flag(prefilter, "prefilter")
    if clean_aux and prefilter:
        raise SceneError("denoise: clean_aux=True says the aux buffers are noise-free; prefilter=True is for noisy "
                         "ones (give one of them)")
    if normal is not None and albedo is None:
        raise SceneError("denoise: a normal buffer needs an albedo buffer too (OIDN uses the normal only with the "
                         "albedo); give albedo=, or leave out normal")
    if clean_aux and albedo is None:
        raise SceneError("denoise: clean_aux=True without aux buffers (give albedo= and normal=)")
    if _on_cuda(image) and device != "cpu":
        return _denoise_cuda_tensor(image, albedo, normal, hdr, clean_aux, prefilter, quality)
    if _on_cuda(image):  # asked for the CPU: the image comes to the host (and CUDA aux buffers, below)
        image = _host_copy(image)
    color = _host("image", image)
    _check_range("image", color, hdr)
    aux = {}
    for name, a, lo in (("albedo", albedo, 0.0), ("normal", normal, -1.0)):
        if a is not None:
            aux[name] = np.clip(_host(name, _host_copy(a) if _on_cuda(a) else a, color.shape), lo, 1.0)
    oidn = _oidn()
    if device == "auto":
        device = "cuda" if cuda_supported() else "cpu"
    if device == "cuda" and not cuda_supported():
        raise HybridGIError("denoise: device 'cuda': OIDN finds no supported CUDA device here (use device='cpu' "
                            "or 'auto')")
    h, w = color.shape[:2]
    out = np.empty_like(color)
    with _lock:
        if device == "cpu":
            dev = _device(oidn, ("cpu",))
            _pass_images(dev, color, aux.get("albedo"), aux.get("normal"), out, w, h, hdr, clean_aux, prefilter,
                         quality)
            return out
        dev = _device(oidn, ("cuda",))
        bufs = {}
        try:  # host arrays -> OIDN buffers on the GPU -> host
            for name, arr in (("color", color), ("albedo", aux.get("albedo")), ("normal", aux.get("normal")),
                              ("output", None)):
                if name == "output" or arr is not None:
                    bufs[name] = oidn.Buffer(dev.dev, color.nbytes)
                    dev.check(f"allocating the {name} buffer on the GPU")
                    if arr is not None:
                        bufs[name].write(0, arr.nbytes, arr)
            dev.check("copying the images to the GPU")
            _pass_images(dev, bufs["color"], bufs.get("albedo"), bufs.get("normal"), bufs["output"], w, h, hdr,
                         clean_aux, prefilter, quality)
            bufs["output"].read(0, out.nbytes, out)
            dev.check("copying the result from the GPU")
        finally:
            for b in bufs.values():
                b.release()
        return out


def _host_copy(a) -> np.ndarray:
    """A CUDA-resident array on the host (what device='cpu' asks for)."""
    t = _torch_of(a)
    return t.detach().to("cpu").numpy()


def _torch_of(a):
    try:
        import torch
    except ImportError:
        raise HybridGIError("denoise: the image lives on a CUDA device (DLPack); PyTorch is needed to hand it to "
                            "OIDN there (pip install torch), or pass a host array") from None
    return a if isinstance(a, torch.Tensor) else torch.from_dlpack(a)


def _denoise_cuda_tensor(image, albedo, normal, hdr, clean_aux, prefilter, quality):
    """A CUDA-resident image denoised on its GPU, with OIDN's CUDA device bound to PyTorch's current stream:
    the images are shared with OIDN by their device pointers (no host round trip). Untested on the CPU-only
    CI machine: scripts/gpu_check.sh runs it (docs/denoise.md, "On a GPU")."""
    t = _torch_of(image)  # one clear error without PyTorch
    import torch
    oidn = _oidn()
    dev_t = t.device

    def prep(name, a, shape=None):
        x = _torch_of(a)
        if x.device != dev_t:
            raise SceneError(f"denoise: {name} is on {x.device}, the image on {dev_t}")
        if not x.is_floating_point():
            raise SceneError(f"denoise: {name} must be floating point (linear RGB), got {x.dtype}")
        if x.dim() != 3 or x.shape[2] != 3 or x.shape[0] < 1 or x.shape[1] < 1:
            raise SceneError(f"denoise: {name} must have shape (H, W, 3), got {tuple(x.shape)}")
        if shape is not None and tuple(x.shape) != shape:
            raise SceneError(f"denoise: {name} has shape {tuple(x.shape)}, the image {shape}")
        x = x.detach().to(torch.float32).contiguous()
        if not bool(torch.isfinite(x).all()):
            raise SceneError(f"denoise: {name} has NaN or infinite values")
        return x

    color = prep("image", t)
    if hdr and bool((color < 0).any()):
        raise SceneError("denoise: image has negative values; OIDN's HDR mode takes non-negative linear radiance")
    if not hdr and bool(((color < 0) | (color > 1)).any()):
        raise SceneError("denoise: image has values outside [0, 1]; give hdr=True for linear radiance")
    shape = tuple(color.shape)
    al = None if albedo is None else prep("albedo", albedo, shape).clamp(0.0, 1.0)  # new tensors: inputs kept
    nr = None if normal is None else prep("normal", normal, shape).clamp(-1.0, 1.0)
    if not oidn.Device.is_cuda_available(0 if dev_t.index is None else dev_t.index):
        raise HybridGIError(f"denoise: OIDN's CUDA device does not support {dev_t} (its image stays there; "
                            f"device='cpu' copies it to the host)")
    stream = torch.cuda.current_stream(dev_t)
    out = torch.empty_like(color)
    with _lock:
        dev = _device(oidn, ("cuda", dev_t.index, int(stream.cuda_stream)), torch_device=dev_t, stream=stream)
        _pass_images(dev, color, al, nr, out, shape[1], shape[0], hdr, clean_aux, prefilter, quality)
    return out
