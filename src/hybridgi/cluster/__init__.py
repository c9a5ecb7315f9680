"""Cluster rendering on Ray (issue #18; docs/cluster.md): one render spread over many processes and
machines, merged exactly (hybridgi.film), surviving the loss of workers and of the client (checkpoints).

Ray is an optional extra (`pip install hybridgi[cluster]`): this package imports it only when a render
starts, and says what to install when it is missing.

    from hybridgi.cluster import render_cluster
    res = render_cluster(scene, spp=256, workers=4)          # embedded cluster on loopback
    res = render_cluster(scene, spp=256, address="auto")     # an existing cluster (ray start --head)
    hybridgi.write_image("out.exr", res.image())
"""
from .connect import connect, import_ray
from .frames import FramesResult, render_frames_cluster
from .run import ClusterResult, WorkerPool, render_cluster, run_job
from .workers import FrameWorker, RenderWorker, scene_payload

__all__ = ["ClusterResult", "FrameWorker", "FramesResult", "RenderWorker", "WorkerPool", "connect", "import_ray",
           "render_cluster", "render_frames_cluster", "run_job", "scene_payload"]
