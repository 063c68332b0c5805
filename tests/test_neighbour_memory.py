"""Memory per particle: int32 neighbour indices where the row count allows them, exactly the
entries the build found, never two sets of lists alive at once, no fields held past their last
reader. None of it may change a result: the int32 lists and the forces computed from them equal
the int64 ones bit for bit."""

import weakref

import numpy as np
import pytest
from mpi4py import MPI

import dsph.neighbourhood as neighbourhood
from dsph.config import resolve
from dsph.neighbourhood import NeighbourBuilder, index_dtype
from dsph.run import setup


def channel():
    """Walls and fluid: both target kinds, the wall ghost pass and the viscous forces."""
    return resolve({
        "case": {"builder": "poiseuille", "dim": 2},
        "poiseuille": {"resolution": 12},
        "fluid": {"density": 1.0, "viscosity": 0.01},
        "body_force": {"acceleration": [0.1, 0.0]},
        "time": {"t_end": 1.0},
    })


def build(sim, builder):
    return builder.build(sim.comm, sim.particles, sim.particles.x, sim.slabs, sim.domain,
                         sim.grid, sim.step)


@pytest.fixture
def sim():
    _, s = setup(MPI.COMM_SELF, channel())
    for _ in range(3):
        s.advance()
    return s


def test_lists_are_int32_and_hold_exactly_the_entries_needed(sim):
    nb = build(sim, NeighbourBuilder(sim.num))
    assert nb.nbr.dtype == np.int32
    assert nb.nbr.size == nb.nbr_start[-1] > 0


def test_int32_lists_and_their_forces_equal_the_int64_ones(sim, monkeypatch):
    narrow = build(sim, NeighbourBuilder(sim.num))
    monkeypatch.setattr(neighbourhood, "index_dtype", lambda rows: np.int64)
    wide = build(sim, NeighbourBuilder(sim.num))
    assert wide.nbr.dtype == np.int64
    np.testing.assert_array_equal(narrow.nbr_start, wide.nbr_start)
    np.testing.assert_array_equal(narrow.nbr, wide.nbr)
    P = sim.particles
    a = sim.scheme.evaluate(P, P.x, P.u, narrow)
    b = sim.scheme.evaluate(P, P.x, P.u, wide)
    assert np.any(a.acc != 0.0)
    for name in ("acc", "pressure", "number_density", "pair_state"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_a_capacity_too_small_is_retried_to_the_same_exact_lists(sim):
    roomy = build(sim, NeighbourBuilder(sim.num))
    tight_builder = NeighbourBuilder(sim.num)
    tight_builder._capacity = 16  # far fewer than the build finds
    tight = build(sim, tight_builder)
    assert tight_builder._capacity > roomy.nbr.size
    assert tight.nbr.size == tight.nbr_start[-1]
    np.testing.assert_array_equal(roomy.nbr, tight.nbr)
    np.testing.assert_array_equal(roomy.nbr_start, tight.nbr_start)


def test_index_dtype_widens_past_the_int32_range():
    assert index_dtype(np.iinfo(np.int32).max) is np.int32
    assert index_dtype(np.iinfo(np.int32).max + 1) is np.int64


def test_the_old_lists_are_released_before_the_new_ones_are_built(sim):
    seen = []
    build_lists = sim._builder.build

    def recording(*args, **kwargs):
        seen.append(sim.neighbourhood)
        return build_lists(*args, **kwargs)

    sim._builder.build = recording
    sim.rebuild_provisional(sim.particles.x)
    assert seen == [None]
    assert sim.neighbourhood is not None


def test_a_step_lets_go_of_the_fields_it_no_longer_reads(sim):
    acc = sim.current_fields().acc.copy()
    assert np.array_equal(sim.start_accelerations(), acc)
    assert sim._fields_now is None  # not held through the step's own evaluations
    sim.advance()
    assert sim.last_evaluation.pair_state is None
    assert sim.current_fields().pair_state is not None  # measures still read it


def test_the_first_kick_drift_kick_step_lets_go_of_the_start_fields():
    """Without carried accelerations the step evaluates at its start; that evaluation's pair
    state must be gone before the step's own evaluation allocates another."""
    cfg = channel()
    cfg["time"]["integrator"] = "kick_drift_kick"
    _, s = setup(MPI.COMM_SELF, cfg)
    held, later = [], []
    current, evaluate = s.current_fields, s.evaluate

    def recording_current():
        fields = current()
        held.append(weakref.ref(fields.pair_state))
        return fields

    def checking_evaluate(*args, **kwargs):
        later.append(all(ref() is None for ref in held))  # empty: the start's own evaluation
        return evaluate(*args, **kwargs)

    s.current_fields, s.evaluate = recording_current, checking_evaluate
    s.advance()
    assert len(held) == 1 and later == [True, True]
