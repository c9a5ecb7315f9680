"""Comparing volpath renders of the Mitsuba media scenes (tests/data/mitsuba/media/*.xml) with their Mitsuba 3
references, shared by tests/test_volpath.py and tests/test_volpath_refs.py. The whole-image checks are
test_render's `assert_matches_reference` / `compare_to_reference`; this adds the z of the summed pixels that see
a node (the medium's own pixels), which is what a medium 2% off moves."""
from pathlib import Path

import numpy as np

import hybridgi as hg
from hybridgi.render import camera_tangents
from hybridgi.scene.analytic.sphere import SphereKernel

from test_render import load_reference, noise_variance

MEDIA = Path(__file__).parent / "data/mitsuba/media"


def pixel_rays(cam):
    """World origin and unit directions (H, W, 3) of the pixel-centre rays of a pinhole camera."""
    tx, ty = camera_tangents(cam)
    m = cam.to_world
    j = (np.arange(cam.width) + 0.5) / cam.width * 2 - 1
    i = (np.arange(cam.height) + 0.5) / cam.height * 2 - 1
    x, y = np.meshgrid(-j * tx, -i * ty)
    d = x[..., None] * m[:3, 0] + y[..., None] * m[:3, 1] + m[:3, 2]
    return m[:3, 3].copy(), d / np.linalg.norm(d, axis=-1, keepdims=True)


def sphere_mask(cam, c, r):
    """Pixels whose centre ray hits the sphere (c, r)."""
    o, d = pixel_rays(cam)
    oc = o - np.asarray(c, np.float64)
    b = d @ oc
    return b * b - (oc @ oc - r * r) > 0


def _hits(node, o, d, tmax=np.inf):
    """Whether the rays o + t d, 0 < t < tmax, meet the node's shape: a sphere, or the box of a mesh's local
    vertices (a Mitsuba cube) under the node's transform (the node is a root child: no parent transform)."""
    inv = np.linalg.inv(node.transform)
    ol, dl = o @ inv[:3, :3].T + inv[:3, 3], d @ inv[:3, :3].T  # t is kept: the same points in local space
    if isinstance(node.kernel, SphereKernel):
        oc = ol - np.asarray(node.kernel.center, np.float64)
        a, b, c = (dl * dl).sum(-1), (dl * oc).sum(-1), (oc * oc).sum(-1) - node.kernel.radius ** 2
        disc = b * b - a * c
        sq = np.sqrt(np.maximum(disc, 0.0))
        tn, tf = (-b - sq) / a, (-b + sq) / a
        return (disc > 0) & (tf > 0) & (tn < tmax)
    lo, hi = node.kernel.positions.min(0), node.kernel.positions.max(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo - ol) / dl, (hi - ol) / dl
    tn = np.nanmax(np.minimum(t0, t1), axis=-1)
    tf = np.nanmin(np.maximum(t0, t1), axis=-1)
    return (tf >= np.maximum(tn, 0.0)) & (tf > 0) & (tn < tmax)


def node_mask(cam, node):
    """Pixels whose centre ray meets the node's shape (see _hits)."""
    o, d = pixel_rays(cam)
    return _hits(node, np.broadcast_to(o, d.shape), d)


def shadow_mask(cam, node, light):
    """Pixels whose centre ray meets the floor plane y = 0 at a point whose segment to the point `light`
    crosses the node's shape: the node's shadow on the floor."""
    o, d = pixel_rays(cam)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[1] / d[..., 1]
    p = o + np.where(t > 0, t, 0.0)[..., None] * d
    return (t > 0) & _hits(node, p, np.asarray(light, np.float64) - p, 1.0)


def masked_z(img, var, name, spp, mask):
    """Per channel: z of the sum over the masked pixels of (render - reference), against the noise of both."""
    ref, ref_se, ref_spp = load_reference(name)
    noise = noise_variance(var, ref_se, ref_spp, spp)
    return (img - ref)[mask].sum(axis=0) / np.sqrt(noise[mask].sum(axis=0))


def render_xml(name, device, spp, seed=5, params=None, edit=None):
    """(image, variance, scene) of tests/data/mitsuba/media/<name>.xml through hybridgi.load_file (`params`
    override the file's <default>s as Mitsuba's), `edit(scene)` applied before rendering."""
    sc = hg.load_file(MEDIA / f"{name}.xml", params=params)
    if edit is not None:
        edit(sc)
    s = hg.Session(sc, seed=seed, device=device)
    s.render_pass(spp)
    return s.image().astype(np.float64), s.variance().astype(np.float64), sc
