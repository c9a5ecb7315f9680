"""`hybridgi render`: one image, or the frames of an animation; with the job flags (--checkpoint, --resume,
--time, --batch-spp, --cluster ...) a render of fixed batches (cli/jobs.py)."""
from __future__ import annotations

import sys
from pathlib import Path

import click

from ..scene.graph import BVH_BUILDERS, INTEGRATORS, LIGHT_SELECTIONS, SAMPLERS
from . import common
from .common import (DENOISE_HELP, EXIT_INTERRUPTED, IMAGE_EXTS, KEEP_NOISY_HELP, MAX_MEMORY_HELP, PROG, UserError,
                     _atomic_write, _check_output, _fmt_rate, _LENIENT_HELP, _load, _max_depth, _max_memory,
                     _resolve_device, _StopFlag, _volume_scene, display_options, envmap_option, apply_envmap, noisy_path,
                     render_passes, warn_invalid_samples, write_outputs)
from .jobs import (CHECKPOINT_EVERY, DEFAULT_SPP, job_flags, render_frames_on_cluster, render_job_cluster,
                   render_job_local)


@click.command("render")
@click.argument("scene", required=False, metavar="[SCENE]")
@click.option("-o", "--output", metavar="FILE",
              help="Output image: .exr (linear float) or .png/.jpg (8-bit sRGB through --exposure and --tonemap). "
                   "Default: <scene name>.exr.")
@click.option("--spp", type=click.IntRange(min=1), default=None,
              help="Samples per pixel. Default: 64; with --time, as many as the time allows; with --resume, the "
                   "checkpoint's.")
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
              help="Random numbers: sobol (Owen-scrambled Sobol points: less noise at the same spp) or independent "
                   "(PCG32, Mitsuba's default). Default: the scene's integrator (sobol unless the scene names one; "
                   "a Mitsuba file without a <sampler> gets independent).")
@click.option("--aov", "aov_out", metavar="FILE.exr", default=None,
              help="Also write the arbitrary outputs (any integrator) to this EXR (channels depth, normal.X/Y/Z, "
                   "albedo.R/G/B, prim_id, shape_id).")
@click.option("--denoise", is_flag=True, help=DENOISE_HELP)
@click.option("--keep-noisy", is_flag=True, help=KEEP_NOISY_HELP)
@click.option("--lenient", is_flag=True, help=_LENIENT_HELP)
@click.option("--frames", default=None, metavar="A:B[:S]",
              help="Render animation frames A, A+S, ... before B (like a Python range) at time frame / fps; "
                   "-o then takes a frame-number pattern such as out_%04d.exr.")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), default=24.0, show_default=True,
              help="Frames per second of --frames.")
@click.option("--bvh-builder", type=click.Choice(BVH_BUILDERS), default=None,
              help="BVH builder (default: the scene's; binned on the CPU, ploc on CUDA; sbvh: spatial splits, CPU).")
@click.option("--tf", "tf", default=None, metavar="PRESET|FILE",
              help="Volume files: the transfer function, a preset (bone, skin, mri, grayscale) or a 1-D image "
                   "(.png/.exr) or a .json transfer-function object. Default: grayscale.")
@click.option("--window", nargs=2, type=float, default=None, metavar="CENTRE WIDTH",
              help="Volume files: the transfer function's window/level in data units. Default: the preset's.")
@click.option("--opacity-scale", type=click.FloatRange(min=0), default=None,
              help="Volume files: multiplies the transfer function's opacity.")
@click.option("--step", type=click.FloatRange(1e-3, 1e3), default=None,
              help="dvr integrator: ray-marching step in voxels (default 0.5).")
@click.option("--checkpoint", metavar="FILE", default=None,
              help="Write the film's exact sums to FILE (atomically) at the start, every --checkpoint-every seconds, "
                   "on Ctrl-C and at the end; --resume FILE continues the render (docs/checkpoints.md).")
@click.option("--checkpoint-every", type=click.FloatRange(min=0, min_open=True), default=None, metavar="SECONDS",
              help=f"Seconds between checkpoints. Default: {CHECKPOINT_EVERY:g}.")
@click.option("--resume", metavar="FILE", default=None,
              help="Continue the render saved in checkpoint FILE (same scene and settings; spp, batch size and "
                   "tiles default to the checkpoint's) and keep checkpointing to it unless --checkpoint names another.")
@click.option("--time", "time_budget", type=click.FloatRange(min=0, min_open=True), default=None, metavar="SECONDS",
              help="Time budget: render whole batches while the next one fits in SECONDS (at most --spp if given).")
