"""Maths below the scene graph (layer order in docs/ARCHITECTURE.md): it imports only `hybridgi.errors`."""
