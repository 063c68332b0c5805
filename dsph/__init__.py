"""dsph: MPI-parallel SPH for pore-scale flow in porous media."""

__version__ = "0.1.0"
