"""Reused (Verlet) neighbour lists hold every pair within the kernel support, checked against
a periodic k-d tree at every step of a run in which particles cross periodic faces."""

import numpy as np
from mpi4py import MPI
from scipy.spatial import cKDTree

from dsph.config import resolve
from dsph.run import setup


def box(kernel: str):
    return resolve({
        "case": {"builder": "periodic_box", "dim": 2},
        "periodic_box": {"cells": [16.0, 16.0], "dx": 0.05, "mean_velocity": [0.3, -0.2],
                         "amplitude": 0.5, "noise": 0.1, "seed": 3},
        "fluid": {"density": 1.0, "viscosity": 0.01},
        "sph": {"kernel": kernel},
        "time": {"t_end": 10.0},
    })


def listed_pairs_within(sim, radius: float) -> set[tuple[int, int]]:
    """(id, id) pairs the current lists hold whose distance at the current positions is below
    radius."""
    P, nb = sim.particles, sim.neighbourhood
    halo = nb.halo
    xs, ids = np.zeros((nb.n_rows, P.dim)), np.zeros(nb.n_rows, dtype=np.int64)
    xs[nb.own_pos], ids[nb.own_pos] = P.x, P.id
    xs[halo.recv_pos] = P.x[halo.index] + halo.shift  # one rank: it receives what it sends
    ids[halo.recv_pos] = P.id[halo.index]
    pairs = set()
    for t, i in enumerate(nb.fluid_t):
        js = nb.nbr[nb.nbr_start[t]:nb.nbr_start[t + 1]]
        r = np.linalg.norm(xs[i] - xs[js], axis=1)
        pairs.update((int(ids[i]), int(ids[j])) for j in js[r < radius])
    return pairs


def true_pairs_within(sim, radius: float) -> set[tuple[int, int]]:
    P, d = sim.particles, sim.domain
    L = d.length
    tree = cKDTree(np.mod(P.x - np.asarray(d.lo), L), boxsize=L)
    pairs = set()
    for a, b in tree.query_pairs(radius):
        pairs.add((int(P.id[a]), int(P.id[b])))
        pairs.add((int(P.id[b]), int(P.id[a])))
    return pairs


def test_reused_lists_never_miss_a_pair_inside_the_support():
    for kernel in ("quintic", "wendland_c4"):
        _, sim = setup(MPI.COMM_SELF, box(kernel))
        # a little inside the support: pairs right at q = k add zero and may round either way
        radius = sim.num.cutoff * (1 - 1e-9)
        reused = 0
        for _ in range(40):
            sim.current_fields()
            assert listed_pairs_within(sim, radius) == true_pairs_within(sim, radius)
            before = sim.neighbourhood
            sim.advance()
            reused += sim.neighbourhood is before
        # the test means something only if lists were reused across steps
        assert reused > 20, reused
