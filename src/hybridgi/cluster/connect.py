"""Connecting to Ray: the embedded local cluster (loopback only) or an existing cluster (docs/cluster.md).

Ray is an optional extra (`pip install hybridgi[cluster]`); it is imported here, lazily, and nowhere at
module import time, so `import hybridgi` works without it.
"""
from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass, field

from ..errors import HybridGIError

# How long an address may take to answer before render_cluster gives up (a TCP connect, then ray.init).
CONNECT_TIMEOUT = 10.0


def import_ray():
    """The ray module, or a HybridGIError that says what to install."""
    try:
        import ray
    except ImportError as e:
        raise HybridGIError("cluster rendering needs Ray, an optional dependency: pip install 'hybridgi[cluster]' "
                            f"(or pip install 'ray[default]'); importing it failed: {e}") from None
    return ray


def _host_port(address: str) -> tuple[str, int] | None:
    """(host, port) of 'host:port' or 'ray://host:port'; None for 'auto'."""
    if address == "auto":
        return None
    rest = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = rest.rpartition(":")
    host = host.strip("[]")  # [::1]:6379
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise HybridGIError(f"cluster address {address!r}: expected 'auto', 'host:port' (the head's GCS port, "
                            "6379 by default) or 'ray://host:port' (its client server, 10001 by default)")
    return host, int(port)


def probe(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Fail fast, with a clear error, when nothing accepts a TCP connection at the address (ray.init would
    otherwise retry for a minute or more before it says anything)."""
    hp = _host_port(address)
    if hp is None:
        return
    t0 = time.monotonic()
    last = None
    while True:  # a head that is just starting gets the whole timeout
        try:
            with socket.create_connection(hp, timeout=max(0.1, timeout - (time.monotonic() - t0))):
                return
        except OSError as e:
            last = e
        if time.monotonic() - t0 + 0.25 >= timeout:
            break
        time.sleep(0.25)
    raise HybridGIError(f"cluster address {address!r}: nothing answers at {hp[0]}:{hp[1]} within {timeout:g} s "
                        f"({last.strerror or last}); is `ray start --head` running there and the port open?")


@dataclass
class Connection:
    """This process's Ray connection; `close()` shuts down only a cluster that `connect` started."""
    ray: object
    started: bool
    address: str | None
    resources: dict = field(default_factory=dict)

    def close(self) -> None:
        if self.started and self.ray.is_initialized():
            self.ray.shutdown()


def connect(address: str | None = None, cpus: float | None = None, gpus: float | None = None,
            timeout: float = CONNECT_TIMEOUT) -> Connection:
    """Start the embedded cluster (address None: `cpus` CPUs, default os.cpu_count(), bound to 127.0.0.1 and
    without the dashboard) or attach to `address` ('auto', 'host:port', 'ray://host:port'). A process that is
    already connected (ray.init called by the caller) keeps its connection, which is left open."""
    ray = import_ray()
    if address is not None:
        if not isinstance(address, str):
            raise HybridGIError(f"cluster address must be a string ('auto', 'host:port' or 'ray://host:port'), "
                                f"got {address!r}")
        probe(address, timeout)
    if ray.is_initialized():
        return Connection(ray, False, address, dict(ray.cluster_resources()))
    # Ray's usage statistics would be sent to an outside server; a renderer has no business doing that.
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        if address is None:
            n = os.cpu_count() if cpus is None else cpus
            kw = {} if gpus is None else {"num_gpus": gpus}
            # _node_ip_address keeps the node's advertised address on loopback; Ray still listens on every
            # interface for some ports, hence the tests' private network namespace (docs/cluster.md).
            # address="local": a new instance even where `ray start` runs on this machine (plain ray.init()
            # would attach to that cluster, found through /tmp/ray/ray_current_cluster)
            ray.init(address="local", num_cpus=max(1, int(round(n))), _node_ip_address="127.0.0.1",
                     include_dashboard=False,
                     log_to_driver=False, configure_logging=False, namespace="hybridgi", **kw)
            started = True
        else:
            ray.init(address=address, log_to_driver=False, configure_logging=False, namespace="hybridgi")
            started = False
    except HybridGIError:
        raise
    except Exception as e:  # ConnectionError, TimeoutError, RuntimeError, ValueError from Ray
        what = "starting the embedded Ray cluster" if address is None else f"cluster address {address!r}"
        raise HybridGIError(f"{what}: {type(e).__name__}: {e}") from None
    return Connection(ray, started, address, dict(ray.cluster_resources()))
