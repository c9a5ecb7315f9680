#!/usr/bin/env bash
# Installs what hybridgi needs on Debian 12 and builds it into .venv.
#   EXTRAS=test  also installs the test dependencies (and Debian's chromium for the viewer tests).
#   HYBRIDGI_CUDA=ON|OFF|AUTO  forces/forbids the CUDA backend (AUTO: if nvcc exists).
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
command -v python3 >/dev/null || need+=(python3)
python3 -c 'import venv, ensurepip' 2>/dev/null || need+=(python3-venv)
python3 -c 'import sysconfig, os, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' \
  || need+=(python3-dev)
command -v g++ >/dev/null || need+=(g++)
command -v cmake >/dev/null || need+=(cmake)
command -v ninja >/dev/null || need+=(ninja-build)
# the viewer's end-to-end tests drive Debian's chromium through Playwright (no browser download)
case ",${EXTRAS:-}," in *,test,*) [ -x /usr/bin/chromium ] || need+=(chromium) ;; esac
# .vdb volumes: OpenVDB's Python module (not on PyPI), run by Debian's python3 (codecs/volume_files.py)
case ",${EXTRAS:-}," in *,test,*) dpkg -s python3-openvdb >/dev/null 2>&1 || need+=(python3-openvdb) ;; esac
# the cluster tests run Ray in a private network namespace (unshare -n, ip link) and check its sockets (ss)
case ",${EXTRAS:-}," in *,test,*)
  command -v unshare >/dev/null || need+=(util-linux)
  { command -v ip >/dev/null && command -v ss >/dev/null; } || need+=(iproute2) ;; esac
if [ ${#need[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${need[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}"
fi

if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
fi
# Incremental builds: the build requirements (pyproject's [build-system] requires) live in .venv and
# pip builds without isolation. An isolated build gets a new temporary environment each time, so
# every compile line named a new nanobind include path and build/{wheel_tag} was rebuilt from
# scratch; with one environment and the same CMake defines (HYBRIDGI_CUDA, Release) the build
# directory is reused and ninja rebuilds only what changed. Installed once, never upgraded here.
mapfile -t build_reqs < <(.venv/bin/python - <<'PY'
import re
try:
    import tomllib
    reqs = tomllib.load(open("pyproject.toml", "rb"))["build-system"]["requires"]
except ImportError:  # Python < 3.11: read the one requires list of [build-system]
    section = open("pyproject.toml").read().split("[build-system]", 1)[1]
    reqs = re.findall(r'"([^"]+)"', re.search(r"requires\s*=\s*\[(.*?)\]", section, re.S).group(1))
print("\n".join(reqs))
PY
)
.venv/bin/python -m pip install -q "${build_reqs[@]}"
extras=""; [ -n "${EXTRAS:-}" ] && extras="[${EXTRAS}]"
echo "setup: building hybridgi into build/ (C++ core; CUDA backend: ${HYBRIDGI_CUDA:-AUTO}; only what changed is rebuilt)"
HYBRIDGI_CUDA="${HYBRIDGI_CUDA:-AUTO}" .venv/bin/python -m pip install -q --no-build-isolation ".${extras}"
