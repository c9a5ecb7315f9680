"""The `hybridgi` command line (console script `hybridgi`, or `python3 -m hybridgi`).

    hybridgi render [SCENE] -o out.exr --spp 64      # no SCENE: the built-in Cornell box
    hybridgi render scene.json --frames 0:24 -o out_%04d.exr   # animation frames
    hybridgi convert scene.xml scene.json            # any scene -> hybridgi's JSON format
    hybridgi convert scene.json scene.npz            # serialized scene arrays
    hybridgi info scene.json
    hybridgi view [SCENE]                            # interactive viewer in the browser (docs/viewer.md)

Scene files load by extension (.json, .xml = Mitsuba 3, .gltf/.glb, .npz scene arrays);
the names cornell-box, fig8-down, fig8-up, smoke-room and aquarium stand for the built-in scenes.
`--lenient` (render, convert, info) turns "not supported yet" errors of importers into
warnings and skips those elements.

Errors the user can fix (bad scene, bad option, unwritable output) print one
line `hybridgi: error: <message>` on stderr and exit with 2; a bug in hybridgi
prints one line and exits with 1 (`hybridgi --debug ...` adds the traceback).
Rendering runs in passes; Ctrl-C stops after the current pass and still writes
the image rendered so far (exit code 130).
"""
from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path

import click

from . import __version__
from .scene.graph import BVH_BUILDERS, INTEGRATORS, LIGHT_SELECTIONS, SAMPLERS

PROG = "hybridgi"
IMAGE_EXTS = (".exr", ".png", ".jpg", ".jpeg")
PASS_SECONDS = 0.5  # target duration of one render pass (progress/Ctrl-C granularity)
EXIT_USER, EXIT_INTERNAL, EXIT_INTERRUPTED = 2, 1, 130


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

    from .loaders import FORMATS
    mod = importlib.import_module(f".loaders.{FORMATS[ext]}", __package__)
    params = inspect.signature(mod.load_file).parameters
    return "lenient" in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


def _load(load, path, lenient: bool):
    """load(path), or load(path, lenient=True) with --lenient (so plain one-argument loaders still fit)."""
    return load(path, lenient=True) if lenient else load(path)


def _load_scene(path: str | None, lenient: bool = False):
    import hybridgi
    from .errors import SceneWarning
    if path is None:
        return hybridgi.cornell_box()
    if not path.strip():
        raise UserError("the scene file name is empty")
    from .scenes import BUILTIN
    if path in BUILTIN and not Path(path).exists():  # a built-in scene (a file of that name wins)
        if lenient:
            warnings.warn(f"{path}: --lenient has no effect on built-in scenes", SceneWarning)
        return BUILTIN[path]()
    from .loaders import FORMATS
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
    from . import _core
    from .errors import HybridGIError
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


def _stats_block(st: dict, out: Path, spp_target: int) -> str:
    rows = [
        ("time", f"{st.get('time_s', 0.0):.3f} s"),
        ("spp", f"{st.get('spp', 0)}" + (f" of {spp_target}" if st.get("spp", 0) != spp_target else "")),
        ("samples/s", _fmt_rate(st.get("samples_per_s", 0.0))),
        ("MRays/s", f"{st.get('mrays_per_s', 0.0):.2f}"),
        ("primitives", f"{st.get('primitives', 0)}"),
        ("BVH build", f"{st.get('bvh_build_ms', 0.0):.2f} ms ({st.get('bvh_builder', '?')})"),
        ("SAH cost", f"{st.get('sah_cost', 0.0):.2f}"),
        ("device", f"{st.get('device', '?')}"),
        ("output", str(out)),
    ]
    return "\n".join(f"  {k:<11} {v}" for k, v in rows)


# --------------------------------------------------------------------------- commands
_LENIENT_HELP = ("Importers (Mitsuba XML, ...): skip elements hybridgi does not support yet, "
                 "with a warning each, instead of failing.")

@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show the traceback of internal errors.")
@click.version_option(__version__, prog_name=PROG, message="%(prog)s %(version)s")
def cli(debug):
    """hybridgi: physically based global illumination renderer (CPU and CUDA)."""


@cli.command()
@click.argument("scene", required=False, metavar="[SCENE]")
@click.option("-o", "--output", metavar="FILE",
              help="Output image: .exr (linear float) or .png/.jpg (sRGB). Default: <scene name>.exr.")
