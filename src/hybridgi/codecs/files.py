"""Reading user files with errors that name the file (never an OSError traceback)."""
from __future__ import annotations

from pathlib import Path

from ..errors import SceneError


def read_bytes(path: Path, what: str = "file", display: str | None = None) -> bytes:
    """The file's bytes; a missing or unreadable file is a SceneError naming it
    ('<display>: <what> not found' / 'cannot read <what> (<reason>)')."""
    shown = display if display is not None else str(path)
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise SceneError(f"{shown}: {what} not found") from None
    except OSError as e:
        raise SceneError(f"{shown}: cannot read {what} ({e.strerror or e})") from None


def reason(e: BaseException) -> str:
    """A library's exception as one line for a SceneError: 'Type: message', whitespace runs (the newlines
    some parsers put in their messages) collapsed to single spaces."""
    return f"{type(e).__name__}: {' '.join(str(e).split())}"


def available_memory() -> int | None:
    """Bytes this process may still allocate without swapping: MemAvailable, or the cgroup's limit minus its
    use where that is lower (a container); None where neither can be read."""
    avail = None
    try:
        with open("/proc/meminfo") as f:
            avail = next(int(l.split()[1]) * 1024 for l in f if l.startswith("MemAvailable:"))
    except (OSError, StopIteration, ValueError):
        pass
    try:
        lim, cur = (Path("/sys/fs/cgroup") / n for n in ("memory.max", "memory.current"))
        if lim.read_text().strip() != "max":
            left = int(lim.read_text()) - int(cur.read_text())
            avail = left if avail is None else min(avail, left)
    except (OSError, ValueError):
        pass
    return avail


def check_decoded_size(path, nbytes: int, what: str) -> None:
    """Refuse to decode `path` when what its header claims (`nbytes`, described by `what`) exceeds the memory
    that is free: a small compressed file can claim gigabytes, and the decoder would allocate them first
    (or the OOM killer would end the process) before any other check runs (issue #20)."""
    avail = available_memory()
    if avail is not None and nbytes > avail:
        raise SceneError(f"{path}: {what} would need {nbytes / 2**30:.2f} GiB to decode, more than the "
                         f"{avail / 2**30:.2f} GiB of memory available")
