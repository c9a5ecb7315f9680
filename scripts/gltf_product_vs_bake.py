"""What baking a glTF material's weight products into one texture would cost, against the weight factor that
hybridgi uses (docs/scene-format.md, "glTF 2.0"): the Lambert weight (1 - m(x)) c(x) and the metal's m(x) c(x)
are products of two bilinearly filtered textures; a baked texture of the per-texel products, filtered in turn,
differs from them between texel centres by t (1 - t) (c1 - c0)(m1 - m0) per axis. This measures that difference
on an asset's own base-colour and metallic-roughness textures, at uniformly random uv points.

    python scripts/gltf_product_vs_bake.py ../shared/scenes/gltf-damaged-helmet/glTF/DamagedHelmet.gltf [--points N]

It needs the two textures on one texel grid (same size, sampler and uv transform), the only case a bake could
handle at all; it prints the statistics and the memory the bake would add.
"""
from __future__ import annotations

import argparse
import warnings

import numpy as np


def bilinear(tex: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """hybridgi's bilinear lookup with repeat addressing (textures/texture.h): texel centres at
    ((i + 0.5) / W, (j + 0.5) / H), uv (0, 0) the top-left corner."""
    h, w = tex.shape[:2]
    x, y = u * w - 0.5, v * h - 0.5
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, x1, y0, y1 = x0 % w, (x0 + 1) % w, y0 % h, (y0 + 1) % h
    return ((1 - fy) * ((1 - fx) * tex[y0, x0] + fx * tex[y0, x1]) +
            fy * ((1 - fx) * tex[y1, x0] + fx * tex[y1, x1]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("gltf")
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    import hybridgi as hg
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hg.SceneWarning)
        sc = hg.load_file(a.gltf, width=8, height=8)
    rows = []
    for node in sc.nodes():
        m = node.material
        if m is None or not any(c.weight_factor is not None and c.weight_texture is not None for c in m.components):
            continue
        metal = next(c for c in m.components if c.weight_factor is not None and c.weight_factor.offset == 0.0)
        ct, f = metal.weight_texture, metal.weight_factor
        ft = f.texture
        if ct.texels.shape != ft.texels.shape or not np.array_equal(ct.uv_transform, ft.uv_transform):
            print(f"{m.name}: the textures are not on one grid ({ct.texels.shape[:2]} vs {ft.texels.shape[:2]}): "
                  "a bake would have to resample one of them")
            continue
        c = ct.texels[..., :3].astype(np.float64) * np.asarray(metal.weight)
        mm = f.offset + f.scale * ft.texels[..., "rgba".index(f.channel)].astype(np.float64)[..., None]
        rng = np.random.default_rng(a.seed)
        u, v = rng.random(a.points), rng.random(a.points)
        cu, mu = bilinear(c, u, v), bilinear(mm, u, v)
        for what, exact, baked in (("metal m c", mu * cu, bilinear(mm * c, u, v)),
                                   ("lambert (1 - m) c", (1 - mu) * cu, bilinear((1 - mm) * c, u, v))):
            err = np.abs(baked - exact)
            rows.append((m.name, what, exact.mean(), err.mean(), np.sqrt((err ** 2).mean()), err.max(),
                         (err > 0.5 / 255).mean()))
        extra = ct.texels.nbytes  # the bake replaces the base-colour weight texture by two product textures
        print(f"{m.name}: {ct.texels.shape[1]}x{ct.texels.shape[0]} texels; a bake would add {extra / 2**20:.0f} MiB "
              f"(float32 RGBA) to the {len({id(ct), id(ft)})} textures these weights read")
    print(f"{'material':24s} {'weight':18s} {'mean':>8s} {'mean|err|':>10s} {'rms err':>9s} {'max err':>8s} "
          f"{'>0.5/255':>9s}")
    for r in rows:
        print(f"{r[0]:24s} {r[1]:18s} {r[2]:8.4f} {r[3]:10.2e} {r[4]:9.2e} {r[5]:8.4f} {100 * r[6]:8.2f}%")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
