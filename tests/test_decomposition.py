"""Slabs and the halo plan on one rank (periodic images through the halo mechanism)."""

import numpy as np
import pytest
from mpi4py import MPI

from dsph.domain import Domain
from dsph.parallel import exchange
from dsph.parallel.decomposition import DecompositionError, equal_slabs


def test_too_many_ranks_is_refused_with_the_largest_possible_count():
    dom = Domain(lo=(0.0, 0.0), hi=(1.0, 1.0), periodic=(True, True))
    slabs = equal_slabs(dom, 0, 4, 0.05, min_width=0.2)
    assert np.allclose(slabs.bounds, [0, 0.25, 0.5, 0.75, 1.0])
    with pytest.raises(DecompositionError, match=r"run on at most 5 rank\(s\)"):
        equal_slabs(dom, 0, 6, 0.05, min_width=0.2)


def test_halo_plan_makes_every_periodic_image_within_the_width():
    dom = Domain(lo=(0.0, 0.0), hi=(1.0, 2.0), periodic=(True, True))
    slabs = equal_slabs(dom, 0, 1, 0.1, min_width=0.1)
    rng = np.random.default_rng(3)
    x = rng.uniform([0, 0], [1, 2], size=(400, 2))
    width = 0.15
    plan = exchange.plan_halo(MPI.COMM_SELF, x, slabs, dom, width)
    images = {(int(i), tuple(np.round(s, 12))) for i, s in zip(plan.index, plan.shift,
                                                               strict=True)}
    # brute force: every shifted copy that lands within width of the box, except the original
    expected = set()
    for i, p in enumerate(x):
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                if sx == sy == 0:
                    continue
                q = p + [sx * 1.0, sy * 2.0]
                if (-width <= q[0] < 1 + width) and (-width <= q[1] < 2 + width):
                    expected.add((i, (sx * 1.0, sy * 2.0)))
    assert images == expected
    assert len(expected) > 50


def test_wrap_touches_only_particles_outside():
    dom = Domain(lo=(0.0, -1.0), hi=(1.0, 1.0), periodic=(True, False))
    x = np.array([[0.3, 0.0], [1.2, 0.5], [-0.1, -0.5]])
    before = x.copy()
    dom.wrap(x)
    assert x[0].tolist() == before[0].tolist()
    assert np.allclose(x[1], [0.2, 0.5]) and np.allclose(x[2], [0.9, -0.5])
    assert dom.outside(np.array([[0.5, 1.5]])).tolist() == [True]
