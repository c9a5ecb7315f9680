"""Ray listens on every interface of its machine whatever it is told, so every test that starts Ray runs
inside a private network namespace that holds only loopback (`unshare -n`; the project's network rule:
tests send traffic only to 127.0.0.0/8 or ::1). A test module calls `rerun_in_private_netns(__file__)`
from its one outer test when `in_private_netns()` is False; inside, its real tests run."""
import subprocess
import sys
from pathlib import Path


def in_private_netns() -> bool:
    """True when this process sees no network interface but loopback."""
    try:  # /proc/self/net is this process's namespace (/sys/class/net shows the one sysfs was mounted in)
        with open("/proc/self/net/dev") as f:
            names = [line.split(":", 1)[0].strip() for line in f.readlines()[2:]]
    except OSError:
        return False
    return names == ["lo"]


def rerun_in_private_netns(path: str, timeout: float = 900.0) -> None:
    """Run the test module `path` again under `unshare -n` with loopback up; fail with its output if it fails."""
    script = 'ip link set lo up && exec "$0" -m pytest -q -p no:cacheprovider -p no:randomly -rs "$1"'
    cmd = ["unshare", "-n", "sh", "-c", script, sys.executable, str(path)]
    try:
        r = subprocess.run(cmd, cwd=Path(path).parent, capture_output=True, text=True, timeout=timeout)
    except FileNotFoundError:
        raise AssertionError("unshare (util-linux) is needed to run the Ray tests in a private network namespace")
    out = (r.stdout[-6000:] + "\n" + r.stderr[-3000:]).strip()
    if r.returncode != 0:
        raise AssertionError(f"{Path(path).name} under unshare -n failed (rc {r.returncode}):\n{out}")
    print(out)
