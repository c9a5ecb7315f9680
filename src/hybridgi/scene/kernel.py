"""The base of every kernel kind (scene graph, paper §3.1.1): meshes, shapes, lights."""


class Kernel:
    """Base of all kernel kinds. `kind` is the storage that takes it."""

    kind = "abstract"