@click.option("--spp", type=click.IntRange(min=1), default=64, show_default=True, help="Samples per pixel.")
@click.option("--max-depth", type=int, default=None, callback=_max_depth, metavar="D",
              help="Longest path (Mitsuba's meaning; -1 = unbounded). Default: the scene's integrator.")
@click.option("--width", type=click.IntRange(1, 16384), default=None, help="Image width (overrides the camera's).")
@click.option("--height", type=click.IntRange(1, 16384), default=None, help="Image height (overrides the camera's).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Random seed.")
@click.option("--threads", type=click.IntRange(1, 1024), default=None, help="CPU threads. Default: all cores.")
@click.option("--device", type=click.Choice(["cpu", "cuda", "auto"]), default="auto", show_default=True,
              help="auto = CUDA when a usable GPU is present, else CPU.")
@click.option("--direct", type=click.Choice(["one", "all"]), default=None,
              help="Direct lighting: one shadow ray to a light chosen at random (one) or one per light (all). "
                   "Default: the scene's integrator.")
@click.option("--light-selection", type=click.Choice(LIGHT_SELECTIONS), default=None,
              help="How `one` picks the light: uniformly (the paper's) or in proportion to emitted power. "
                   "Default: the scene's integrator.")
@click.option("--integrator", type=click.Choice(INTEGRATORS), default=None,
              help="raycast (direct lighting, no secondary rays), whitted (direct + ideal reflection/refraction), "
                   "path (path tracing), bdpt (bidirectional) volpath (path tracing with participating media) or dvr "
                   "(direct volume rendering: emission-absorption along camera rays). "
                   "Default: the scene's integrator.")
@click.option("--sampler", type=click.Choice(SAMPLERS), default=None,
              help="Random numbers: independent (PCG32) or sobol (Owen-scrambled Sobol points: less noise at the "
                   "same spp). Default: the scene's integrator.")
@click.option("--aov", "aov_out", metavar="FILE.exr", default=None,
              help="raycast: also write the arbitrary outputs to this EXR (channels depth, normal.X/Y/Z, "
                   "albedo.R/G/B, prim_id).")
@click.option("--lenient", is_flag=True, help=_LENIENT_HELP)
@click.option("--frames", default=None, metavar="A:B[:S]",
              help="Render animation frames A, A+S, ... before B (like a Python range) at time frame / fps; "
                   "-o then takes a frame-number pattern such as out_%04d.exr.")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), default=24.0, show_default=True,
              help="Frames per second of --frames.")
@click.option("--bvh-builder", type=click.Choice(BVH_BUILDERS), default=None,
              help="BVH builder (default: the scene's; binned on the CPU, ploc on CUDA).")
@click.option("--tf", "tf", default=None, metavar="PRESET|FILE",
              help="Volume files: the transfer function, a preset (bone, skin, mri, grayscale) or a 1-D image "
                   "(.png/.exr) or a .json transfer-function object. Default: grayscale.")
@click.option("--window", nargs=2, type=float, default=None, metavar="CENTRE WIDTH",
              help="Volume files: the transfer function's window/level in data units. Default: the preset's.")
@click.option("--opacity-scale", type=click.FloatRange(min=0), default=None,
              help="Volume files: multiplies the transfer function's opacity.")
@click.option("--step", type=click.FloatRange(1e-3, 1e3), default=None,
              help="dvr integrator: ray-marching step in voxels (default 0.5).")
