"""The built-in example of the paper's Fig. 8 (issue #6): a room with spheres, a quaternion Julia
set and a triangle mesh, lit by an area light facing down, or facing up so that the objects get
only indirect light."""
import numpy as np
import pytest

import hybridgi as hg
from hybridgi.render import camera_tangents
from hybridgi.scenes import BUILTIN, fig8

OBJECTS = ("chrome-sphere", "blue-sphere", "julia", "cow")


def camera_rays(cam):
    """Rays through the pixel centres (camera/perspective.h's convention)."""
    tx, ty = camera_tangents(cam)
    fy, fx = np.meshgrid((np.arange(cam.height) + 0.5) / cam.height, (np.arange(cam.width) + 0.5) / cam.width,
                         indexing="ij")
    dc = np.stack([(1 - 2 * fx) * tx, (1 - 2 * fy) * ty, np.ones_like(fx)], -1).reshape(-1, 3)
    d = dc @ cam.to_world[:3, :3].T
    return np.broadcast_to(cam.to_world[:3, 3], d.shape).astype(np.float32), (d / np.linalg.norm(d, axis=1)[:, None]).astype(np.float32)


def first_hits(scene, o, d):
    s = hg.Session(scene, device="cpu")  # intersect() is a host hook: the CPU's hits mark the objects
    t = s._core.intersect(o, d, np.full(len(o), 1e30, np.float32))[0]
    return t


def object_masks(scene):
    """Pixels where each object is the first surface seen: its hit distance alone equals the
    full scene's."""
    cam = scene.camera
    o, d = camera_rays(cam)
    t_all = first_hits(scene, o, d)
    masks = {}
    for name in OBJECTS:
        n = scene.find(name)
        root = hg.Node("root")
        root.add_child(hg.Node(name, kernel=n.kernel, transform=n.world_transform(), material=n.effective_material()))
        t = first_hits(hg.Scene(root, camera=cam), o, d)
        with np.errstate(invalid="ignore"):  # inf - inf: missed by both
            masks[name] = (np.isfinite(t) & (np.abs(t - t_all) < 1e-5 * (1 + t))).reshape(cam.height, cam.width)
    return masks


def render(light, device, size=64, spp=64):
    sc = fig8(light)
    sc.camera.width = sc.camera.height = size
    s = hg.Session(sc, seed=7, device=device)
    s.render_pass(spp)
    return sc, s.image()


def test_fig8_variants_render_plausibly(device):
    down_scene, down = render("down", device)
    up_scene, up = render("up", device, spp=256)  # indirect light only: noisier
    masks = object_masks(down_scene)
    for img in (down, up):
        assert np.all(np.isfinite(img)) and img.min() >= 0
    for name, m in masks.items():
        assert m.sum() > 30, f"{name} is not visible ({m.sum()} pixels)"
        md, mu = down[m].mean(), up[m].mean()
        # lit directly vs indirect light only: darker, but lit
        assert 0.03 < md < 10, (name, md)
        assert 0 < mu < 0.7 * md, (name, md, mu)
        assert (up[m].max(axis=1) > 0).mean() > 0.995, f"{name}: unlit pixels in the light-up variant"
    # the light faces the ceiling in the "up" variant: the ceiling above it is brighter than in "down"
    top = slice(0, 6)
    assert up[top].mean() > down[top].mean()
    # same geometry in both variants except the lamp
    np.testing.assert_array_equal(up_scene.find("julia").world_transform(), down_scene.find("julia").world_transform())


def test_fig8_scene_parts_and_errors():
    sc = fig8("down")
    kinds = {type(n.kernel).__name__ for n in sc.nodes() if n.kernel is not None}
    assert {"SphereKernel", "JuliaKernel", "MeshKernel", "RectangleKernel"} <= kinds
    lamp_down = fig8("down").find("light").world_transform()
    lamp_up = fig8("up").find("light").world_transform()
    # the emitting side (+z of the rectangle) faces -y, then +y
    assert lamp_down[1, 2] < 0 < lamp_up[1, 2]
    np.testing.assert_allclose(lamp_down[:3, 3], lamp_up[:3, 3])
    with pytest.raises(hg.SceneError, match="fig8 light: expected 'down' or 'up'"):
        fig8("sideways")
    assert set(BUILTIN) == {"cornell-box", "fig8-down", "fig8-up", "smoke-room", "aquarium"}


def test_cli_renders_a_builtin_scene(tmp_path, monkeypatch, capsys):
    from hybridgi.cli import main
    from hybridgi.codecs.image import read_image
    monkeypatch.chdir(tmp_path)
    assert main(["render", "fig8-up", "--spp", "1", "--width", "12", "--height", "12", "--device", "cpu"]) == 0
    img = read_image(tmp_path / "fig8-up.exr")  # default output name: the built-in scene's name
    assert img.shape[:2] == (12, 12) and np.all(np.isfinite(img))
    assert main(["render", "fig8-sideways"]) == 2
    assert "fig8-sideways: scene file not found (built-in scenes: cornell-box, fig8-down, fig8-up, smoke-room, aquarium)" \
        in capsys.readouterr().err
