"""The `hybridgi` command line (console script `hybridgi`, or `python3 -m hybridgi`).

    hybridgi render [SCENE] -o out.exr --spp 64      # no SCENE: the built-in Cornell box
    hybridgi render scene.json --frames 0:24 -o out_%04d.exr   # animation frames
    hybridgi render scene.json --checkpoint ck.npz   # exact sums saved atomically (docs/checkpoints.md)
    hybridgi render scene.json --resume ck.npz       # after a kill: the uninterrupted image, bit for bit
    hybridgi render scene.json --time 60             # whole batches while they fit in 60 s
    hybridgi render scene.json --cluster [ADDRESS] --workers N   # on Ray (hybridgi[cluster], docs/cluster.md)
    hybridgi convert scene.xml scene.json            # any scene -> hybridgi's JSON format
    hybridgi convert scene.json scene.npz            # serialized scene arrays
    hybridgi info scene.json
    hybridgi view [SCENE]                            # interactive viewer in the browser (docs/viewer.md)
    hybridgi render model.glb --envmap studio        # FILE|studio|none; a glTF without lights gets studio

Scene files load by extension (.json, .xml = Mitsuba 3, .gltf/.glb, .npz scene arrays);
the names cornell-box, fig8-down, fig8-up, smoke-room and aquarium stand for the built-in scenes.
`--lenient` (render, convert, info) turns "not supported yet" errors of importers into
warnings and skips those elements.

Errors the user can fix (bad scene, bad option, unwritable output) print one
line `hybridgi: error: <message>` on stderr and exit with 2; a bug in hybridgi
prints one line and exits with 1 (`hybridgi --debug ...` adds the traceback).
Rendering runs in passes; Ctrl-C stops after the current pass and still writes
the image rendered so far (exit code 130), and the final checkpoint with --checkpoint.

Modules: common.py (what the commands share), render.py, jobs.py (renders of fixed batches:
checkpoints, time budgets, clusters), convert_info.py, view.py.
"""
from __future__ import annotations

import sys
import traceback
import warnings

import click

from .. import __version__
from .common import (EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_USER, PROG, UserError, _StopFlag,  # noqa: F401 (tests)
                     _err, _limit_blas_threads, _one_line, _show_warning, render_passes)
from .convert_info import convert_cmd, info_cmd
from .render import render_cmd
from .view import view_cmd

__all__ = ["main", "cli", "render_passes", "UserError"]

@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show the traceback of internal errors.")
@click.version_option(__version__, prog_name=PROG, message="%(prog)s %(version)s")
def cli(debug):
    """hybridgi: physically based global illumination renderer (CPU and CUDA)."""


for _cmd in (render_cmd, convert_cmd, info_cmd, view_cmd):
    cli.add_command(_cmd)


# --------------------------------------------------------------------------- entry point
def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code (the console script passes it to sys.exit)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    _limit_blas_threads()
    debug = "--debug" in argv
    warnings.showwarning = _show_warning
    from ..errors import HybridGIError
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
