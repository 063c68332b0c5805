"""The gathers and scatters of a force evaluation (physics/gather.py) against the numpy
construction they replaced (kept here as the reference): the cell-ordered arrays equal it, and
a whole evaluation, single- and two-phase, gives the same bits. Cases with walls (a sliding
plate: a wall velocity to extrapolate) and periodic images (halo rows on one rank)."""

import numpy as np
import pytest
from mpi4py import MPI

from dsph.config import load, resolve
from dsph.kinds import WALL
from dsph.physics import eos, single_phase
from dsph.run import setup
from dsph.schemes import PairFields

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def sliding_plate_channel():
    """Poiseuille channel, periodic along x, its upper plate sliding: fluid and wall targets,
    halo rows of periodic images, a non-zero wall velocity u_Gamma."""
    _, sim = setup(MPI.COMM_SELF, resolve({
        "case": {"builder": "poiseuille", "dim": 2},
        "poiseuille": {"resolution": 12},
        "fluid": {"density": 1.0, "viscosity": 0.01},
        "body_force": {"acceleration": [0.1, 0.0]},
        "time": {"t_end": 1.0},
    }))
    P = sim.particles
    upper = (P.kind == WALL) & (P.x[:, 1] > np.median(P.x[:, 1]))
    P.arrays["wall_u"][upper] = [0.05, 0.0]
    sim.rebuild_provisional(P.x)  # lists (and their wall material) with the sliding plate
    return sim


def droplet():
    """Two phases of different density (m, rho0, c2 differ by phase; not by a factor 2, whose
    pressures would agree to the bit whichever phase is taken), walls all round."""
    _, sim = setup(MPI.COMM_SELF, load(ROOT / "runs/droplet.toml",
                                       ["droplet.resolution=8", "non_wetting.density=700"]))
    return sim


def advanced_and_shuffled(sim):
    """Three steps on, then the owned particles' storage shuffled (walls among the fluid, no
    order shared by storage, targets and cells) and the lists rebuilt."""
    for _ in range(3):
        sim.advance()
    P = sim.particles
    P.reorder(np.random.default_rng(7).permutation(P.n))
    sim.rebuild_provisional(P.x)
    return sim


def stirred(sim):
    """Positions of the fluid displaced by up to 0.02 dx (within the list skin), so that
    number densities and pressures differ from particle to particle."""
    P = sim.particles
    x = P.x.copy()
    fluid = P.kind != WALL
    x[fluid] += 0.02 * sim.num.dx * np.random.default_rng(3).uniform(-1, 1, x[fluid].shape)
    return x


@pytest.fixture(params=["channel", "droplet"])
def sim(request):
    return advanced_and_shuffled(sliding_plate_channel() if request.param == "channel"
                                 else droplet())


def numpy_pair_fields(scheme, P, x, u, nb):
    """SinglePhase.pair_fields as it was: np.zeros, fancy indexing, per-evaluation copies."""
    num, halo = scheme.num, nb.halo
    xs, vs = (np.zeros((nb.n_rows,) + a.shape[1:]) for a in (x, u))
    xs[nb.own_pos], vs[nb.own_pos] = x, u
    halo.refresh_positions(xs, vs)
    nds, ps = np.zeros(nb.n_rows), np.zeros(nb.n_rows)
    nd_f = scheme._number_density(nb.fluid_t, nb.fluid_starts, nb.nbr, xs, num.h, num.alpha)
    nds[nb.fluid_t] = nd_f
    p_f = np.empty(nb.fluid_t.size)
    f = nb.own_fluid
    eos.pressure_from_number_density(nd_f, P.m[f], P.rho0[f], P.c2[f], num.p0, p_f)
    ps[nb.fluid_t] = p_f
    halo.refresh(nds, ps)
    w = nb.own_wall
    scheme._wall_ghosts(nb.wall_t, nb.wall_starts, nb.nbr, xs, ps, nds, vs, nb.ms,
                        P.rho0[w], P.c2[w], P.wall_u[w], num.body, num.p0, num.h, num.alpha)
    halo.refresh(ps, nds, vs)
    return PairFields(x=xs, v=vs, number_density=nds, pressure=ps)


def numpy_evaluate(scheme, P, x, u, nb):
    """(acc, pressure, number density, pair state) of SinglePhase.evaluate as it was."""
    pf = numpy_pair_fields(scheme, P, x, u, nb)
    state = single_phase.pack_pair_state(pf.x, pf.v, pf.pressure, pf.number_density,
                                         nb.mus, nb.kinds)
    acc_t = scheme._fluid_accelerations(P, nb, pf, state)
    acc = np.zeros((P.n, scheme.num.dim))
    acc[nb.own_fluid] = acc_t
    return acc, pf.pressure[nb.own_pos], pf.number_density[nb.own_pos], state


def test_cell_rows_equal_the_numpy_construction():
    sim = advanced_and_shuffled(sliding_plate_channel())
    P, nb = sim.particles, sim.neighbourhood
    assert nb.halo_rows.size > 0 and nb.wall_t.size > 0  # periodic images and walls
    x = stirred(sim)
    xs, vs = nb.to_cell_order(x, P.u)
    ref_x, ref_v = np.zeros_like(xs), np.zeros_like(vs)
    ref_x[nb.own_pos], ref_v[nb.own_pos] = x, P.u
    assert np.array_equal(xs, ref_x) and np.array_equal(vs, ref_v)
    assert np.any(P.u != 0.0)


def test_wall_material_is_gathered_in_target_order(sim):
    P, nb = sim.particles, sim.neighbourhood
    for mine, theirs in ((nb.wall_rho0, P.rho0), (nb.wall_c2, P.c2), (nb.wall_u, P.wall_u)):
        assert np.array_equal(mine, theirs[nb.own_wall])


def test_pair_fields_equal_the_numpy_construction(sim):
    P, nb, scheme = sim.particles, sim.neighbourhood, sim.scheme
    x = stirred(sim)
    mine = scheme.pair_fields(P, x, P.u, nb)
    ref = numpy_pair_fields(scheme, P, x, P.u, nb)
    for name in ("x", "v", "number_density", "pressure"):
        assert np.array_equal(getattr(mine, name), getattr(ref, name)), name
    assert np.all(mine.number_density > 0.0)
    assert np.unique(mine.pressure[nb.fluid_t]).size > nb.fluid_t.size // 2


def test_an_evaluation_equals_the_numpy_path_bit_for_bit(sim):
    P, nb, scheme = sim.particles, sim.neighbourhood, sim.scheme
    x = stirred(sim)
    fields = scheme.evaluate(P, x, P.u, nb)
    acc, pressure, number_density, state = numpy_evaluate(scheme, P, x, P.u, nb)
    assert np.any(acc[P.kind != WALL] != 0.0)
    assert np.array_equal(fields.acc, acc)
    assert np.array_equal(fields.pressure, pressure)
    assert np.array_equal(fields.number_density, number_density)
    assert np.array_equal(fields.pair_state, state)
    assert np.all(fields.acc[P.kind == WALL] == 0.0)
