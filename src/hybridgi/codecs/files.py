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