def render(scene, output, spp, max_depth, width, height, seed, threads, device, direct, light_selection, integrator,
           sampler, aov_out, lenient, frames, fps, bvh_builder, tf, window, opacity_scale, step):
    """Render SCENE (.json, Mitsuba .xml, .gltf/.glb scene or .npz scene arrays, or a built-in scene:
    cornell-box, fig8-down, fig8-up, smoke-room, aquarium; default: the Cornell box), or a scalar volume
    (.nrrd, .nhdr, .npy, ...) by direct volume rendering (--integrator dvr, the default for volumes) or as
    a lit, scattering medium (--integrator volpath) through the transfer function --tf."""
    frame_list = _parse_frames(frames) if frames is not None else None
    if output is None:
        stem = Path(scene).stem if scene else "cornell_box"
        output = f"{stem}_%04d.exr" if frame_list is not None else f"{stem}.exr"
    if frame_list is not None:
        paths = [_frame_path(output, f) for f in frame_list]
        if len(set(paths)) != len(paths):
            raise UserError(f"{output}: several frames would write the same file; put a frame number pattern "
                            f"such as %04d in the output name")
        out = _check_output(paths[0], IMAGE_EXTS, "image")
    else:
        out = _check_output(output, IMAGE_EXTS, "image")
    device = _resolve_device(device)
    import hybridgi
    from tqdm import tqdm

    from .scenes.volume import is_volume_file
    if scene is not None and is_volume_file(scene):
        sc = _volume_scene(scene, tf, window, opacity_scale, integrator or "dvr")
    else:
        if tf is not None or window is not None or opacity_scale is not None:
            raise UserError("--tf, --window and --opacity-scale apply to volume files (.nrrd, .nhdr, .npy); "
                            f"{scene or 'the Cornell box'} is a scene (set a dvr medium's transfer_function there)")
        sc = _load(_load_scene, scene, lenient)
    if step is not None:
        sc.integrator.step = step
    if width is not None:
        sc.camera.width = width
    if height is not None:
        sc.camera.height = height
    if direct is not None:
        sc.integrator.direct = direct
    if sampler is not None:
        sc.integrator.sampler = sampler
    if light_selection is not None:
        sc.integrator.light_selection = light_selection
    if integrator is not None:
        sc.integrator.type = integrator
    aov_path = None
    if aov_out is not None:
        aov_path = _check_output(aov_out, (".exr",), "AOV image")
        if sc.integrator.type != "raycast":
            raise UserError(f"--aov: AOVs come from the raycast integrator (the scene's is "
                            f"'{sc.integrator.type}'; add --integrator raycast)")
        if frame_list is not None:
            raise UserError("--aov writes one image; it cannot be combined with --frames")
    if sc.integrator.moment and (out.suffix.lower() != ".exr" or frame_list is not None):
        raise UserError(f"{scene}: the scene's integrator keeps the moments of the samples (Mitsuba's 'moment'), "
                        f"which are written as extra channels of one EXR image: give -o FILE.exr"
                        + (" without --frames" if frame_list is not None else ""))
    if frame_list is not None and not isinstance(sc, hybridgi.Scene):
        raise UserError(f"{scene}: scene arrays (.npz) have no scene graph to animate (--frames needs a scene file)")
    session = hybridgi.Session(sc, seed=seed, threads=threads, device=device, max_depth=max_depth,
                               bvh_builder=bvh_builder)
    if frame_list is not None:
        return _render_frames(session, sc, scene, frame_list, fps, spp, [Path(p) for p in paths])
    cam = sc.camera
    click.echo(f"{PROG}: rendering {scene or 'the Cornell box'} at {cam.width}x{cam.height}, {spp} spp "
               f"on {device}", err=True)
    with _StopFlag() as stop:
        with tqdm(total=spp, unit="spp", file=sys.stderr, dynamic_ncols=True, leave=True, disable=None,
                  bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} spp [{elapsed}<{remaining}, {rate_fmt}]") as bar:
            done = render_passes(session, spp, stop, bar)
        img = session.image()
        extra = _moment_channels(session) if sc.integrator.moment else None
        _atomic_write(out, lambda tmp: hybridgi.write_image(tmp, img, extra))
        if aov_path is not None:
            from .codecs.image import write_aovs
            aovs = session.aovs()
            _atomic_write(aov_path, lambda tmp: write_aovs(tmp, aovs))
    st = session.stats
    click.echo(f"{PROG}: rendered {cam.width}x{cam.height}, {done} spp -> {out}")
    click.echo(_stats_block(st, out.resolve(), spp))
    if stop.requested:
        click.echo(f"{PROG}: interrupted: wrote the image after {done} of {spp} spp to {out}", err=True)
        click.get_current_context().exit(EXIT_INTERRUPTED)


def _volume_scene(path: str, tf, window, opacity_scale, integrator: str):
    """The scene `hybridgi render volume.nrrd --tf ...` renders (scenes/volume.py)."""
    from .scene.transfer_functions import PRESETS, TransferFunction, transfer_function
    from .scenes.volume import volume_scene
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