@click.option("--batch-spp", type=click.IntRange(1, 1 << 20), default=None, metavar="N",
              help="Samples per pixel of one batch (the unit of checkpoints, --time and cluster work). Default: "
                   "about spp/16 (at most 64) in this process; the cluster's choice with --cluster.")
@click.option("--cluster", is_flag=False, flag_value="local", default=None, metavar="[ADDRESS]",
              help="Render on a Ray cluster (pip install hybridgi[cluster]; docs/cluster.md): no value = an embedded "
                   "local cluster on loopback; 'auto' or ray://HOST:10001 attaches to a running one. Put SCENE before "
                   "it (or write --cluster=ADDRESS).")
@click.option("--workers", type=click.IntRange(min=1), default=None, metavar="N",
              help="--cluster: number of workers (default: one per CPU of the embedded cluster); --device applies "
                   "to each worker.")
@click.option("--tile", type=click.IntRange(1, 16384), default=None, metavar="N",
              help="--cluster: also split the film into N x N pixel tiles (for very large images).")
@display_options
@envmap_option
@click.option("--max-memory", "max_memory", default=None, metavar="SIZE", callback=_max_memory, help=MAX_MEMORY_HELP)
def render_cmd(scene, output, spp, max_depth, width, height, seed, threads, device, direct, light_selection, integrator,
               sampler, aov_out, denoise, keep_noisy, lenient, frames, fps, bvh_builder, tf, window, opacity_scale, step, checkpoint,
               checkpoint_every, resume, time_budget, batch_spp, cluster, workers, tile, tonemap, exposure, envmap, max_memory):
    """Render SCENE (.json, Mitsuba .xml, .gltf/.glb scene or .npz scene arrays, or a built-in scene:
    cornell-box, fig8-down, fig8-up, smoke-room, aquarium; default: the Cornell box), or a scalar volume
    (.nrrd, .nhdr, .npy, ...) by direct volume rendering (--integrator dvr, the default for volumes) or as
    a lit, scattering medium (--integrator volpath) through the transfer function --tf."""
    frame_list = _parse_frames(frames) if frames is not None else None
    if keep_noisy and not denoise:
        raise UserError("--keep-noisy keeps the raw image beside the denoised one: add --denoise")
    if denoise and (cluster is not None or resume is not None):
        raise UserError("--denoise: cluster workers and checkpoints do not carry the AOVs that guide the denoiser; "
                        "denoise without --cluster and --resume (or run hybridgi.denoise on the image)")
    job_given = [time_budget, checkpoint, checkpoint_every, resume, batch_spp, cluster, workers, tile]
    flags = None
    if any(v is not None for v in job_given):  # a render of fixed batches (cli/jobs.py)
        flags = job_flags(spp=spp, time_budget=time_budget, checkpoint=checkpoint, checkpoint_every=checkpoint_every,
                          resume=resume, cluster=cluster, workers=workers, batch_spp=batch_spp, tile=tile,
                          frames=frame_list is not None)
    spp = spp if spp is not None else DEFAULT_SPP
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
    display = {"tonemap": tonemap, "exposure": exposure}  # 8-bit files only: write_image keeps EXR linear
    if out.suffix.lower() == ".exr" and (tonemap != "srgb" or exposure != 0.0):
        click.echo(f"{PROG}: note: --tonemap/--exposure shape 8-bit images (.png/.jpg); the EXR {out} stays "
                   f"linear", err=True)
    if flags is not None:
        flags.display = display
    on_cluster = flags is not None and flags.cluster is not None
    device_arg, device = device, (device if on_cluster else _resolve_device(device))  # workers settle theirs
    import hybridgi
    from tqdm import tqdm

    from ..scenes.volume import is_volume_file
    if scene is not None and is_volume_file(scene):
        sc = apply_envmap(_volume_scene(scene, tf, window, opacity_scale, integrator or "dvr"), envmap, scene,
                          volume=True)
    else:
        if tf is not None or window is not None or opacity_scale is not None:
            raise UserError("--tf, --window and --opacity-scale apply to volume files (.nrrd, .nhdr, .npy); "
                            f"{scene or 'the Cornell box'} is a scene (set a dvr medium's transfer_function there)")
        sc = apply_envmap(_load(common._load_scene, scene, lenient), envmap, scene)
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
        if frame_list is not None:
            raise UserError("--aov writes one image; it cannot be combined with --frames")
        if flags is not None and (flags.resume is not None or on_cluster):
            raise UserError("--aov: AOVs are not kept in checkpoints nor sent by cluster workers; "
                            "render them without --resume and --cluster")
    if denoise:
        if sc.integrator.moment and not keep_noisy:
            raise UserError(f"{scene}: the scene's integrator keeps the moments of the samples, which describe the "
                            f"raw image: add --keep-noisy (they are written with it)")
        import hybridgi.denoising as _dn
        _dn._oidn()  # a missing extra is one line before any rendering
    if sc.integrator.moment and (out.suffix.lower() != ".exr" or frame_list is not None):
        raise UserError(f"{scene}: the scene's integrator keeps the moments of the samples (Mitsuba's 'moment'), "
                        f"which are written as extra channels of one EXR image: give -o FILE.exr"
                        + (" without --frames" if frame_list is not None else ""))
    if frame_list is not None and not isinstance(sc, hybridgi.Scene):
        raise UserError(f"{scene}: scene arrays (.npz) have no scene graph to animate (--frames needs a scene file)")
    label = scene or "the Cornell box"
    if on_cluster:  # --max-memory: each worker's Session limit
        kw = dict(device=device_arg, seed=seed, max_depth=max_depth, threads=threads, bvh_builder=bvh_builder,
                  max_memory=max_memory)
        if frame_list is not None:
            return render_frames_on_cluster(sc, flags, frame_list, [Path(p) for p in paths], fps, spp, **kw)
        return render_job_cluster(sc, flags, out, label, sc.integrator.moment, **kw)
    session = hybridgi.Session(sc, seed=seed, threads=threads, device=device, max_depth=max_depth,
                               bvh_builder=bvh_builder, max_memory=max_memory,
                               aovs=aov_path is not None or denoise)  # --denoise: the AOVs guide the filter
    if flags is not None:
        return render_job_local(session, sc, flags, out, label, sc.integrator.moment, aov_path,
                                denoise=(denoise, keep_noisy))
    if frame_list is not None:
        return _render_frames(session, sc, scene, frame_list, fps, spp, [Path(p) for p in paths], display,
                              (denoise, keep_noisy))
    cam = sc.camera
    click.echo(f"{PROG}: rendering {scene or 'the Cornell box'} at {cam.width}x{cam.height}, {spp} spp "
               f"on {device}", err=True)
    with _StopFlag() as stop:
        with tqdm(total=spp, unit="spp", file=sys.stderr, dynamic_ncols=True, leave=True, disable=None,
                  bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} spp [{elapsed}<{remaining}, {rate_fmt}]") as bar:
            done = render_passes(session, spp, stop, bar)
        extra = _moment_channels(session) if sc.integrator.moment else None
        denoise_line = write_outputs(session, out, extra, display, denoise, keep_noisy)
        if aov_path is not None:
            from ..codecs.image import write_aovs
            aovs = session.aovs()
            _atomic_write(aov_path, lambda tmp: write_aovs(tmp, aovs))
    st = session.stats
    warn_invalid_samples(st)
    click.echo(f"{PROG}: rendered {cam.width}x{cam.height}, {done} spp -> {out}"
               + (f" (denoised; raw image {noisy_path(out)})" if keep_noisy else " (denoised)" if denoise else ""))
    click.echo(_stats_block(st, out.resolve(), spp, denoise_line))
    if stop.requested:
        click.echo(f"{PROG}: interrupted: wrote the image after {done} of {spp} spp to {out}", err=True)
        click.get_current_context().exit(EXIT_INTERRUPTED)


