"""Random-mutation fuzzing of .vdb reading (issue #20; docs/reliability.md, "NanoVDB and OpenVDB").

    python scripts/fuzz_vdb.py [RUNS] [SEED]        (default 1500 runs, seed 7)

hybridgi reads .vdb files through Debian's python3-openvdb in a process per file (codecs/_openvdb_read.py),
about 0.5 s each, too slow for libFuzzer's 10^5 runs; this mutates a small FloatGrid written by OpenVDB
itself (byte flips, boundary integers, deletions, insertions) and reads each file with `read_volume`.
Every outcome must be a volume with finite values or a one-line HybridGIError; anything else is a finding.
Exit status 1 when there was one."""
import collections
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hybridgi.codecs.volume_files import OPENVDB_PYTHON, openvdb_available, read_volume
from hybridgi.errors import HybridGIError

SEED_SCRIPT = """
import sys, numpy as np
try:
    import pyopenvdb as vdb
except ImportError:
    import openvdb as vdb
g = vdb.FloatGrid(); g.name = 'density'
g.copyFromArray((np.arange(24, dtype=np.float32).reshape(2, 3, 4) / 24.0), ijk=(1, -2, 3))
g.transform = vdb.createLinearTransform(voxelSize=0.5)
vdb.write(sys.argv[1], grids=[g])
"""


def mutate(rng: random.Random, seed: bytes) -> bytes:
    b = bytearray(seed)
    for _ in range(rng.randint(1, 6)):
        r, i = rng.random(), rng.randrange(len(b))
        if r < 0.6:
            b[i] = rng.randrange(256)
        elif r < 0.75:  # integers at the edges: counts, sizes and offsets read from the file
            b[i:i + 4] = rng.choice([b"\xff\xff\xff\x7f", b"\0\0\0\0", b"\xff\xff\xff\xff", b"\0\0\x80\x7f"])
        elif r < 0.9:
            del b[i:i + rng.randint(1, 32)]
        else:
            b[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    return bytes(b)


def main():
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 1500
    rng = random.Random(int(sys.argv[2]) if len(sys.argv) > 2 else 7)
    if not openvdb_available():
        sys.exit(f"fuzz_vdb: OpenVDB's Python module is missing (apt install python3-openvdb; {OPENVDB_PYTHON})")
    tmp = Path(tempfile.mkdtemp())
    subprocess.run([OPENVDB_PYTHON, "-c", SEED_SCRIPT, str(tmp / "seed.vdb")], check=True)
    seed, path = (tmp / "seed.vdb").read_bytes(), tmp / "f.vdb"
    out, t0 = collections.Counter(), time.time()
    for _ in range(runs):
        data = mutate(rng, seed)
        path.write_bytes(data)
        try:
            v = read_volume(path)
            out["read" if np.isfinite(v.values).all() else "FINDING non-finite values"] += 1
        except HybridGIError as e:
            out["error" if "\n" not in str(e) else "FINDING multi-line error"] += 1
        except Exception as e:  # noqa: BLE001 - what the fuzzer looks for
            out[f"FINDING {type(e).__name__}: {e}"[:200]] += 1
            (tmp / f"finding-{sum(out.values())}.vdb").write_bytes(data)
    print(f"{runs} runs in {time.time() - t0:.0f} s: {dict(out)} (files in {tmp})")
    sys.exit(1 if any(k.startswith("FINDING") for k in out) else 0)


if __name__ == "__main__":
    main()
