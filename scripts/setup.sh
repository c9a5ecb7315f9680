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
if [ ${#need[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${need[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}"
fi

[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
extras=""; [ -n "${EXTRAS:-}" ] && extras="[${EXTRAS}]"
echo "setup: building hybridgi (C++ core; CUDA backend: ${HYBRIDGI_CUDA:-AUTO})"
HYBRIDGI_CUDA="${HYBRIDGI_CUDA:-AUTO}" .venv/bin/python -m pip install -q ".${extras}"
