"""Post-processing on distributed particles: sampling, validation measures."""
