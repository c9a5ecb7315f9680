"""A stand-in for Mitsuba's material-preview scene (tests/data/mitsuba/matpreview/matpreview.xml):
the repository has the XML but not its 857 kB matpreview.serialized or its envmap.exr (see
tests/data/mitsuba/LICENSE.md). write_standin(folder) writes, next to a copy of the XML,

- matpreview.serialized with the three meshes the XML names by shape_index: 0 a square plane
  [-1, 1]^2 (uvs 0..1, which the XML's checkerboard repeats 8 times), 1 the interior (a UV sphere of
  radius 0.45 around (0, 0, 1)), 2 the exterior (a UV sphere of radius 1 around the origin, which the
  XML's to_world turns into an ellipsoid standing on the plane), smooth normals and uvs;
- envmap.exr, a 128x256 lat-long sky: a blue-to-white gradient above the horizon, a brown ground
  below, a smooth transition, and a warm Gaussian sun (what the file's `scale` 3 multiplies).

Deterministic, so scripts/make_matpreview_reference.py renders the very scene the tests render.
`box=True` writes the XML with `<rfilter type="box"/>` instead of the file's gaussian (hybridgi's
film is a box filter), for comparisons with Mitsuba; `face_normals=True` writes flat-shaded meshes
(shading normals, which bend reflections below the true surface, lose energy even for lossless
materials)."""
from pathlib import Path

import numpy as np

SOURCE = Path(__file__).parent / "data" / "mitsuba" / "matpreview" / "matpreview.xml"


def uv_sphere(radius, center, n_theta=24, n_phi=48):
    t = np.linspace(0, np.pi, n_theta + 1)
    f = np.linspace(0, 2 * np.pi, n_phi + 1)
    T, F = np.meshgrid(t, f, indexing="ij")
    n = np.stack([np.sin(T) * np.cos(F), np.sin(T) * np.sin(F), np.cos(T)], axis=-1).reshape(-1, 3)
    uv = np.stack([F / (2 * np.pi), T / np.pi], axis=-1).reshape(-1, 2)
    idx = []
    w = n_phi + 1
    for i in range(n_theta):
        for j in range(n_phi):
            a, b, c, d = i * w + j, i * w + j + 1, (i + 1) * w + j, (i + 1) * w + j + 1
            if i > 0:
                idx.append([a, c, b])
            if i < n_theta - 1:
                idx.append([b, c, d])
    return {"positions": n * radius + np.asarray(center), "normals": n, "uvs": uv, "indices": np.array(idx)}


def plane():
    p = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    return {"positions": p, "normals": np.tile([0.0, 0, 1], (4, 1)), "uvs": (p[:, :2] + 1) / 2,
            "indices": np.array([[0, 1, 2], [0, 2, 3]])}


def envmap(h=128, w=256):
    """Smooth on purpose: Mitsuba's envmap interpolates rows at v = j / (H - 1) where a bitmap has them at
    (j + 1/2) / H (the two agree at the horizon, half a texel apart at the poles), so sharp features
    would differ by interpolation alone."""
    v = (np.arange(h) + 0.5) / h
    u = (np.arange(w) + 0.5) / w
    theta, phi = v[:, None] * np.pi, u[None, :] * 2 * np.pi  # theta 0 at the map's pole (its top row)
    up = np.cos(theta)
    t = 0.5 * (1 + np.tanh(up / 0.5))  # ground -> sky across the horizon, gently
    zen = np.clip(up, 0, 1)
    sky = (np.array([0.45, 0.6, 1.0]) * (1 - zen[..., None]) + np.array([0.85, 0.9, 1.0]) * zen[..., None])
    col = np.array([0.3, 0.24, 0.18]) * (1 - t[..., None]) + sky * t[..., None]
    col = np.broadcast_to(col, (h, w, 3)).copy()
    # a warm sun: a Gaussian blob of about 8 degrees at theta = 0.45 pi, phi = 0.7 pi
    ts, ps = 0.45 * np.pi, 0.7 * np.pi
    cosang = np.sin(theta) * np.sin(ts) * np.cos(phi - ps) + np.cos(theta) * np.cos(ts)
    ang = np.arccos(np.clip(cosang, -1, 1))
    col += np.exp(-0.5 * (ang / np.radians(8)) ** 2)[..., None] * np.array([5.0, 4.2, 3.0])
    return col.astype(np.float32)


def write_standin(folder, box=False, xml_name="matpreview.xml", face_normals=False) -> Path:
    import hybridgi as hg
    from hybridgi.io.serialized import write_serialized
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    text = SOURCE.read_text()
    if box:
        text = text.replace('<rfilter type="gaussian" />', '<rfilter type="box" />')
        assert '<rfilter type="box" />' in text
    p = folder / xml_name
    p.write_text(text)
    meshes = [plane(), uv_sphere(0.45, (0, 0, 1)), uv_sphere(1.0, (0, 0, 0))]
    if face_normals:  # flat shading: the serialized format's face-normals flag, no vertex normals
        meshes = [dict(m, normals=None, face_normals=True) for m in meshes]
    write_serialized(folder / "matpreview.serialized", meshes)
    hg.write_image(folder / "envmap.exr", envmap())
    return p
