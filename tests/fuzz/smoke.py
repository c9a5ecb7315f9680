"""A short, deterministic fuzz run of every target for the test suite (tests/test_fuzz_smoke.py).

    python tests/fuzz/smoke.py RUNS [SEED] [TARGET...]

No coverage guidance (atheris is for scripts/fuzz.sh): each target's committed corpus is mutated with
libFuzzer's simplest mutators (bit flips, byte sets to interesting values, inserts, erases, duplicated and
spliced spans, ASCII digits changed), from random.Random(SEED), so a run is the same on every machine.
Prints one line per target; on a finding it writes the input to $FUZZ_SMOKE_OUT (default: the scratch
folder), prints "FINDING <target> <file>: <error>" and exits 1. A segfault ends the process (the test
sees the signal and the last "RUNNING <target>" line).
"""
from __future__ import annotations

import os
import random
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import targets  # noqa: E402

_INTERESTING = (b"\x00", b"\xff", b"\x7f", b"\x80", b"\x00\x00\x00\x00", b"\xff\xff\xff\xff", b"\x00\x00\x80\x7f",
                b"\x00\x00\xc0\x7f", b"-1", b"0", b"1e308", b"nan", b"inf", b"99999999999999999999", b"-", b"\n", b" ",
                b"\"", b"<", b">", b"[", b"]", b"{", b"}", b",")


def mutate(rng: random.Random, data: bytes, corpus: list[bytes]) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(7)
        n = len(b)
        if op == 0 and n:  # flip a bit
            i = rng.randrange(n)
            b[i] ^= 1 << rng.randrange(8)
        elif op == 1:  # interesting bytes over or into the data
            v = rng.choice(_INTERESTING)
            i = rng.randint(0, n)
            if rng.random() < 0.5:
                b[i:i + len(v)] = v
            else:
                b[i:i] = v
        elif op == 2 and n:  # erase a span
            i = rng.randrange(n)
            del b[i:i + rng.randint(1, max(1, min(64, n - i)))]
        elif op == 3 and n:  # duplicate a span elsewhere
            i = rng.randrange(n)
            s = bytes(b[i:i + rng.randint(1, 128)])
            j = rng.randint(0, n)
            b[j:j] = s
        elif op == 4 and n:  # change an ASCII digit (counts, indices, sizes)
            digits = [i for i in range(n) if 48 <= b[i] <= 57]
            if digits:
                i = rng.choice(digits)
                b[i:i + 1] = str(rng.choice((0, 1, 9, 10**rng.randint(1, 15)))).encode()
        elif op == 5 and corpus:  # splice with another corpus file
            o = rng.choice(corpus)
            i, j = rng.randint(0, n), rng.randint(0, len(o))
            b = b[:i] + bytearray(o[j:])
        elif op == 6 and n:  # random byte
            b[rng.randrange(n)] = rng.randrange(256)
    return bytes(b[:65536])


def main():
    runs = int(sys.argv[1])
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    names = sys.argv[3:] or targets.ALL
    out = Path(os.environ.get("FUZZ_SMOKE_OUT", str(targets.scratch())))
    for name in names:
        corpus = [f.read_bytes() for f in sorted((HERE / "corpus" / name).iterdir()) if f.is_file()]
        rng = random.Random(f"{seed}:{name}")
        print(f"RUNNING {name}", flush=True)
        counts = {"ok": 0, "error": 0}
        t0 = time.process_time()
        for k in range(runs):
            data = corpus[k] if k < len(corpus) else mutate(rng, rng.choice(corpus), corpus)
            try:
                counts[targets.run(name, data)] += 1
            except Exception as e:  # noqa: BLE001 - a finding: anything but a HybridGIError
                p = out / f"{name}-finding-{k}"
                p.write_bytes(data)
                print(f"FINDING {name} {p}: {type(e).__name__}: {' '.join(str(e).split())[:300]}", flush=True)
                sys.exit(1)
        print(f"{name}: {runs} runs, {counts['ok']} rendered/read, {counts['error']} HybridGIError, "
              f"{time.process_time() - t0:.1f} s CPU", flush=True)


if __name__ == "__main__":
    main()
