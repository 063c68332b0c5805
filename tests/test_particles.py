"""Particle storage: checkpoints written before a particle field was dropped still load."""

import numpy as np
from mpi4py import MPI

from dsph.io.checkpoint import read_checkpoint, write_checkpoint
from dsph.particles import FLOAT_FIELDS, Particles
from dsph.run.build import particles_from_checkpoint


def test_a_checkpoint_with_the_dropped_wall_acc_field_loads(tmp_path):
    """Until issue 17 every particle carried `wall_acc` (always zero); its checkpoints must
    restart, the field ignored and every other one kept."""
    assert "wall_acc" not in FLOAT_FIELDS
    rng = np.random.default_rng(5)
    P = Particles.empty(2, 12)
    for name, a in P.arrays.items():
        P.arrays[name] = (np.arange(a.size).reshape(a.shape) if a.dtype == np.int64
                          else rng.normal(size=a.shape))
    rows = dict(P.arrays, wall_acc=np.zeros((12, 2)))
    path = write_checkpoint(tmp_path, MPI.COMM_SELF, 7, {"step": 7}, {},
                            np.array([0.0, 1.0]), rows, keep=1)
    loaded = particles_from_checkpoint(2, read_checkpoint(path, MPI.COMM_SELF))
    assert sorted(loaded.arrays) == sorted(P.arrays)
    for name, a in P.arrays.items():
        assert np.array_equal(loaded.arrays[name], a), name
