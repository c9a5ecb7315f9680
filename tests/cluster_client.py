"""A client that tests/test_cluster.py kills with SIGKILL mid-render: attaches to the test's Ray cluster
(argv[1]) and renders with a checkpoint (argv[2]) written after every batch, slowly (each progress call
sleeps), so that the kill lands while batches are left. The render's settings are test_cluster.KILL_RENDER."""
import json
import sys
import time

from hybridgi.cluster import render_cluster
from test_cluster import KILL_RENDER, kill_scene

address, ckpt = sys.argv[1], sys.argv[2]
render_cluster(kill_scene(), address=address, checkpoint=ckpt, checkpoint_every=1e-3,
               progress=lambda done, total: time.sleep(0.05), **KILL_RENDER)
print(json.dumps({"finished": True}))
