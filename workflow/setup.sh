#!/usr/bin/env bash
# Idempotent set-up: Debian packages of shared/STACK.md (installed only if missing) and a
# virtual environment from Debian's /usr/bin/python3 with the pinned pip packages.
set -euo pipefail
cd "$(dirname "$0")/.."
PKGS=(liggghts libliggghts-dev liggghts-doc python3-dolfinx python3-gmsh gmsh python3-meshio
      python3-mpi4py python3-h5py python3-scipy python3-matplotlib python3-pytest python3-venv
      openmpi-bin g++ make libopenblas0-serial)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
else
  echo "setup: Debian packages present"
fi
if [ ! -x .venv/bin/python ]; then
  /usr/bin/python3 -m venv --system-site-packages .venv
fi
if ! cmp -s requirements.txt .venv/.requirements.installed; then
  .venv/bin/pip install -q --disable-pip-version-check -r requirements.txt
  cp requirements.txt .venv/.requirements.installed
fi
.venv/bin/python -c "import dolfinx, h5py, scipy, pyvista, matplotlib" \
  || { echo "setup: the virtual environment cannot import its packages" >&2; exit 1; }
echo "setup: ready (.venv, $(cd "${TMPDIR:-/tmp}" && liggghts -log none -h | sed -n 's/.*(Version \(.*\), compiled.*/\1/p' | head -1))"