def _moment_channels(session) -> dict:
    """m2.R/G/B (mean of the squared samples) and variance.R/G/B (of the pixel mean) for the EXR."""
    mo = session.moments()
    return {f"{k}.{c}": mo[k][..., i] for k in ("m2", "variance") for i, c in enumerate("RGB")}


def _parse_frames(text: str) -> list[int]:
    """'A:B' or 'A:B:S' (a Python range) or one frame 'N'."""
    parts = text.split(":")
    try:
        nums = [int(p) for p in parts]
    except ValueError:
        raise UserError(f"--frames {text!r}: expected A:B or A:B:S with integers (e.g. 0:24), or one frame number") \
            from None
    if len(nums) == 1:
        return nums
    if len(nums) not in (2, 3) or (len(nums) == 3 and nums[2] <= 0):
        raise UserError(f"--frames {text!r}: expected A:B or A:B:S with a step S >= 1")
    frames = list(range(*nums))
    if not frames:
        raise UserError(f"--frames {text!r}: no frames (the end B is exclusive and must be greater than A)")
    return frames


def _frame_path(pattern: str, frame: int) -> str:
    """The output name of a frame: printf-style `%d`/`%04d` in the pattern."""
    import re
    if len(re.findall(r"%0?\d*d", pattern)) != 1 or "%" in re.sub(r"%0?\d*d", "", pattern):
        raise UserError(f"{pattern}: an output name for --frames needs exactly one frame number pattern "
                        f"such as %04d (e.g. out_%04d.exr)")
    return pattern % frame


def _render_frames(session, sc, scene, frames, fps, spp, paths):
    """One image per frame: pose the scene at frame / fps, render spp, write; the BVH is refit or
    rebuilt per frame by the session's policy (docs/bvh.md)."""
    import hybridgi
    from tqdm import tqdm
    cam = sc.camera
    click.echo(f"{PROG}: rendering {len(frames)} frame(s) of {scene or 'the Cornell box'} at {cam.width}x{cam.height}, "
               f"{spp} spp, {fps:g} fps on {session.device}", err=True)
    done_frames = 0
    with _StopFlag() as stop:
        with tqdm(total=spp * len(frames), unit="spp", file=sys.stderr, dynamic_ncols=True, leave=True,
                  disable=None) as bar:
            for f, path in zip(frames, paths):
                session.set_time(f / fps)
                session.reset()
                done = render_passes(session, spp, stop, bar)
                img = session.image()
                _atomic_write(path, lambda tmp: hybridgi.write_image(tmp, img))
                st = session.stats
                done_frames += 1
                tqdm.write(f"{PROG}: frame {f} (t = {f / fps:.4g} s): {done} spp -> {path} "
                           f"[BVH {st['bvh_update']} {st['bvh_build_ms']:.2f} ms]")
                if stop.requested:
                    break
    st = session.stats
    click.echo(f"{PROG}: rendered {done_frames} frame(s) -> {paths[0]} ... {paths[done_frames - 1]}")
    click.echo(f"  BVH        {st.get('bvh_builds', 0)} build(s), {st.get('bvh_refits', 0)} refit(s), "
               f"builder {st.get('bvh_builder', '?')}")
    if stop.requested:
        click.echo(f"{PROG}: interrupted: wrote {done_frames} of {len(frames)} frames", err=True)
        click.get_current_context().exit(EXIT_INTERRUPTED)


@cli.command()
@click.argument("input", metavar="IN")
@click.argument("output", metavar="OUT")
@click.option("--lenient", is_flag=True, help=_LENIENT_HELP)
def convert(input, output, lenient):
    """Convert scene IN to OUT.json (hybridgi's scene format) or OUT.npz (serialized scene arrays).

    Mesh files of IN are referenced from OUT.json by paths relative to OUT's folder; generated
    meshes (and meshes changed on loading, e.g. flipped normals) are written inline."""
    import hybridgi
    out = _check_output(output, (".json", ".npz"), "scene")
    sc = _load(_load_scene, input, lenient)
    if out.suffix.lower() == ".json":
        from .loaders.json_writer import write_file
        from .render import SerializedScene
        if isinstance(sc, SerializedScene):
            raise UserError(f"{input}: scene arrays (.npz) have no scene graph left to write as JSON "
                            f"(convert the original scene file instead)")
        # the temporary file is in OUT's folder, so relative mesh paths come out right
        _atomic_write(out, lambda tmp: write_file(sc, tmp))
    else:
        _atomic_write(out, lambda tmp: hybridgi.save_scene_arrays(sc, tmp))
    click.echo(f"{PROG}: wrote {out}")


