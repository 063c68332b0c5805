"""The halo transfer on two ranks: every halo row a refresh writes holds its owner's value, and
the halo is exactly the set of particle images (periodic ones included) within the halo width
of the rank's slab."""

import numpy as np
import pytest
from mpi4py import MPI

from dsph.domain import Domain
from dsph.parallel.decomposition import equal_slabs
from dsph.parallel.halo import HaloTransfer

WIDTH = 0.15
LENGTH = np.array([1.0, 0.6])


def owned_particles(comm, slabs):
    """The same 300 random particles on every rank, each rank keeping those in its slab."""
    rng = np.random.default_rng(11)
    x = rng.uniform([0.0, 0.0], LENGTH, size=(300, 2))
    ids = np.arange(len(x))
    mine = slabs.owner(x[:, 0]) == comm.Get_rank()
    return x, ids[mine], x[mine]


def value(ids, round_=0):
    """A column whose value names the particle (and the refresh round)."""
    return np.column_stack([ids * 1.5 + round_, -ids - 0.25 * round_])


@pytest.mark.mpi(min_size=2)
def test_refresh_gives_every_halo_row_its_owners_value_periodic_images_included():
    comm = MPI.COMM_WORLD
    dom = Domain(lo=(0.0, 0.0), hi=tuple(LENGTH), periodic=(True, True))
    slabs = equal_slabs(dom, 0, comm.Get_size(), 0.05, min_width=0.2)
    x_all, ids, x = owned_particles(comm, slabs)
    halo = HaloTransfer.plan(comm, x, slabs, dom, WIDTH)
    n_own = len(ids)
    # the caller's order: owned rows first, then the halo rows as they arrive
    halo.place(send_pos=halo.index, recv_pos=n_own + np.arange(halo.n_halo))
    halo_ids = halo.send_owned(ids[halo.index]).astype(np.int64)

    positions = np.full((n_own + halo.n_halo, 2), np.nan)
    positions[:n_own] = x
    column = np.full((n_own + halo.n_halo, 2), np.nan)
    scalar = np.full(n_own + halo.n_halo, np.nan)
    for round_ in (0, 1):  # the second refresh reuses the buffers of the first
        column[:n_own] = value(ids, round_)
        scalar[:n_own] = ids + 0.5 * round_
        halo.refresh(column, scalar)
        assert np.array_equal(column[n_own:], value(halo_ids, round_))
        assert np.array_equal(scalar[n_own:], halo_ids + 0.5 * round_)
    halo.refresh_positions(positions)

    # each halo position is an image of the particle's own position ...
    image = (positions[n_own:] - x_all[halo_ids]) / LENGTH
    assert np.abs(image - np.round(image)).max() < 1e-12
    # ... and the halo is every image within WIDTH of this slab, but no owned original
    lo, hi = slabs.slab(comm.Get_rank())
    expected = set()
    for i, p in enumerate(x_all):
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                q = p + LENGTH * [sx, sy]
                home = sx == sy == 0 and lo <= p[0] < hi
                if (not home and lo - WIDTH <= q[0] < hi + WIDTH
                        and -WIDTH <= q[1] < LENGTH[1] + WIDTH):
                    expected.add((i, sx, sy))
    got = {(int(i), int(s[0]), int(s[1])) for i, s in zip(halo_ids, np.round(image),
                                                          strict=True)}
    assert got == expected
    assert sum(1 for _, sx, sy in got if (sx, sy) != (0, 0)) > 10  # periodic images
    assert sum(1 for _, sx, sy in got if (sx, sy) == (0, 0)) > 10  # the other rank's
