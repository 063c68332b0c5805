#!/usr/bin/env bash
# Set up dsph: an MPI implementation, parallel HDF5, and a .venv with mpi4py and h5py built
# against that MPI. Safe to re-run: steps already done are skipped.
#
# On a cluster, load your MPI and parallel-HDF5 modules first; if `mpicc` is on PATH the system
# packages are not touched. Point HDF5_DIR at your parallel HDF5 if it is not found by itself.
set -euo pipefail
cd "$(dirname "$0")/.."

log() { printf '[setup] %s\n' "$*"; }

find_parallel_hdf5() {
  # An HDF5_DIR given by the user wins; then Debian's MPICH flavour; then h5pcc's location.
  if [ -n "${HDF5_DIR:-}" ]; then echo "$HDF5_DIR"; return 0; fi
  local multiarch
  multiarch=$(gcc -print-multiarch 2>/dev/null || echo "$(uname -m)-linux-gnu")
  for d in "/usr/lib/$multiarch/hdf5/mpich" "/usr/lib/$multiarch/hdf5/openmpi"; do
    if [ -f "$d/include/hdf5.h" ] || [ -f "$d/lib/libhdf5.so" ]; then echo "$d"; return 0; fi
  done
  if command -v h5pcc >/dev/null 2>&1; then dirname "$(dirname "$(command -v h5pcc)")"; return 0; fi
  return 1
}

if ! command -v mpicc >/dev/null 2>&1 || ! find_parallel_hdf5 >/dev/null; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    log "installing MPICH and parallel HDF5 from Debian packages"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mpich libhdf5-mpich-dev >/dev/null
  else
    echo "[setup] error: need an MPI compiler wrapper (mpicc) and a parallel HDF5." >&2
    echo "[setup] On Debian/Ubuntu as root: apt-get install mpich libhdf5-mpich-dev." >&2
    echo "[setup] On a cluster: module load your MPI and parallel HDF5, set HDF5_DIR, re-run." >&2
    exit 1
  fi
fi
HDF5_DIR=$(find_parallel_hdf5) || { echo "[setup] error: no parallel HDF5 found; set HDF5_DIR" >&2; exit 1; }
export HDF5_DIR
log "MPI: $(command -v mpicc); parallel HDF5: $HDF5_DIR"

PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
VPY=.venv/bin/python
$VPY -m pip install -q --upgrade pip
$VPY -m pip install -q numpy numba Cython "setuptools>=77" pkgconfig wheel

# mpi4py from source against the MPI found above: the PyPI wheel expects libmpi.so.12,
# which Debian's MPICH does not ship.
if ! $VPY -c "import mpi4py.MPI" >/dev/null 2>&1; then
  log "building mpi4py against $(command -v mpicc) (a few minutes the first time)"
  CC=mpicc MPICC=mpicc $VPY -m pip install -q --no-binary=mpi4py mpi4py
fi

# h5py without build isolation: in an isolated build pip rebuilds mpi4py and one compiler
# process was seen to grow past 20 GB of memory.
if ! $VPY -c "import h5py, sys; sys.exit(0 if h5py.get_config().mpi else 1)" >/dev/null 2>&1; then
  log "building h5py against parallel HDF5 in $HDF5_DIR (a few minutes the first time)"
  $VPY -m pip uninstall -q -y h5py >/dev/null 2>&1 || true
  CC=mpicc HDF5_MPI=ON $VPY -m pip install -q --no-binary=h5py --no-build-isolation h5py
fi

$VPY -m pip install -q -e ".[dev]"
$VPY -c "import h5py, sys; assert h5py.get_config().mpi, 'h5py was built without MPI'"
log "done: $($VPY -c 'import mpi4py.MPI as M, h5py, numba; print("mpi4py", M.Get_library_version().splitlines()[0].strip(), "| h5py", h5py.__version__, "| numba", numba.__version__)')"