@cli.command()
@click.argument("scene")
@click.option("--lenient", is_flag=True, help=_LENIENT_HELP)
def info(scene, lenient):
    """Print what SCENE contains: nodes, triangles, lights, camera."""
    import numpy as np

    from .render import SerializedScene
    from .scene.graph import MeshKernel
    from .scene.storage import SceneStorages, light_view, record_dtypes

    sc = _load(_load_scene, scene, lenient)
    rows = [("scene", f"{sc.name} ({scene})")]
    if isinstance(sc, SerializedScene):
        a = sc.arrays()
        rows.append(("nodes", "- (scene arrays have no graph)"))
    else:
        nodes = sc.nodes()[1:]  # without the root
        meshes = [n for n in nodes if isinstance(n.kernel, MeshKernel)]
        kernels = {id(n.kernel): n.kernel for n in meshes}
        from .scene.analytic import ShapeKernel
        n_shapes = sum(isinstance(n.kernel, ShapeKernel) for n in nodes)
        rows.append(("nodes", f"{len(nodes)} ({_n(len(meshes), 'mesh node')} "
                              f"using {_n(len(kernels), 'mesh kernel')}, {_n(n_shapes, 'shape node')})"))
        rows.append(("kernel tris", f"{sum(k.num_triangles for k in kernels.values())} "
                     f"(before instancing; {sum(k.num_vertices for k in kernels.values())} vertices)"))
        tr = sc.time_range()
        if tr is not None:
            rows.append(("animation", f"{_n(len(sc.animated_nodes()), 'animated node')}, keys from {tr[0]:g} "
                                      f"to {tr[1]:g} s"))
        a = SceneStorages(sc).arrays()
    c = record_dtypes()["constants"]
    tri = a["tri_material"] != c["FREED_TRIANGLE"]
    lights = a["lights"]
    area = light_view(lights[lights["type"] == c["LIGHT_AREA"]], "area")
    point = int(np.count_nonzero(lights["type"] == c["LIGHT_POINT"]))
    spot = int(np.count_nonzero(lights["type"] == c["LIGHT_SPOT"]))
    directional = int(np.count_nonzero(lights["type"] == c["LIGHT_DIRECTIONAL"]))
    constant = int(np.count_nonzero(np.isin(lights["type"], [c["LIGHT_CONSTANT"], c["LIGHT_ENVMAP"], c["LIGHT_SKY"]])))
    shape_lights = int(np.count_nonzero(lights["type"] == c["LIGHT_SHAPE"]))
    shapes = a.get("shapes")
    shapes = shapes[shapes["material"] != c["FREED_TRIANGLE"]] if shapes is not None else []
    names = {v: k for k, v in record_dtypes()["shapes"].items()}
    kinds = {}
    for t in (shapes["type"] if len(shapes) else []):
        kinds[names[int(t)]] = kinds.get(names[int(t)], 0) + 1
    rows += [
        ("triangles", f"{int(np.count_nonzero(tri))}"),
        ("shapes", f"{len(shapes)}" + (f" ({', '.join(f'{v} {k}' for k, v in sorted(kinds.items()))})" if kinds else "")),
        ("vertices", f"{len(a['positions'])}"),
        ("lights", f"{len(lights)} ({_n(len(area), 'area light')} with {_n(int(area['tri_count'].sum()), 'triangle')}, "
                   f"{_n(shape_lights, 'shape light')}, "
                   f"{_n(point, 'point light')}, {_n(spot, 'spot light')}, "
                   f"{_n(directional, 'directional light')}, {_n(constant, 'environment')})"),
        ("materials", f"{len(a['materials'])}"),
        ("camera", f"{sc.camera.width}x{sc.camera.height}, fov {sc.camera.fov:g} ({sc.camera.fov_axis})"),
        ("integrator", f"{sc.integrator.type}, max_depth {sc.integrator.max_depth}, "
                       f"rr_depth {sc.integrator.rr_depth}, direct {sc.integrator.direct} "
                       f"({sc.integrator.light_selection} light selection), absorption {'on' if sc.integrator.absorption else 'off'}"
                       + (f", light_length {sc.integrator.light_length}, eye_length {sc.integrator.eye_length}, "
                          f"mis {sc.integrator.mis}" if sc.integrator.type == "bdpt" else "")),
    ]
    click.echo("\n".join(f"{k:<12} {v}" for k, v in rows))


