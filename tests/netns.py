"""Ray listens on every interface of its machine whatever it is told, so every test module that starts Ray
runs inside a private network namespace that holds only loopback (`unshare -n`; the project's network rule:
tests send traffic only to 127.0.0.0/8 or ::1). Run normally, such a module holds one outer test that calls
`rerun_in_private_netns(__file__)`; inside the namespace, `in_private_netns()` is True and its real tests run."""
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

_GUARD = "HYBRIDGI_PRIVATE_NETNS"


def in_private_netns() -> bool:
    """True when this process sees no network interface but lo (/proc/net/dev is per namespace;
    /sys/class/net shows the namespace sysfs was mounted in)."""
    try:
        lines = Path("/proc/net/dev").read_text().splitlines()[2:]
    except OSError:
        return False
    return [ln.split(":", 1)[0].strip() for ln in lines] == ["lo"]


def rerun_in_private_netns(path: str, timeout: float = 900.0) -> None:
    """Run the test module `path` again under `unshare -n` with loopback up; fail with its output if it fails."""
    # root: a network namespace; anyone else: inside a user namespace of their own (unshare -r)
    unshare = next((u for u in (["unshare", "-n"], ["unshare", "-r", "-n"])
                    if subprocess.run(u + ["true"], capture_output=True).returncode == 0), None)
    if unshare is None:
        pytest.skip("unshare -n (and unshare -rn) is not permitted here; Ray must not run outside a private "
                    "network namespace")
    if os.environ.get(_GUARD):  # never recurse, whatever the detection says
        pytest.fail("already re-run under unshare -n, yet interfaces other than lo are visible")
    cmd = (f"ip link set lo up && exec {sys.executable} -m pytest -q -p no:cacheprovider -p no:xdist -rs "
           f"{Path(path).name}")
    # Ray keeps its sockets and session files under one temporary folder (/tmp/ray); two modules running
    # at once (pytest -n) in two namespaces would share it, so each gets its own.
    with tempfile.TemporaryDirectory(prefix="hg-ray-", dir="/tmp") as tmp:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p), RAY_TMPDIR=tmp, **{_GUARD: "1"})
        t0 = time.monotonic()
        out = subprocess.run(unshare + ["sh", "-c", cmd], cwd=Path(path).parent, capture_output=True,
                             text=True, timeout=timeout, env=env)
    text = out.stdout + out.stderr
    print(text[-3000:])
    assert out.returncode == 0, f"{Path(path).name} failed in the network namespace:\n{text[-8000:]}"
    assert " passed" in out.stdout and "failed" not in out.stdout, text[-3000:]
    print(f"{Path(path).name} took {time.monotonic() - t0:.0f} s in the namespace")
