"""`hybridgi render` as a job of batches (hybridgi.job): checkpoints, resume, a time budget and the cluster
flags (issue #18; docs/checkpoints.md, docs/cluster.md).

A plain render adapts its pass sizes to the machine (common.render_passes). A job's batches are fixed by its
settings instead (spp, batch spp, tiles), so that a checkpoint names exactly the sample ranges it holds and a
resumed render renders exactly the others: the film's sums are exact (hybridgi.film), so the resumed image is
the uninterrupted one bit for bit.
"""
from __future__ import annotations

import glob
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import click

from .common import EXIT_INTERRUPTED, PROG, UserError, _atomic_write, _fmt_rate, _StopFlag

DEFAULT_SPP = 64
CHECKPOINT_EVERY = 60.0
LOCAL_BATCHES = 16  # a local job's default batch: about 1/16 of the samples (Ctrl-C and checkpoint granularity)
# --cluster values: 'local' (what the bare flag means: an embedded cluster), 'auto', ray://HOST:PORT, HOST:PORT
_ADDRESS = re.compile(r"^(local|auto|(ray://)?([A-Za-z0-9_.-]+|\[[0-9A-Fa-f:.]+\]):\d{1,5})$")


@dataclass
class JobFlags:
    """The job flags of `hybridgi render`, checked against each other, with what a resumed checkpoint fixes."""
    spp: int | None = None
    time_budget: float | None = None
    checkpoint: Path | None = None
    checkpoint_every: float = CHECKPOINT_EVERY
    resume: Path | None = None
    cluster: str | None = None  # None: this process; 'local': an embedded cluster; else an address
    workers: int | None = None
    batch_spp: int | None = None
    tile: int | None = None
    display: dict = field(default_factory=dict)  # write_image's tonemap/exposure (--tonemap, --exposure)

    @property
    def address(self) -> str | None:
        """render_cluster's address: None starts the embedded local cluster."""
        return None if self.cluster == "local" else self.cluster


