"""File formats decoded to (and encoded from) plain arrays and bytes: images, Bezier patch files, user
files read with errors that name them. They build no scene objects, so the scene graph's file-backed
kernels and textures can use them (layer order in docs/ARCHITECTURE.md: errors -> math -> codecs -> scene)."""
