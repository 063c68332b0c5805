"""Numba kernels for the SPH model. Plain arrays and scalars in, no MPI, no config objects."""
