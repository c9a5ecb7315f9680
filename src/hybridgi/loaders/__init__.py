"""Scene loaders. JSON scenes: docs/scene-format.md."""
from .json_scene import load_dict, load_file

__all__ = ["load_dict", "load_file"]
