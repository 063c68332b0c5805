#!/usr/bin/env bash
# The test suite: serial tests, then the MPI tests on two ranks, each listing its slowest
# tests. Run tools/setup.sh first.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
export OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1
$PY -m ruff check dsph tests tools
$PY -m pytest -q --durations=15 tests --ignore=tests/mpi "$@"
mpiexec -n 2 $PY -m pytest --with-mpi -q --durations=15 -p no:cacheprovider tests/mpi "$@"
