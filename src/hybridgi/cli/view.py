"""`hybridgi view`: the interactive viewer (docs/viewer.md)."""
from __future__ import annotations

import click

from . import common
from .common import (MAX_MEMORY_HELP, PROG, UserError, _ctrl_c_stops, _LENIENT_HELP, _load, _max_memory, _resolve_device,
                     _volume_scene, display_options, envmap_option, apply_envmap)


@click.command("view")
@click.argument("scene", required=False, metavar="[SCENE]")
@click.option("--device", type=click.Choice(["cpu", "cuda", "auto"]), default="auto", show_default=True,
              help="auto = CUDA when a usable GPU is present, else CPU.")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="TCP port (0 = any free port).")
@click.option("--host", default=None, metavar="H",
              help="Listen on H (e.g. 0.0.0.0) instead of 127.0.0.1 (the access token is then always required).")
@click.option("--no-token", is_flag=True,
              help="Loopback only: no access token (by default one is printed at start and every request needs "
                   "it, so other users of the machine cannot drive the viewer).")
@click.option("--no-browser", is_flag=True, help="Do not open a web browser.")
@click.option("--width", type=click.IntRange(1, 16384), default=None, help="Image width (overrides the camera's).")
@click.option("--height", type=click.IntRange(1, 16384), default=None, help="Image height (overrides the camera's).")
@click.option("--threads", type=click.IntRange(1, 1024), default=None, help="CPU threads. Default: all cores.")
@click.option("--lenient", is_flag=True, help=_LENIENT_HELP)
@click.option("--cluster", is_flag=False, flag_value="local", default=None, metavar="[ADDRESS]",
              help="Farm progressive passes out to Ray workers (pip install hybridgi[cluster]; docs/viewer.md): no "
                   "value = an embedded local cluster on loopback; 'auto' or ray://HOST:10001 attaches. Put SCENE "
                   "before it (or write --cluster=ADDRESS).")
@click.option("--workers", type=click.IntRange(min=1), default=None, metavar="N",
              help="--cluster: number of workers (default: one per CPU of the cluster).")
@click.option("--denoise", is_flag=True,
              help="Start with the page's Denoise on: frames through Intel Open Image Denoise (pip install "
                   "hybridgi[denoise]; docs/denoise.md), guided by AOVs the session accumulates from the start.")
@display_options
@envmap_option
@click.option("--max-memory", "max_memory", default=None, metavar="SIZE", callback=_max_memory, help=MAX_MEMORY_HELP)
def view_cmd(scene, device, port, host, no_token, no_browser, width, height, threads, lenient, cluster,
             workers, denoise, tonemap, exposure, envmap, max_memory):
    """Interactive viewer for SCENE in the web browser (default: the Cornell box); docs/viewer.md."""
    try:
        from ..viewer.server import serve
    except ImportError as e:  # aiohttp is a dependency; a partial install may lack it
        raise UserError(f"the viewer needs the Python package aiohttp ({e}); pip install aiohttp") from None
    if host is not None and not host.strip():
        raise UserError("--host is empty (give an address such as 0.0.0.0, or leave it out for 127.0.0.1)")
    if no_token and host is not None:
        from ..viewer.server import is_loopback
        if not is_loopback(host):
            raise UserError(f"--no-token is for the loopback only; a viewer on --host {host} needs its token")
    from .jobs import check_cluster_address, import_cluster
    check_cluster_address(cluster)
    if cluster is None and workers is not None:
        raise UserError("--workers applies to a viewer on a cluster: add --cluster")
    device = _resolve_device(device)
    if denoise:
        from ..denoising import _oidn
        _oidn()  # a missing extra is one line before the scene loads
    _ctrl_c_stops()
    from ..scenes.volume import is_volume_file
    if scene is not None and is_volume_file(scene):  # a volume: DVR, transfer function from the page
        sc = apply_envmap(_volume_scene(scene, None, None, None, "dvr"), envmap, scene, volume=True)
    else:
        sc = apply_envmap(_load(common._load_scene, scene, lenient), envmap, scene)  # before the engine starts
    if width is not None:
        sc.camera.width = width
    if height is not None:
        sc.camera.height = height
    farm = None
    if cluster is not None:
        import_cluster()  # a clear error when the cluster extra is missing
        from ..cluster import view
        place = "an embedded local cluster" if cluster == "local" else cluster
        click.echo(f"{PROG}: starting " + (f"{workers} cluster worker{'s' if workers != 1 else ''}" if workers
                                           else "one cluster worker per CPU") + f" on {place}", err=True)
        farm = view.open_farm(None if cluster == "local" else cluster, workers, device, 0, max_memory)
        click.echo(f"{PROG}: {farm.size} worker{'s' if farm.size != 1 else ''} ready", err=True)
    try:
        serve(sc, host=host, port=port, device=device, threads=threads, open_browser=not no_browser,
              echo=click.echo, farm=farm, token=not no_token,  # click.echo flushes: the URL shows at once through pipes too
              display={"tonemap": tonemap, "exposure": exposure}, max_memory=max_memory, denoise=denoise)
    except KeyboardInterrupt:
        click.echo(f"{PROG}: viewer stopped", err=True)
    finally:
        if farm is not None:
            farm.close()