def local_batch_spp(spp: int | None) -> int:
    """A local job's default batch: about 1/16 of the samples, at most 64 (Ctrl-C and checkpoints act between
    batches); 4 spp when open-ended (--time without --spp)."""
    return 4 if spp is None else max(1, min(64, -(-spp // LOCAL_BATCHES)))


def _check_writable(path: str, what: str) -> Path:
    """A file this render will write (a checkpoint): an existing, writable folder; not a folder itself."""
    import tempfile
    p = Path(path)
    if not path.strip():
        raise UserError(f"{what}: the file name is empty")
    if p.is_dir():
        raise UserError(f"{what} {path}: is a folder (expected a file name)")
    parent = p.parent
    if not parent.is_dir():
        raise UserError(f"{what} {path}: folder {str(parent)!r} does not exist")
    try:
        fd, probe = tempfile.mkstemp(prefix=".hybridgi-probe-", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise UserError(f"{what} {path}: cannot write to folder {str(parent)!r} ({e.strerror or e})") from None
    return p


def check_cluster_address(cluster: str | None) -> None:
    """--cluster's value (render and view): none (the embedded cluster), 'auto', [ray://]HOST:PORT."""
    if cluster is not None and not _ADDRESS.match(cluster):
        hint = " (SCENE is read as the address: put SCENE before --cluster, or write --cluster=ADDRESS)" \
            if Path(cluster).suffix or Path(cluster).exists() else ""
        raise UserError(f"--cluster {cluster!r}: expected no value (an embedded local cluster), 'auto', "
                        f"ray://HOST:PORT or HOST:PORT{hint}")


def job_flags(*, spp, time_budget, checkpoint, checkpoint_every, resume, cluster, workers, batch_spp, tile,
              frames: bool) -> JobFlags:
    """Check the job flags (before any scene is loaded) and settle spp, batch size and tiles: what the user
    gave, else what a resumed checkpoint was made with, else the defaults."""
    from ..film import read_checkpoint
    check_cluster_address(cluster)
    if cluster is None:
        for flag, v in (("--workers", workers), ("--tile", tile)):
            if v is not None:
                raise UserError(f"{flag} applies to cluster renders: add --cluster")
    if checkpoint_every is not None and checkpoint is None and resume is None:
        raise UserError("--checkpoint-every needs --checkpoint FILE (or --resume FILE)")
    if frames:
        for flag, v in (("--checkpoint", checkpoint), ("--resume", resume), ("--time", time_budget),
                        ("--batch-spp", batch_spp), ("--tile", tile), ("--checkpoint-every", checkpoint_every)):
            if v is not None:
                raise UserError(f"{flag} applies to one image; it cannot be combined with --frames")
    f = JobFlags(time_budget=time_budget, cluster=cluster, workers=workers, tile=tile,
                 checkpoint_every=CHECKPOINT_EVERY if checkpoint_every is None else checkpoint_every)
    ck_job: dict = {}
    if resume is not None:
        f.resume = Path(resume)
        _, meta = read_checkpoint(f.resume)  # a damaged or foreign file is refused here, naming it
        fp = meta.get("fingerprint")
        ck_job = fp.get("job") if isinstance(fp, dict) and isinstance(fp.get("job"), dict) else {}
    target = checkpoint if checkpoint is not None else resume  # --resume keeps checkpointing to its file
    if target is not None:
        f.checkpoint = _check_writable(target, "--checkpoint" if checkpoint is not None else "--resume")
        same = f.resume is not None and f.checkpoint.resolve() == f.resume.resolve()
        if checkpoint is not None and f.checkpoint.exists() and not same:
            raise UserError(f"--checkpoint {checkpoint}: the file exists (a checkpoint of an earlier render?); "
                            f"continue it with --resume {checkpoint}, or remove it first")
    # spp, batch size, tiles: a resumed job keeps its own unless the user names them (then they must agree)
    for flag, name, given in (("--spp", "spp", spp), ("--batch-spp", "batch_spp", batch_spp), ("--tile", "tile", tile)):
        if f.resume is None or name not in ck_job:
            continue
        was = ck_job[name]
        if given is not None and given != was:
            said = "no --spp (a --time render)" if was is None and name == "spp" else \
                ("no tiles" if was is None else f"{flag} {was}")
            raise UserError(f"{flag} {given}: checkpoint {f.resume} was made with {said}")
    if f.resume is not None and "spp" in ck_job:
        f.spp = ck_job["spp"]
        if f.spp is None and time_budget is None:
            raise UserError(f"--resume {f.resume}: the checkpoint is of an open-ended --time render; give --time "
                            f"SECONDS to continue it")
    else:
        f.spp = spp if spp is not None else (None if time_budget is not None else DEFAULT_SPP)
    f.batch_spp = batch_spp if batch_spp is not None else ck_job.get("batch_spp")
    if tile is None and ck_job.get("tile") is not None:
        if cluster is None:
            raise UserError(f"--resume {f.resume}: the checkpoint is of a tiled cluster render; resume it with --cluster")
        f.tile = ck_job["tile"]
    return f


def remove_stale_temporaries(flags: JobFlags) -> None:
    """A writer killed during film.write_checkpoint leaves its temporary file (CHECKPOINT.XXXX.tmp) next to
    the checkpoint; the resumed render, the checkpoint's one writer now, removes them."""
    if flags.resume is not None and flags.checkpoint is not None:
        for tmp in flags.checkpoint.parent.glob(f"{glob.escape(flags.checkpoint.name)}.*.tmp"):
            tmp.unlink(missing_ok=True)


def import_cluster():
    """hybridgi.cluster (Ray), or a clear error saying what to install."""
    try:
        from .. import cluster
    except ImportError as e:
        raise UserError(f"--cluster needs the cluster extra: pip install hybridgi[cluster] ({e})") from None
    return cluster


# --------------------------------------------------------------------------- progress and output
class _Progress:
    """One tqdm bar in samples per pixel over all batches (and all workers): progress(done, total) takes
    pixel samples, as RenderJob counts them."""

    def __init__(self, npix: int, spp: int | None, initial: int = 0):
        from tqdm import tqdm
        self.npix = npix
        fmt = "{l_bar}{bar}| {n_fmt}/{total_fmt} spp [{elapsed}<{remaining}, {rate_fmt}]" if spp else \
            "{desc}{n_fmt} spp [{elapsed}, {rate_fmt}]"
        self.bar = tqdm(total=spp, initial=initial // npix, unit="spp", file=sys.stderr, dynamic_ncols=True,
                        leave=True, disable=None, bar_format=fmt)

    def __call__(self, done: int, total: int | None) -> None:
        n = done // self.npix
        if n > self.bar.n:
            self.bar.update(n - self.bar.n)

    def close(self) -> None:
        self.bar.close()


def _moments_of(sums) -> dict:
    """The EXR's m2/variance channels from film sums, as render._moment_channels has them from a Session:
    m2 = variance (n - 1) + m1^2 (Session.moments), with each pixel's own count n."""
    import numpy as np
    m1, var = sums.image(), sums.variance()
    n = sums.count[..., None].astype(np.float64)
    m2 = (var.astype(np.float64) * np.maximum(n - 1, 0) + m1.astype(np.float64) ** 2).astype(np.float32)
    return {f"{k}.{c}": v[..., i] for k, v in (("m2", m2), ("variance", var)) for i, c in enumerate("RGB")}


def _spp_text(sums) -> str:
    lo, hi = (int(sums.count.min()), int(sums.count.max())) if sums.count.size else (0, 0)
    return f"{lo}" if lo == hi else f"{lo}..{hi}"


def _worker_rows(per: dict) -> list[tuple[str, str]]:
    rows = []
    for name, w in per.items():
        rows.append(("worker", f"{name}: {w['batches']} batches, {_fmt_rate(w['samples'])} samples in "
                               f"{w['seconds']:.3f} s, {_fmt_rate(w['samples_per_s'])} samples/s"))
    return rows


def _finish(job, flags: JobFlags, out: Path, rows: list, stop, per_worker: dict | None = None) -> None:
    """The summary lines (per_worker: the cluster's own per-worker stats, else the job's), and the exit code
    130 after Ctrl-C."""
    sums = job.sums
    spp_done = _spp_text(sums)
    click.echo(f"{PROG}: rendered {sums.width}x{sums.height}, {spp_done} spp -> {out}")
    if flags.checkpoint is not None:
        rows.append(("checkpoint", str(flags.checkpoint)))
    rows += _worker_rows(per_worker if per_worker is not None else job.stats())
    click.echo("\n".join(f"  {k:<11} {v}" for k, v in rows))
    short = flags.spp is not None and (sums.spp or 0) < flags.spp
    if flags.time_budget is not None and not stop.requested and (short or flags.spp is None):
        click.echo(f"{PROG}: time budget of {flags.time_budget:g} s: stopped after {spp_done} spp "
                   f"(whole batches of {job.batch_spp})", err=True)
    if stop.requested:
        again = f"; continue with --resume {flags.checkpoint}" if flags.checkpoint is not None else ""
        of = f" of {flags.spp}" if flags.spp is not None else ""
        click.echo(f"{PROG}: interrupted: wrote the image after {spp_done}{of} spp to {out}{again}", err=True)
        click.get_current_context().exit(EXIT_INTERRUPTED)


def _write(out: Path, img, extra, display: dict) -> None:
    import hybridgi
    _atomic_write(out, lambda tmp: hybridgi.write_image(tmp, img, extra, **display))


# --------------------------------------------------------------------------- in this process
def render_job_local(session, sc, flags: JobFlags, out: Path, label: str, moments: bool, aov_path=None,
                     denoise=(False, False)) -> None:
    """Render the job in this process (job.render_local): fixed batches, checkpoints, time budget, Ctrl-C;
    denoise = (--denoise, --keep-noisy)."""
    from ..job import RenderJob, render_local
    cam = sc.camera
    batch = flags.batch_spp or local_batch_spp(flags.spp)
    with _StopFlag() as stop:
        job = RenderJob(session.fingerprint(), cam.width, cam.height, flags.spp, batch, None, flags.time_budget,
                        flags.checkpoint, flags.checkpoint_every, flags.resume)
        remove_stale_temporaries(flags)
        if flags.checkpoint is not None:
            job.maybe_checkpoint(force=True)  # a checkpoint exists from the start: --resume works after any kill
        more = f", resuming {job.samples_done // (cam.width * cam.height)} spp from {flags.resume}" if flags.resume else ""
        budget = f", time budget {flags.time_budget:g} s" if flags.time_budget is not None else ""
        click.echo(f"{PROG}: rendering {label} at {cam.width}x{cam.height}, "
                   f"{flags.spp if flags.spp is not None else 'open-ended'} spp in batches of {batch}{budget}{more} "
                   f"on {session.device}", err=True)
        bar = _Progress(cam.width * cam.height, flags.spp, job.samples_done)
        try:
            render_local(session, job, progress=bar, stop=lambda: stop.requested)
        finally:
            bar.close()
        from .common import write_outputs
        denoise_line = write_outputs(session, out, _moments_of(job.sums) if moments else None, flags.display, *denoise)
        if aov_path is not None:
            from ..codecs.image import write_aovs
            aovs = session.aovs()
            _atomic_write(aov_path, lambda tmp: write_aovs(tmp, aovs))
    st = session.stats
    from .common import warn_invalid_samples
    warn_invalid_samples(st)
    rows = [("time", f"{st.get('time_s', 0.0):.3f} s (this run)"),
            ("spp", f"{_spp_text(job.sums)}" + (f" of {flags.spp}" if flags.spp is not None and job.sums.spp != flags.spp else "")),
            ("samples/s", _fmt_rate(st.get("samples_per_s", 0.0))),
            ("MRays/s", f"{st.get('mrays_per_s', 0.0):.2f}"),
            ("primitives", f"{st.get('primitives', 0)}"),
            ("BVH build", f"{st.get('bvh_build_ms', 0.0):.2f} ms ({st.get('bvh_builder', '?')})"),
            ("device", f"{session.device}"),
            ("output", str(out.resolve()))]
    if denoise_line is not None:
        rows.insert(-1, ("denoise", denoise_line))
    _finish(job, flags, out, rows, stop)


# --------------------------------------------------------------------------- on a cluster
def _cluster_kwargs(flags: JobFlags, device: str, seed, max_depth, threads, bvh_builder, max_memory=None) -> dict:
    """What render_cluster and render_frames_cluster share. --device applies per worker: the embedded cluster's
    workers are on this machine, so 'auto' is settled (and 'cuda' checked) here; on an attached cluster 'auto'
    means the workers' CPUs (--device cuda asks for the nodes' GPUs). --threads becomes the CPUs (and threads)
    of each worker (worker_cpus): a worker's Session threads follow the CPUs Ray gives it. --max-memory is each
    worker's Session(max_memory=): a pass past it fails on the worker with the MemoryLimitError of a local render."""
    from .common import _resolve_device
    dev = _resolve_device(device) if flags.address is None else ("cpu" if device == "auto" else device)
    opts = {k: v for k, v in (("bvh_builder", bvh_builder), ("max_memory", max_memory)) if v is not None}
    kw = dict(address=flags.address, workers=flags.workers, device=dev, seed=seed, max_depth=max_depth,
              session_options=opts)
    if threads is not None:
        kw["worker_cpus"] = threads
    return kw


def _where(flags: JobFlags, kw: dict) -> str:
    place = "an embedded local cluster" if flags.address is None else flags.address
    return f"{place} ({flags.workers or 'one per CPU'} workers, device {kw['device']})"


def render_job_cluster(sc, flags: JobFlags, out: Path, label: str, moments: bool, *, device, seed, max_depth,
                       threads, bvh_builder, max_memory=None) -> None:
    """Render the job on Ray workers (hybridgi.cluster.render_cluster): one bar over all workers, the
    per-worker samples/s at the end, the warning of a local render when the workers dropped invalid samples."""
    cluster = import_cluster()
    kw = _cluster_kwargs(flags, device, seed, max_depth, threads, bvh_builder, max_memory)
    cam = sc.camera
    click.echo(f"{PROG}: rendering {label} at {cam.width}x{cam.height}, "
               f"{flags.spp if flags.spp is not None else 'open-ended'} spp on {_where(flags, kw)}", err=True)
    remove_stale_temporaries(flags)
    with _StopFlag() as stop:
        bar = _Progress(cam.width * cam.height, flags.spp)
        try:
            res = cluster.render_cluster(
                sc, spp=flags.spp, time_budget=flags.time_budget, batch_spp=flags.batch_spp, tile=flags.tile,
                checkpoint=None if flags.checkpoint is None else str(flags.checkpoint),
                checkpoint_every=flags.checkpoint_every, resume=None if flags.resume is None else str(flags.resume),
                progress=bar, stop=lambda: stop.requested, **kw)
        finally:
            bar.close()
        sums = res.sums
        _write(out, res.image(), _moments_of(sums) if moments else None, flags.display)
    st = res.stats if isinstance(res.stats, dict) else {}
    from .common import warn_invalid_samples
    warn_invalid_samples(st)
    job = res.job
    num = (int, float)
    rows = []
    if isinstance(st.get("wall_s"), num):
        rows.append(("time", f"{st['wall_s']:.3f} s (wall)"))
    rows.append(("spp", f"{_spp_text(sums)}" + (f" of {flags.spp}" if flags.spp is not None and sums.spp != flags.spp else "")))
    if isinstance(st.get("samples_per_s"), num):
        rows.append(("samples/s", f"{_fmt_rate(st['samples_per_s'])} (all workers)"))
    for key, name in (("ship_s", "ship scene"), ("merge_s", "merge")):
        if isinstance(st.get(key), num):
            rows.append((name, f"{st[key]:.3f} s"))
    faults = [f"{st[k]} {what}" for k, what in (("lost_workers", "lost workers"), ("restarts", "worker restarts"),
                                                ("resubmitted", "batches resubmitted")) if st.get(k)]
    if faults:
        rows.append(("faults", ", ".join(faults)))
    rows += [("device", kw["device"]), ("output", str(out.resolve()))]
    per = st.get("per_worker") if isinstance(st.get("per_worker"), dict) else None
    _finish(job, flags, out, rows, stop, per)


def render_frames_on_cluster(sc, flags: JobFlags, frames: list[int], paths: list[Path], fps: float, spp: int, *,
                             device, seed, max_depth, threads, bvh_builder, max_memory=None) -> None:
    """--frames A:B --cluster: one frame per task across the workers, each written here as it arrives; Ctrl-C
    stops handing out frames (those in flight are still written)."""
    import hybridgi
    from tqdm import tqdm
    cluster = import_cluster()
    kw = _cluster_kwargs(flags, device, seed, max_depth, threads, bvh_builder, max_memory)
    path_of = dict(zip(frames, paths))
    click.echo(f"{PROG}: rendering {len(frames)} frame(s) at {sc.camera.width}x{sc.camera.height}, {spp} spp, "
               f"{fps:g} fps on {_where(flags, kw)}", err=True)
    written = []
    with _StopFlag() as stop, tqdm(total=len(frames), unit="frame", file=sys.stderr, dynamic_ncols=True, leave=True,
                                   disable=None) as bar:
        def on_frame(frame, image):
            if frame not in path_of:
                raise RuntimeError(f"the cluster returned frame {frame!r}, which was not asked for")
            _atomic_write(path_of[frame], lambda tmp: hybridgi.write_image(tmp, image, **flags.display))
            written.append(frame)
            bar.update(1)
            tqdm.write(f"{PROG}: frame {frame} (t = {frame / fps:.4g} s) -> {path_of[frame]}")

        res = cluster.render_frames_cluster(sc, frames, fps=fps, spp=spp, on_frame=on_frame,
                                            stop=lambda: stop.requested, keep_images=False, **kw)
    from .common import warn_invalid_samples
    st = getattr(res, "stats", None)
    warn_invalid_samples(st if isinstance(st, dict) else {})
    missing = sorted(set(frames) - set(written))
    if stop.requested:
        click.echo(f"{PROG}: interrupted: wrote {len(written)} of {len(frames)} frames", err=True)
        click.get_current_context().exit(EXIT_INTERRUPTED)
    if missing:
        raise RuntimeError(f"the cluster finished without frames {missing}")
    click.echo(f"{PROG}: rendered {len(frames)} frame(s) -> {paths[0]} ... {paths[-1]}")
