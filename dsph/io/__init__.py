"""Output: parallel HDF5 snapshots with an XDMF index, and the diagnostics time series."""
