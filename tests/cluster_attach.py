"""Attach to a `ray start` cluster at each address in argv[1:] ('host:port', 'ray://host:port') and render
tests/test_cluster.py's ATTACH_RENDER there; prints {address: {digest, nodes}} as JSON (one line)."""
import json
import sys
import time

import ray

import hybridgi as hg

from hybridgi.cluster import render_cluster
from test_cluster import ATTACH_RENDER, scene

ray.init(address=sys.argv[1])  # wait for the second node to join (ray start returns before it has)
t0 = time.monotonic()
while sum(n["Alive"] for n in ray.nodes()) < 2 and time.monotonic() - t0 < 120:
    time.sleep(0.5)
ray.shutdown()
out = {}
for address in sys.argv[1:]:
    for attempt in range(3):
        try:
            r = render_cluster(scene("path"), address=address, **ATTACH_RENDER)
            break
        except hg.HybridGIError as e:
            # Ray's client server (ray://) starts one server process per client; on a loaded machine that
            # start sometimes fails ("Starting Ray client server failed", or the proxier reads the cmdline of
            # a process that has gone and aborts the connection: "Initialization failure from server"): Ray's
            # flake, not the address form's
            flaky = ("client server failed", "Initialization failure", "ConnectionAbortedError")
            if not address.startswith("ray://") or not any(f in str(e) for f in flaky) or attempt == 2:
                raise
            ray.shutdown()
            time.sleep(2.0)
    ray.shutdown()  # attached, not started: render_cluster leaves the connection open
    out[address] = {"digest": r.sums.digest(), "nodes": len({w["node"] for w in r.stats["per_worker"].values()})}
print(json.dumps(out))