@cli.command()
@click.argument("scene", required=False, metavar="[SCENE]")
@click.option("--device", type=click.Choice(["cpu", "cuda", "auto"]), default="auto", show_default=True,
              help="auto = CUDA when a usable GPU is present, else CPU.")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="TCP port (0 = any free port).")
@click.option("--host", default=None, metavar="H",
              help="Listen on H (e.g. 0.0.0.0) instead of 127.0.0.1; then an access token, printed at start, "
                   "is required.")
@click.option("--no-browser", is_flag=True, help="Do not open a web browser.")
@click.option("--width", type=click.IntRange(1, 16384), default=None, help="Image width (overrides the camera's).")
@click.option("--height", type=click.IntRange(1, 16384), default=None, help="Image height (overrides the camera's).")
@click.option("--threads", type=click.IntRange(1, 1024), default=None, help="CPU threads. Default: all cores.")
@click.option("--lenient", is_flag=True, help=_LENIENT_HELP)
def view(scene, device, port, host, no_browser, width, height, threads, lenient):
    """Interactive viewer for SCENE in the web browser (default: the Cornell box); docs/viewer.md."""
    try:
        from .viewer.server import serve
    except ImportError as e:  # aiohttp is a dependency; a partial install may lack it
        raise UserError(f"the viewer needs the Python package aiohttp ({e}); pip install aiohttp") from None
    if host is not None and not host.strip():
        raise UserError("--host is empty (give an address such as 0.0.0.0, or leave it out for 127.0.0.1)")
    device = _resolve_device(device)
    _ctrl_c_stops()
    from .scenes.volume import is_volume_file
    if scene is not None and is_volume_file(scene):  # a volume: DVR, transfer function from the page
        sc = _volume_scene(scene, None, None, None, "dvr")
    else:
        sc = _load(_load_scene, scene, lenient)
    if width is not None:
        sc.camera.width = width
    if height is not None:
        sc.camera.height = height
    try:
        serve(sc, host=host, port=port, device=device, threads=threads, open_browser=not no_browser,
              echo=click.echo)  # click.echo flushes: the URL shows at once through pipes too
    except KeyboardInterrupt:
        click.echo(f"{PROG}: viewer stopped", err=True)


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


# --------------------------------------------------------------------------- entry point
def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code (the console script passes it to sys.exit)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    _limit_blas_threads()
    debug = "--debug" in argv
    warnings.showwarning = _show_warning
    from .errors import HybridGIError
    try:
        rv = cli.main(args=argv, prog_name=PROG, standalone_mode=False)
        return rv if isinstance(rv, int) else 0
    except SystemExit as e:  # sys.exit inside a command (e.g. the interrupted render)
        return e.code if isinstance(e.code, int) else (0 if e.code is None else EXIT_INTERNAL)
    except click.exceptions.Abort:  # Ctrl-C outside a render, or EOF at a prompt
        click.echo(f"{PROG}: interrupted", err=True)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        click.echo(f"{PROG}: interrupted", err=True)
        return EXIT_INTERRUPTED
    except click.exceptions.NoArgsIsHelpError as e:  # plain `hybridgi`: the help is the answer
        click.echo(e.format_message())
        return 0
    except click.ClickException as e:  # usage errors: bad option values, missing arguments
        _err(e.format_message())
        return EXIT_USER
    except (HybridGIError, UserError) as e:
        if debug:
            traceback.print_exc()
        _err(e)
        return EXIT_USER
    except OSError as e:  # output I/O not already turned into a HybridGIError
        if debug:
            traceback.print_exc()
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        _err(f"{where}{e.strerror or e}")
        return EXIT_USER
    except Exception as e:  # noqa: BLE001 - a bug: one line, the traceback on request
        if debug:
            traceback.print_exc()
        hint = "" if debug else " (run with --debug for the traceback)"
        click.echo(f"{PROG}: internal error: {type(e).__name__}: {_one_line(e)}{hint}", err=True)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
