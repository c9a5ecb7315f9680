"""What the commands share: exit codes, one-line errors, output checks and atomic writes, scene loading,
the device choice, the Ctrl-C stop flag and the pass schedule of a render."""
from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
import warnings
from pathlib import Path

import click

PROG = "hybridgi"
IMAGE_EXTS = (".exr", ".png", ".jpg", ".jpeg")
PASS_SECONDS = 0.5  # target duration of one render pass (progress/Ctrl-C granularity)
EXIT_USER, EXIT_INTERNAL, EXIT_INTERRUPTED = 2, 1, 130


def display_options(f):
    """--tonemap and --exposure: the display transform of 8-bit images (codecs.display), for render and view."""
    from ..codecs.display import EXPOSURE_RANGE, TONEMAPS
    f = click.option("--exposure", type=click.FloatRange(*EXPOSURE_RANGE), default=0.0, show_default=True,
                     metavar="STOPS", help="8-bit output: multiply the image by 2^STOPS before the tone curve.")(f)
    return click.option("--tonemap", type=click.Choice(TONEMAPS), default="srgb", show_default=True,
                        help="8-bit output (.png/.jpg): the tone curve before the sRGB encoding: srgb (clip at 1), "
                             "reinhard (x/(1+x)), aces (Narkowicz's ACES fit), agx (Blender's AgX base; bright "
                             "colours go to white). EXR output stays linear.")(f)


ENVMAP_HELP = ("The environment light: FILE (a lat-long .exr/.hdr/.pfm/.png image) replaces the scene's, 'studio' "
               "is the built-in neutral studio, 'none' keeps the scene as it is. Default: a glTF/GLB file without "
               "lights gets 'studio' (with a warning); any scene with no light at all is warned about.")


def envmap_option(f):
    """--envmap FILE|studio|none, for render and view (scenes/environment.py; docs/lights.md)."""
    return click.option("--envmap", default=None, metavar="FILE|studio|none", help=ENVMAP_HELP)(f)


def apply_envmap(sc, envmap: str | None, scene: str | None, volume: bool = False):
    """The scene with --envmap applied (None: the default policy, "auto"); a volume file's scene, built by
    hybridgi itself, is only changed by an explicit FILE or studio."""
    from ..scenes.environment import with_environment
    if envmap is not None and not envmap.strip():
        raise UserError("--envmap is empty (give an image file, 'studio' or 'none')")
    if volume and envmap in (None, "none"):
        return sc
    return with_environment(sc, "auto" if envmap is None else envmap,
                            source=scene if scene is not None else "the Cornell box")


class UserError(Exception):
    """An error in the user's input found by the CLI itself (exit code 2)."""


# --------------------------------------------------------------------------- helpers
def _limit_blas_threads() -> None:
    """OPENBLAS_NUM_THREADS=1 unless the user set it: numpy's BLAS threads would otherwise
    spin against the renderer's threads. numpy is already imported (with the hybridgi
    package) by the time this runs, so its OpenBLAS has read the environment already:
    also tell a loaded OpenBLAS directly (best effort, Linux only)."""
    if "OPENBLAS_NUM_THREADS" in os.environ:
        return
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        import ctypes
        with open("/proc/self/maps", encoding="utf-8") as f:
            libs = {ln.split()[-1] for ln in f if "openblas" in ln.lower() and ".so" in ln.split()[-1]}
        for lib in sorted(libs):
            h = ctypes.CDLL(lib)
            for sym in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                        "openblas_set_num_threads64_", "openblas_set_num_threads"):
                fn = getattr(h, sym, None)
                if fn is not None:
                    fn.argtypes, fn.restype = [ctypes.c_int], None
                    fn(1)
                    break
    except Exception:  # noqa: BLE001 - an optimisation only; never fail the command over it
        pass


def _one_line(msg) -> str:
    return " ".join(str(msg).split()) or "unknown error"


def _err(msg) -> None:
    click.echo(f"{PROG}: error: {_one_line(msg)}", err=True)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    click.echo(f"{PROG}: warning: {_one_line(message)}", err=True)


