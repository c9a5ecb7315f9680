"""Shared by the bench/shapes/ scripts (not a scene: bench_shapes.py skips files starting with _)."""
import numpy as np


def camera_rays(scene, n, rng):
    """n primary rays through random points of the camera's image plane (float32 origins, directions)."""
    c = scene.camera
    tan = np.tan(np.radians(c.fov) / 2)
    aspect = c.width / c.height
    x, y = rng.uniform(-1, 1, n) * tan * max(aspect, 1), rng.uniform(-1, 1, n) * tan * max(1 / aspect, 1)
    d = np.stack([x, y, np.ones(n)], 1) @ c.to_world[:3, :3].T
    o = np.broadcast_to(c.to_world[:3, 3], d.shape)
    return np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32)
