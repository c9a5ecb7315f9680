"""Image output/input.

.exr: linear float32 RGB via the OpenEXR 3.x bindings (ZIP compression).
.hdr: Radiance RGBE, read through imagecodecs.
.pfm: Portable Float Map, read and written here (the format is a three-line text
header and raw float32 rows, bottom row first; no library needed).
.png/.jpg/.jpeg: a display image, not data: exposure and a tone curve (codecs.display: srgb =
clamp to [0,1], reinhard, aces, agx), the sRGB OETF, 8 bit, via Pillow.
`read_image` returns linear float32 (H, W, 3) for all of them (8-bit files are decoded with the
inverse sRGB curve).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from .files import check_decoded_size
from .display import check_display, display8, srgb_oetf  # noqa: F401 - srgb_oetf: also imported from here

_LDR = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG"}


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


_LUT8 = None


def _lut8() -> tuple[np.ndarray, np.ndarray]:
    """8-bit value -> float32 (v / 255) and its sRGB-decoded value: 8-bit images are decoded by indexing these
    (the same float32 numbers as converting every texel, several times faster: fuzzing found a 669-byte JPEG
    of 65282x250 uniform pixels that took 10 s to convert texel by texel on a loaded machine)."""
    global _LUT8
    if _LUT8 is None:
        lin = np.arange(256, dtype=np.float32) / 255.0
        _LUT8 = (lin, srgb_to_linear(lin).astype(np.float32))
    return _LUT8


def _as_rgb(rgb) -> np.ndarray:
    a = np.asarray(rgb, dtype=np.float32)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise SceneError(f"write_image: expected an (H, W, 3) array, got shape {a.shape}")
    return np.ascontiguousarray(a[..., :3])


def write_image(path, rgb, channels: dict | None = None, tonemap: str = "srgb", exposure: float = 0.0) -> None:
    """Write an (H, W, 3) linear RGB image; `channels` (name -> (H, W) float array) are extra EXR
    channels after R, G, B (.exr only). `tonemap` and `exposure` (stops) are the display transform of
    8-bit files (.png/.jpg; codecs.display); .exr and .pfm stay linear, as rendered."""
    path = Path(path)
    ext = path.suffix.lower()
    tonemap, exposure = check_display(tonemap, exposure)
    a = _as_rgb(rgb)
    if channels and ext != ".exr":
        raise SceneError(f"{path}: extra channels ({', '.join(channels)}) need an .exr file, got {ext!r}")
    try:
        if ext == ".exr":
            import OpenEXR
            header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
            ch = {"RGB": a}
            ch.update({k: np.ascontiguousarray(v, np.float32) for k, v in (channels or {}).items()})
            with OpenEXR.File(header, ch) as f:
                f.write(str(path))
        elif ext == ".pfm":
            _write_pfm(path, a)
        elif ext in _LDR:
            from PIL import Image
            q = display8(a, tonemap, exposure)  # NaN (a renderer bug) shows black, +inf white
            kw = {"quality": 95} if _LDR[ext] == "JPEG" else {}
            Image.fromarray(q, "RGB").save(path, _LDR[ext], **kw)
        else:
            raise SceneError(f"{path}: unknown image extension {ext!r} (expected .exr, .pfm, .png or .jpg)")
    except OSError as e:
        raise SceneError(f"{path}: cannot write image ({e})") from None
    except RuntimeError as e:  # OpenEXR reports I/O failures as RuntimeError
        raise SceneError(f"{path}: cannot write image ({e})") from None


def _read_pfm(path: Path) -> np.ndarray:
    """Portable Float Map: "PF" (RGB) or "Pf" (grey), "width height", and a scale whose
    sign gives the byte order (negative: little endian), whitespace-separated (one per
    line by convention), one whitespace character, then width * height * channels
    float32 values, rows from the bottom up."""
    import re
    data = path.read_bytes()
    m = re.match(rb"(P[Ff])\s+(\d+)\s+(\d+)\s+([-+0-9.eE]+)\s", data[:256])
    if m is None:
        raise SceneError(f"{path}: not a PFM file (expected a header 'PF' or 'Pf', 'width height', 'scale'; "
                         f"got {data[:24]!r})")
    w, h = int(m.group(2)), int(m.group(3))
    try:
        scale = float(m.group(4))
    except ValueError:
        scale = 0.0
    if w < 1 or h < 1 or scale == 0 or not np.isfinite(scale):
        raise SceneError(f"{path}: bad PFM header: size {w}x{h}, scale {m.group(4).decode()} (expected a "
                         f"positive size and a non-zero scale)")
    ch = 3 if m.group(1) == b"PF" else 1
    n, pos = w * h * ch, m.end()
    if len(data) - pos < 4 * n:
        raise SceneError(f"{path}: truncated PFM data: {len(data) - pos} bytes for {w}x{h}x{ch} floats "
                         f"({4 * n} expected)")
    a = np.frombuffer(data, dtype="<f4" if scale < 0 else ">f4", count=n, offset=pos).reshape(h, w, ch)
    a = np.ascontiguousarray(a[::-1], dtype=np.float32)  # the file's first row is the bottom one
    return np.repeat(a, 3, axis=2) if ch == 1 else a


def _write_pfm(path: Path, a: np.ndarray) -> None:
    with open(path, "wb") as f:
        f.write(b"PF\n%d %d\n-1.0\n" % (a.shape[1], a.shape[0]))
        f.write(np.ascontiguousarray(a[::-1], dtype="<f4").tobytes())
def write_aovs(path, aovs: dict) -> None:
    """Write the AOVs (Session.aovs()) as one EXR: float channels depth, normal.X/Y/Z,
    albedo.R/G/B and uint32 prim_id and shape_id (-1, none, becomes 0xffffffff)."""
    path = Path(path)
    if path.suffix.lower() != ".exr":
        raise SceneError(f"{path}: AOVs are written as .exr (float channels), got {path.suffix!r}")
    ch = {"depth": np.ascontiguousarray(aovs["depth"], np.float32)}
    for name, key, comps in (("normal", "normal", "XYZ"), ("albedo", "albedo", "RGB")):
        for i, c in enumerate(comps):
            ch[f"{name}.{c}"] = np.ascontiguousarray(aovs[key][..., i], np.float32)
    for key in ("prim_id", "shape_id"):
        ch[key] = np.ascontiguousarray(aovs[key]).astype(np.int64).astype(np.uint32)
    try:
        import OpenEXR
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        with OpenEXR.File(header, ch) as f:
            f.write(str(path))
    except (OSError, RuntimeError) as e:
        raise SceneError(f"{path}: cannot write image ({e})") from None


def _read_hdr(path: Path) -> np.ndarray:
    """Radiance RGBE (.hdr), through imagecodecs (well kept; Pillow has no RGBE reader)."""
    import imagecodecs
    try:
        a = imagecodecs.rgbe_decode(path.read_bytes())
    except Exception as e:  # imagecodecs raises its own error types
        raise SceneError(f"{path}: not a readable Radiance HDR file ({e})") from None
    return np.ascontiguousarray(a[..., :3], dtype=np.float32)


def read_image(path) -> np.ndarray:
    path = Path(path)
    ext = path.suffix.lower()
    if not path.is_file():
        raise SceneError(f"{path}: file not found")
    if ext == ".hdr":
        return _read_hdr(path)
    if ext == ".pfm":
        return _read_pfm(path)
    if ext == ".exr":
        import OpenEXR
        try:
            # the header first: its data window says how much the read allocates (as float32, up to four
            # channels, plus our RGB copy)
            with OpenEXR.File(str(path), header_only=True) as f:
                (x0, y0), (x1, y1) = f.header()["dataWindow"]
            w, h = int(x1) - int(x0) + 1, int(y1) - int(y0) + 1
            if w < 1 or h < 1:
                raise SceneError(f"{path}: EXR data window is empty ({w} x {h} pixels)")
            check_decoded_size(path, w * h * 28, f"an EXR image of {w} x {h} pixels")
            with OpenEXR.File(str(path)) as f:
                ch = f.channels()
                if "RGB" in ch or "RGBA" in ch:
                    px = ch["RGB" if "RGB" in ch else "RGBA"].pixels[..., :3]
                elif "Y" in ch:
                    px = np.repeat(ch["Y"].pixels[..., None], 3, axis=2)
                else:
                    raise SceneError(f"{path}: EXR has no RGB or Y channels (has {', '.join(map(repr, ch))})")
        except SceneError:
            raise
        except (RuntimeError, ValueError, TypeError, OSError, KeyError) as e:  # OpenEXR: RuntimeError; ValueError for 0 parts
            raise SceneError(f"{path}: not a readable EXR file ({' '.join(str(e).split())})") from None
        return np.ascontiguousarray(px, dtype=np.float32)
    if ext in _LDR:
        from PIL import Image
        try:
            with Image.open(path) as im:  # lazy: the header only, until convert()
                w, h = im.size
                check_decoded_size(path, w * h * 15, f"an image of {w} x {h} pixels")  # 8-bit RGB + float32 RGB
                u8 = np.asarray(im.convert("RGB"))
        except SceneError:
            raise
        except Exception as e:  # noqa: BLE001 - Pillow's decoders also raise SyntaxError, ValueError, EOFError, struct.error
            raise SceneError(f"{path}: not a readable image ({' '.join(str(e).split())})") from None
        return _lut8()[1][u8]
    raise SceneError(f"{path}: unknown image extension {ext!r} (expected .exr, .hdr, .pfm, .png or .jpg)")


def read_texture(path, srgb=None) -> np.ndarray:
    """A texture file as linear float32 RGBA (H, W, 4), row 0 at the top.
    8-bit (and 16-bit) PNG/JPEG/TGA/BMP are decoded from sRGB unless srgb=False;
    EXR is linear float. A missing alpha channel is 1."""
    path = Path(path)
    ext = path.suffix.lower()
    if not path.is_file():
        raise SceneError(f"{path}: texture file not found")
    if ext in (".exr", ".hdr", ".pfm"):
        rgb = read_image(path)
        return np.concatenate([rgb, np.ones(rgb.shape[:2] + (1,), np.float32)], axis=2)
    if ext in _LDR or ext in (".tga", ".bmp"):
        from PIL import Image
        try:
            with Image.open(path) as im:
                wide = im.mode.startswith("I;16") or im.mode == "I"
                if wide:
                    a = np.asarray(im, dtype=np.float32) / 65535.0
                else:
                    u8 = np.asarray(im.convert("RGBA"))
        except Exception as e:  # noqa: BLE001 - Pillow's decoders also raise SyntaxError, ValueError, EOFError, struct.error
            raise SceneError(f"{path}: not a readable image ({' '.join(str(e).split())})") from None
        if not wide:  # 8-bit: by table (_lut8), alpha linear
            lin, dec = _lut8()
            a = lin[u8]
            if srgb is None or srgb:
                a[..., :3] = dec[u8[..., :3]]
            return a
        if a.ndim == 2:  # 16-bit grey
            a = np.stack([a, a, a, np.ones_like(a)], axis=2)
        if srgb is None or srgb:
            a[..., :3] = srgb_to_linear(a[..., :3])
        return np.ascontiguousarray(a, dtype=np.float32)
    raise SceneError(f"{path}: unknown texture format {ext!r} (expected .png, .jpg, .tga, .bmp, .exr, .hdr or .pfm)")
