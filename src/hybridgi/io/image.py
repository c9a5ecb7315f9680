"""Moved to hybridgi.codecs.image; this re-export remains while the glTF importer imports srgb_to_linear
from here, and for scripts that use the old path. Remove it once nothing imports hybridgi.io.image."""
from ..codecs.image import (read_image, read_texture, srgb_oetf, srgb_to_linear, write_aovs,  # noqa: F401
                            write_image)
