"""User-facing errors. The CLI prints these as one line and exits non-zero."""


class HybridGIError(Exception):
    """Base of every error that is the user's input, not a bug. The message is one line: line breaks that
    come from the input itself (a name or value quoted in the message, e.g. an XML attribute with `&#10;`)
    are shown escaped, as \\n and \\r (found by fuzzing, issue #20)."""

    def __init__(self, *args):
        if args and isinstance(args[0], str) and ("\n" in args[0] or "\r" in args[0]):
            args = (args[0].replace("\r", "\\r").replace("\n", "\\n"),) + args[1:]
        super().__init__(*args)


class SceneError(HybridGIError):
    """A scene description, mesh, or API argument is invalid. The message names
    the file, the field (JSON path) or line, and what was expected."""


class SceneWarning(UserWarning):
    """Something in the input was skipped or worked around (e.g. an OBJ's missing MTL file);
    rendering goes on. The message names the file and line like a SceneError's."""


class MissingExtraError(HybridGIError, ImportError):
    """An optional dependency (one of the package's extras) is not installed; the message names what to
    pip install. An ImportError too, so code that probes for optional modules skips it as usual."""


class DeviceMemoryError(HybridGIError, MemoryError):
    """The GPU ran out of memory (the message names the allocation and the free memory)."""


class MemoryLimitError(HybridGIError, MemoryError):
    """A render would pass the memory limit (Session(max_memory=), --max-memory) or the free memory of the
    host or the GPU; refused before allocating. The message gives what it needs, the limit or what is free,
    and the largest part (docs/reliability.md, "Memory limits")."""