def _check_output(path: str, exts: tuple, what: str) -> Path:
    """Check an output path before any work: known extension, existing writable folder."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in exts:
        raise UserError(f"{path}: unsupported {what} extension {ext or '(none)'!r} (expected {', '.join(exts)})")
    if p.is_dir():
        raise UserError(f"{path}: is a folder (expected a {what} file name)")
    parent = p.parent
    if not parent.exists():
        raise UserError(f"{path}: output folder {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise UserError(f"{path}: output folder {str(parent)!r} is not a folder")
    try:  # a real probe: permissions, read-only file systems, root on /proc, ...
        fd, probe = tempfile.mkstemp(prefix=".hybridgi-probe-", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise UserError(f"{path}: cannot write to output folder {str(parent)!r} ({e.strerror or e})") from None
    return p


def _atomic_write(path: Path, write) -> None:
    """write(tmp_path) next to `path` (same extension), then rename over it: an interrupted or
    failed write never leaves a truncated file behind or destroys an older one."""
    tmp = path.with_name(f".{path.stem}.hybridgi-{os.getpid()}{path.suffix}")  # the writer creates it
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _accepts_lenient(ext: str) -> bool:
    """Whether the loader module of `ext` takes a `lenient` option."""
    import importlib
    import inspect

    from ..loaders import FORMATS
    mod = importlib.import_module(f"hybridgi.loaders.{FORMATS[ext]}")
    params = inspect.signature(mod.load_file).parameters
    return "lenient" in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


def _load(load, path, lenient: bool):
    """load(path), or load(path, lenient=True) with --lenient (so plain one-argument loaders still fit)."""
    return load(path, lenient=True) if lenient else load(path)


def _load_scene(path: str | None, lenient: bool = False):
    import hybridgi
    from ..errors import SceneWarning
    if path is None:
        return hybridgi.cornell_box()
    if not path.strip():
        raise UserError("the scene file name is empty")
    from ..scenes import BUILTIN
    if path in BUILTIN and not Path(path).exists():  # a built-in scene (a file of that name wins)
        if lenient:
            warnings.warn(f"{path}: --lenient has no effect on built-in scenes", SceneWarning)
        return BUILTIN[path]()
    from ..loaders import FORMATS
    ext = Path(path).suffix.lower()
    if lenient and (ext not in FORMATS or not _accepts_lenient(ext)):
        warnings.warn(f"{path}: --lenient has no effect on {ext or 'extension-less'} scenes "
                      f"(their loader has nothing it skips)", SceneWarning)
        lenient = False
    if ext in FORMATS:
        return hybridgi.load_file(path, lenient=True) if lenient else hybridgi.load_file(path)
    if ext == ".npz":
        return hybridgi.load_scene_arrays(path)
    if not Path(path).exists():
        hint = f" (built-in scenes: {', '.join(BUILTIN)})" if not ext else ""
        raise UserError(f"{path}: scene file not found{hint}")
    known = " or ".join(sorted(FORMATS) + [".npz"])
    raise UserError(f"{path}: unsupported scene file extension {ext or '(none)'!r} "
                    f"(expected {known}; mesh files go into a scene's kernels)")


def _resolve_device(device: str) -> str:
    """'auto' -> 'cuda' when a CUDA device is usable, else 'cpu'; 'cuda' must be usable."""
    from .. import _core
    from ..errors import HybridGIError
    if device == "cpu":
        return device
    n, why = _core.cuda_device_count()
    if n > 0 and _core.cuda_available():
        return "cuda"
    if device == "cuda":
        raise HybridGIError(f"--device cuda: CUDA is not usable: {why or 'no CUDA device found'} "
                            f"(use --device cpu or auto)")
    return "cpu"


def _max_depth(ctx, param, value):
    if value is not None and value != -1 and value < 1:
        raise click.BadParameter(f"{value} is not -1 (unbounded) or an integer >= 1")
    return value


MAX_MEMORY_HELP = ("Stop with a one-line error, before allocating, when the render would hold more than SIZE "
                   "of host (or GPU) memory (e.g. 512M, 8G, 1.5GiB; binary units). Without it only the free "
                   "memory bounds it (docs/reliability.md, \"Memory limits\").")


def _max_memory(ctx, param, value):
    """--max-memory SIZE as bytes (hybridgi.render.parse_memory_size's units)."""
    if value is None:
        return None
    from ..errors import SceneError
    from ..render import parse_memory_size
    try:
        return parse_memory_size(value, "--max-memory")
    except SceneError as e:
        raise click.BadParameter(str(e).removeprefix("--max-memory ")) from None


def warn_invalid_samples(stats: dict) -> None:
    """The CLI's warning when a render dropped NaN, infinite or negative samples (Session.stats)."""
    n = stats.get("invalid_samples", 0)
    if n:
        click.echo(f"{PROG}: warning: {n} invalid sample{'s' if n != 1 else ''} (NaN, infinite or negative) "
                   f"were dropped; the image is finite, but the scene has a numerical problem "
                   f"(docs/integrators.md, \"Invalid samples\")", err=True)


class _StopFlag:
    """SIGINT handler for rendering: the first Ctrl-C asks to stop after the current pass;
    a second one aborts at once (KeyboardInterrupt, image not written)."""

    def __init__(self):
        self.requested = False
        self._old = None

    def __enter__(self):
        try:
            self._old = signal.signal(signal.SIGINT, self._handle)
        except ValueError:  # not the main thread (embedding): keep the default behaviour
            self._old = None
        return self

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        from tqdm import tqdm
        tqdm.write(f"{PROG}: interrupted: stopping after the current pass "
                   f"(press Ctrl-C again to abort without writing the image)", file=sys.stderr)

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


def render_passes(session, spp: int, stop: _StopFlag, progress=None, pass_seconds: float = PASS_SECONDS,
                  clock=time.perf_counter) -> int:
    """Render up to `spp` samples per pixel in passes: 1 spp first, then at most twice the
    previous pass, aiming at `pass_seconds` per pass (timed by `clock`). Returns the samples
    rendered; stops early (after a whole pass) when `stop.requested`."""
    done, n = 0, 1
    while done < spp and not stop.requested:
        n = max(1, min(n, spp - done))
        t0 = clock()
        session.render_pass(n)
        dt = clock() - t0
        done += n
        if progress is not None:
            progress.update(n)
        fit = int(pass_seconds * n / dt) if dt > 0 else 2 * n
        n = max(1, min(2 * n, fit))
    return done


def _n(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _fmt_rate(x: float) -> str:
    for div, unit in ((1e9, " G"), (1e6, " M"), (1e3, " k")):
        if x >= div:
            return f"{x / div:.3g}{unit}"
    return f"{x:.3g}"


_LENIENT_HELP = ("Importers (Mitsuba XML, ...): skip elements hybridgi does not support yet, "
                 "with a warning each, instead of failing.")


def _volume_scene(path: str, tf, window, opacity_scale, integrator: str):
    """The scene `hybridgi render volume.nrrd --tf ...` renders (scenes/volume.py)."""
    from ..scene.transfer_functions import PRESETS, TransferFunction, transfer_function
    from ..scenes.volume import volume_scene
    if not Path(path).is_file():
        raise UserError(f"{path}: volume file not found")
    what = "--tf"
    if tf is None or tf in PRESETS:
        t = TransferFunction(preset=tf or "grayscale", what=what)
    elif tf.lower().endswith(".json"):
        import json
        try:
            spec = json.loads(Path(tf).read_text())
        except (OSError, ValueError) as e:
            raise UserError(f"--tf {tf}: not a readable JSON transfer function ({e})") from None
        t = transfer_function(spec, f"--tf {tf}", base=Path(tf).parent)
    elif Path(tf).suffix.lower() in (".png", ".exr", ".jpg", ".hdr", ".pfm"):
        t = TransferFunction(image=tf, what=f"--tf {tf}")
    else:
        raise UserError(f"--tf: {tf!r} is neither a preset ({', '.join(PRESETS)}) nor a .png/.exr/.json file")
    if window is not None or opacity_scale is not None:
        kw = {}
        if window is not None:
            kw["window"] = tuple(window)
        if opacity_scale is not None:
            kw["opacity_scale"] = opacity_scale
        t = t.with_changes(**kw) if t.image is None else TransferFunction(points=t.points, window=kw.get(
            "window", t.window), opacity_scale=kw.get("opacity_scale", t.opacity_scale), what=what)
    return volume_scene(path, t, integrator=integrator)


def _ctrl_c_stops() -> None:
    """A long-running server must stop on Ctrl-C / SIGINT even if it was started with SIGINT
    ignored or blocked (both are inherited through exec, e.g. from a parent that ignores it)."""
    import signal
    try:
        if hasattr(signal, "pthread_sigmask"):
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
        signal.signal(signal.SIGINT, signal.default_int_handler)
    except (ValueError, OSError):  # not the main thread (embedded): leave it to the host
        pass


# --------------------------------------------------------------------------- --denoise (docs/denoise.md)
DENOISE_HELP = ("Denoise the image with Intel Open Image Denoise (pip install hybridgi[denoise]), guided by the "
                "albedo and normal AOVs the render accumulates: the output gets the denoised image.")
KEEP_NOISY_HELP = "With --denoise: also write the raw image, as <output stem>.noisy.<ext> next to the output."


def noisy_path(out: Path) -> Path:
    """--keep-noisy's file: out.exr -> out.noisy.exr (frame_0001.png -> frame_0001.noisy.png)."""
    return out.with_name(f"{out.stem}.noisy{out.suffix}")


def denoised_image(session) -> tuple:
    """(denoised image, a line saying what ran) for --denoise: Session.denoised with the session's AOVs."""
    from ..errors import HybridGIError
    try:
        session.aovs()
        guide = "albedo + normal, prefiltered"
    except HybridGIError:
        guide = "colour only: this render has no AOVs"
    t0 = time.perf_counter()
    img = session.denoised()
    return img, f"{(time.perf_counter() - t0) * 1e3:.0f} ms (Open Image Denoise, {guide})"


def write_outputs(session, out: Path, extra, display: dict, denoise: bool, keep_noisy: bool):
    """The output image (denoised with --denoise) and, with --keep-noisy, the raw one next to it; the extra
    EXR channels (the moments of the samples) go with the raw image. Returns the denoise line or None."""
    import hybridgi
    img = session.image()
    if not denoise:
        _atomic_write(out, lambda tmp: hybridgi.write_image(tmp, img, extra, **display))
        return None
    den, line = denoised_image(session)
    if keep_noisy:
        _atomic_write(noisy_path(out), lambda tmp: hybridgi.write_image(tmp, img, extra, **display))
    _atomic_write(out, lambda tmp: hybridgi.write_image(tmp, den, **display))
    return line
