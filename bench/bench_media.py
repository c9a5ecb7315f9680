#!/usr/bin/env python3
"""Free-flight sampling (delta tracking) and ratio-tracking transmittance against the majorant grid's
resolution: rays per second and null collisions per ray on one thread, through the
_core.testing hooks (cpp/src/bindings/testing_media.cpp). Grids: a sparse 64^3 "smoke ball" (density
only within radius 0.15 of the centre) and, when ../shared is there, Mitsuba's 16^3 test grids
(volumes-mitsuba-media-grids: sigmat.vol, albedo.vol). Numbers in docs/media.md. Not a test.

    PYTHONPATH=src python3 bench/bench_media.py [--rays 200000] [--repeats 3]
"""
import argparse
import os
import time

os.environ["OMP_NUM_THREADS"] = "1"

import numpy as np

from hybridgi import _core
from hybridgi.scene.media import Medium, pack_media

HERE = os.path.dirname(os.path.abspath(__file__))
MITSUBA = os.path.join(HERE, "..", "..", "shared", "scenes", "volumes-mitsuba-media-grids")


def smoke_ball(n=64, seed=0):
    z, y, x = (np.mgrid[0:n, 0:n, 0:n] + 0.5) / n
    rng = np.random.default_rng(seed)
    return np.where((x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2 < 0.15 ** 2, rng.random((n, n, n)) * 4, 0.0)


def run(name, params, rays, repeats, majorant_res):
    rng = np.random.default_rng(1)
    o = np.column_stack([rng.random(rays), rng.random(rays), np.full(rays, -0.5)]).astype(np.float32)
    d = np.tile(np.float32([0, 0, 1]), (rays, 1))
    tmax = np.full(rays, 3.0, np.float32)
    hero = (np.arange(rays) % 3).astype(np.uint32)
    print(f"\n{name}, {rays} rays along +z through the unit cube, best of {repeats}\n")
    print("| majorant_res | free flight, M rays/s | null collisions / ray | ratio tracking, M rays/s |")
    print("|---|---|---|---|")
    for mr in majorant_res:
        recs, data = pack_media([Medium("heterogeneous", majorant_res=mr, **params)])
        rec = np.frombuffer(recs.tobytes(), np.uint8)
        ff, tr = [], []
        for _ in range(repeats):
            t0 = time.process_time()
            r = _core.testing.medium_free_flight(rec, data, 0, o, d, tmax, hero, 1, True)
            ff.append(time.process_time() - t0)
            t0 = time.process_time()
            _core.testing.medium_transmittance(rec, data, 0, o, d, tmax, hero, 2)
            tr.append(time.process_time() - t0)
        print(f"| {mr} | {rays / min(ff) / 1e6:.2f} | {r[6].mean():.2f} | {rays / min(tr) / 1e6:.2f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rays", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    run("smoke ball 64^3, sigma_t (8, 10, 12), albedo 0.9", dict(density=smoke_ball(), sigma_t=(8, 10, 12), albedo=0.9),
        a.rays, a.repeats, (1, 4, 8, 16))
    if os.path.isdir(MITSUBA):
        run("Mitsuba's sigmat.vol (16^3, 0..5) with albedo.vol, scale 4",
            dict(density=os.path.join(MITSUBA, "sigmat.vol"), albedo=os.path.join(MITSUBA, "albedo.vol"), scale=4.0),
            a.rays, a.repeats, (1, 2, 4, 16))


if __name__ == "__main__":
    main()
