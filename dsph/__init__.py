"""dsph: MPI-parallel SPH for pore-scale flow in porous media."""

from pathlib import Path

from dsph import numba_cache

__version__ = "0.1.0"

numba_cache.configure(Path(__file__).parent)
