"""Output: parallel HDF5 snapshots with an XDMF index, checkpoints, the diagnostics time
series and its reader, validation.json/png, strict JSON files and the plots of `dsph plot`."""
