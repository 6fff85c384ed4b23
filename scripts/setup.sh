#!/usr/bin/env bash
# Sets up latticefrac in ./.venv: Debian's SuiteSparse and OpenBLAS (for the CHOLMOD solver,
# when run as root on Debian), then the package with its test extras.
set -euo pipefail
cd "$(dirname "$0")/.."
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  if ! dpkg -s libsuitesparse-dev libopenblas0-pthread >/dev/null 2>&1; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libsuitesparse-dev libopenblas0-pthread >/dev/null
  fi
fi
python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip 2>&1 | grep -v '^WARNING: Location' || true
extras="test"
if [ -e /usr/include/suitesparse/cholmod.h ]; then extras="test,cholmod"; fi
.venv/bin/python -m pip install -q -e ".[$extras]" 2>&1 | grep -v '^WARNING: Location' || true
.venv/bin/python -c "import latticefrac, numba, pyamg, meshio, rerun" 
echo "latticefrac set up in .venv (extras: $extras)"