def _stats_block(st: dict, out: Path, spp_target: int, denoise_line: str | None = None) -> str:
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
    if denoise_line is not None:
        rows.insert(-1, ("denoise", denoise_line))
    return "\n".join(f"  {k:<11} {v}" for k, v in rows)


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


def _render_frames(session, sc, scene, frames, fps, spp, paths, display, denoise=(False, False)):
    """One image per frame: pose the scene at frame / fps, render spp, write (denoised with --denoise, the
    raw frame kept with --keep-noisy); the BVH is refit or rebuilt per frame by the session's policy
    (docs/bvh.md)."""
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
                note = write_outputs(session, path, None, display, *denoise)
                st = session.stats
                warn_invalid_samples(st)
                done_frames += 1
                tqdm.write(f"{PROG}: frame {f} (t = {f / fps:.4g} s): {done} spp -> {path} "
                           f"[BVH {st['bvh_update']} {st['bvh_build_ms']:.2f} ms]"
                           + (f" [denoise {note}]" if note else ""))
                if stop.requested:
                    break
    st = session.stats
    click.echo(f"{PROG}: rendered {done_frames} frame(s) -> {paths[0]} ... {paths[done_frames - 1]}")
    click.echo(f"  BVH        {st.get('bvh_builds', 0)} build(s), {st.get('bvh_refits', 0)} refit(s), "
               f"builder {st.get('bvh_builder', '?')}")
    if stop.requested:
        click.echo(f"{PROG}: interrupted: wrote {done_frames} of {len(frames)} frames", err=True)
        click.get_current_context().exit(EXIT_INTERRUPTED)
