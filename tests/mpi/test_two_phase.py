"""Two-phase flow on two ranks: interfaces crossing the slab faces give the same particles,
bit for bit, and the same two-phase measures as one rank."""

from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from dsph.analysis import two_phase
from dsph.analysis.measures import phase_sums
from dsph.config import load
from dsph.particles import FLUID
from dsph.run import setup
from tests.mpi.test_parallel import alone, assert_same_particles, gathered

ROOT = Path(__file__).resolve().parents[2]


def measures(sim, case, cfg):
    return two_phase.measures(sim.comm, phase_sums(sim, cfg["tension"]["wn"]),
                              case.sample_volume(sim), sim.num.dim)


CASES = {
    # the droplet is cut by the slab face x = 0 through its centre
    "droplet": ("droplet.toml", ["droplet.resolution=8"], 200),
    # slabs across the gap: each rank holds a plate, a film, an interface; sigma_ws puts
    # interfacial stress on the wall ghosts, which travels with the halos too
    "layered": ("layered_flow.toml", ["layered_flow.resolution=16", "tension.wn=0.01",
                                      "tension.ws=0.004"], 300),
    # slabs along x cut the plates, both contact lines' reduction (3.63) and the meniscus
    "capillary_rise": ("capillary_rise.toml", ["capillary_rise.resolution=8",
                                               "capillary_rise.gap_fill=2.0"], 150),
    # the ghosts' colours and anchors (physics/wetting.py) cross the slab faces in the halos
    "capillary_rise_ghost_colour": ("capillary_rise.toml", [
        "capillary_rise.resolution=8", "capillary_rise.gap_fill=2.0",
        "tension.wetting=\"ghost_colour\""], 150),
    # the sessile drop is cut through its axis by the slab face x = 1.75 R0, a contact line
    # on each side of it; the periodic face x = 0 joins the two halves of the box again
    "sessile": ("sessile_droplet.toml", ["sessile_droplet.resolution=8",
                                         "sessile_droplet.width=3.5"], 150),
    # the same with ghost-colour wetting: each contact line's anchors reach across the face
    "sessile_ghost_colour": ("sessile_droplet.toml", [
        "sessile_droplet.resolution=8", "sessile_droplet.width=3.5",
        "tension.wetting=\"ghost_colour\""], 150),
    # density ratio 1000, the field (4.10) moving the droplet across the slab face
    "oscillating": ("oscillating_droplet.toml", ["droplet.resolution=8", "droplet.box=3.0"],
                    150),
}


@pytest.mark.mpi(min_size=2)
@pytest.mark.parametrize("name", sorted(CASES))
def test_two_phase_two_ranks_match_one(name):
    comm = MPI.COMM_WORLD
    path, sets, steps = CASES[name]
    cfg = load(ROOT / "runs" / path, sets)
    case, sim = setup(comm, cfg)
    P = sim.particles
    fluid_phases = set(P.phase[P.kind == FLUID].tolist())
    assert comm.allreduce(len(fluid_phases), op=MPI.MIN) == 2  # both phases on each rank
    for _ in range(steps):
        sim.advance()
    many = gathered(comm, sim)
    many_m = measures(sim, case, cfg)
    many_case = case.diagnostics(sim)  # the capillary rise's heights and surface fit
    if comm.Get_rank() == 0:
        one_case, single = alone(cfg, steps)
        assert_same_particles(single, many)
        assert np.abs(single.particles.u).max() > 0  # something moved
        one_m = measures(single, one_case, cfg)
        # sums that cancel (mean velocities, balanced forces) are compared at the scale of
        # their family: the same summands in another order differ by round-off of that scale
        family = {k: k.rsplit("_", 1)[0] if k[-2:] in ("_x", "_y", "_z") else k for k in one_m}
        scale = {}
        for key, value in one_m.items():
            scale[family[key]] = max(scale.get(family[key], 0.0), abs(value))
        umax = float(np.abs(single.particles.u).max())
        scale["velocity_w"] = scale["velocity_n"] = umax
        mu = max(cfg["fluid"]["viscosity"], cfg["non_wetting"]["viscosity"])
        # P_C^va is a difference of two mean pressures of size p_0
        for key in ("pc_va", "pc_va_bulk"):
            scale[key] = max(scale[key], scale["pressure_w"], scale["pressure_n"])
        for pair in ("wn", "ws", "ns", "fs"):  # viscous force per unit length ~ mu u
            scale[f"viscous_{pair}"] = max(scale[f"viscous_{pair}"], mu * umax)
        for key, value in one_m.items():
            if np.isnan(value):
                assert np.isnan(many_m[key]), key
                continue
            assert many_m[key] == pytest.approx(value, rel=1e-10,
                                                abs=1e-10 * scale[family[key]]), key
        for key, value in one_case.diagnostics(single).items():
            assert many_case[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
