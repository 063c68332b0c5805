"""The drainage case (§6.2): its keys in the terms of §6.2.2, the geometry it builds, the
pistons, and the breakthrough stop."""

import math

import numpy as np
import pytest
from mpi4py import MPI

from dsph.cases.drainage import Drainage, piston_velocity
from dsph.config import resolve
from dsph.particles import FLUID, WALL
from dsph.run import setup
from dsph.run.loop import FINAL_STOPS
from dsph.schema import ConfigError


def small(**extra):
    """A 4 x 3 mm sample with three fibres at m_N / dx = 8: 9,700 particles."""
    raw = {
        "case": {"builder": "drainage"},
        "drainage": {"sample": [4e-3, 3e-3], "throat_size": 0.4e-3, "resolution": 8.0,
                     "grains": [[1.0e-3, 0.8e-3, 1.2e-3], [2.2e-3, 2.2e-3, 1.3e-3],
                                [3.1e-3, 0.7e-3, 1.0e-3]],
                     "capillary_number": 0.1, "viscosity_ratio": 10.0, "reynolds": 1.0,
                     "n_reservoir": 0.85, "w_reservoir": 0.3},
        "fluid": {"density": 10.0},
        "non_wetting": {"density": 10.0},
        "tension": {"wn": 5e-3, "contact_angle": 30.0},
        "time": {"t_end": 0.02},
        "output": {"progress_interval": 1000.0},
    }
    for section, keys in extra.items():
        raw.setdefault(section, {}).update(keys)
        for key in [k for k, v in keys.items() if v is None]:  # None: leave the key out
            del raw[section][key]
    return resolve(raw)


def test_viscosities_and_piston_speed_give_back_ca_m_and_re():
    cfg = small(drainage={"capillary_number": 1e-3, "viscosity_ratio": 0.1, "reynolds": 0.7})
    mu_n, mu_w = cfg["non_wetting"]["viscosity"], cfg["fluid"]["viscosity"]
    u = piston_velocity({s: cfg[s] for s in ("case", "drainage", "fluid", "non_wetting",
                                             "tension")})
    assert mu_n * u / 5e-3 == pytest.approx(1e-3, rel=1e-12)  # Ca (6.1)
    assert mu_n / mu_w == pytest.approx(0.1, rel=1e-12)  # M
    assert 10.0 * u * 0.4e-3 / min(mu_n, mu_w) == pytest.approx(0.7, rel=1e-12)  # max(Re)


def test_sound_speed_holds_the_expected_pressure_drop_within_its_budget():
    """At M = 0.1 the viscous drop of w across the sample (Darcy, k_I of the square array of
    the sample's porosity and mean diameter, Sangani & Acrivos) and through the barrier sets
    the sound speed: rho c^2 pressure_density_variation equals the expected drop."""
    from dsph.analysis.references import square_cylinders_k_over_d2
    from dsph.run.build import derived_numbers

    keys = {"capillary_number": 1e-2, "viscosity_ratio": 0.1, "reynolds": 0.7}
    cfg = small(drainage=keys)
    case = Drainage(cfg)
    k = square_cylinders_k_over_d2(case.packing.porosity) * np.mean(case.packing.diameters)**2
    assert case.k_I == pytest.approx(k, rel=1e-12)
    mu_w = cfg["fluid"]["viscosity"]
    assert case.pressure_drops["sample"] == pytest.approx(mu_w * case.U_P * case.L_W / k,
                                                          rel=1e-12)
    # the entry pressure of the barrier's slits, 2 sigma cos(theta) / w_c
    assert case.pressure_drops["barrier_entry"] == pytest.approx(
        2 * 5e-3 * math.cos(math.radians(30.0)) / (8.0 * case.dx), rel=1e-9)
    drop = sum(case.pressure_drops.values())
    assert drop > 5 * 2 * 5e-3 * math.cos(math.radians(30.0)) / 0.4e-3  # >> P_C^ref
    assert derived_numbers(cfg, case)["c2"] * 10.0 * 0.05 == pytest.approx(drop, rel=1e-9)
    # a measured k_I replaces the estimate
    measured = Drainage(small(drainage={**keys, "permeability": k / 4}))
    assert measured.pressure_drops["sample"] == pytest.approx(
        4 * case.pressure_drops["sample"], rel=1e-12)


def test_a_sample_without_a_permeability_estimate_asks_for_k_i():
    with pytest.raises(ConfigError, match="permeability: no regular-array estimate at "
                                          "porosity 0.999; give the sample's k_I"):
        Drainage(small(drainage={"grains": [[2e-3, 1.5e-3, 0.1e-3]]}))


def test_a_piston_that_would_enter_the_sample_is_refused_with_the_remedy():
    with pytest.raises(ConfigError, match="raise n_reservoir to .* or lower \\[time\\] t_end"):
        Drainage(small(time={"t_end": 1.0}))


def test_a_fibre_crossing_the_sample_face_is_refused():
    with pytest.raises(ConfigError, match="grain 0 .* crosses a face of the bounded axis e1"):
        Drainage(small(drainage={"grains": [[0.2e-3, 1e-3, 1e-3]]}))


def test_grains_are_periodic_along_e2_and_bounded_along_e1():
    case = Drainage(small(drainage={"grains": [[1e-3, 0.0, 0.4e-3]], "permeability": 1e-8}))
    x = np.array([[1e-3, 0.1e-3], [1e-3, 2.9e-3], [2e-3, 1.5e-3], [-1e-3, 0.0]])
    d = case.packing.signed_distance(x)
    assert d == pytest.approx([-0.1e-3, -0.1e-3, math.hypot(1e-3, 1.5e-3) - 0.2e-3,
                               2e-3 - 0.2e-3])


def test_preset_c_is_the_sample_and_gives_m_n():
    """Microstructure C of Table 6.1: its box is the sample, its Delaunay throats m_N
    (0.41 mm in the thesis; docs/validation/drainage_microstructures.md), dx = m_N / 14."""
    cfg = small(drainage={"packing": "C", "sample": None, "grains": [], "throat_size": None,
                          "resolution": 14.0, "n_reservoir": 0.5},
                time={"t_end": 0.01})
    case = Drainage(cfg)
    assert [case.L_W, case.L_H] == pytest.approx([20e-3, 15e-3], rel=1e-3)
    assert case.m_N == pytest.approx(0.41e-3, rel=0.1)
    assert case.m_N / case.dx == pytest.approx(14.0, rel=0.01)
    assert len(case.packing.diameters) == 86
    with pytest.raises(ConfigError, match="packing and grains: give one of them"):
        Drainage(small(drainage={"packing": "C"}))


def test_the_build_places_reservoirs_barrier_channels_and_pistons():
    cfg = small()
    case, sim = setup(MPI.COMM_SELF, cfg)
    P, dx = sim.particles, case.dx
    fluid = P.kind == FLUID
    x1 = P.x[:, 0]
    # the barrier: one channel of 8 dx, centred, through the whole plate
    in_plate = fluid & (x1 > case.x_barrier) & (x1 < case.x_w_res)
    assert case.channels == (1,)
    assert np.unique(np.round(P.x[in_plate, 1] / dx - 0.5)).size == 8
    assert np.all(np.abs(P.x[in_plate, 1] - 1.5e-3) < 4 * dx)
    # n fills the reservoir and the sample's first k h, w the rest
    n = fluid & (P.phase == 1)
    assert x1[n].min() > case.x_piston_up and x1[n].max() < case.x_interface
    assert np.all(x1[fluid & (P.phase == 0)] > case.x_interface)
    # pistons: walls k h thick moving at U_P; no other wall moves
    moving = np.any(P.u != 0.0, axis=1)
    assert np.all(P.kind[moving] == WALL)
    assert np.allclose(P.u[moving], [case.U_P, 0.0], rtol=0, atol=0)
    assert np.array_equal(P.wall_u[moving], P.u[moving])
    layers = np.unique(np.round(x1[moving] / dx, 6)).size
    assert layers == 2 * case.wall_layers()
    # no fluid inside a fibre
    assert case.packing.signed_distance(P.x[fluid]).min() > 0


def test_pistons_move_at_u_p_and_keep_the_particle_count():
    cfg = small()
    case, sim = setup(MPI.COMM_SELF, cfg)
    P = sim.particles
    moving = np.flatnonzero(np.any(P.u != 0.0, axis=1))
    ids = P.id[moving].copy()
    x0 = P.x[moving, 0].copy()
    n = P.n
    for _ in range(50):
        sim.advance()
    P = sim.particles
    now = {int(i): k for k, i in enumerate(P.id)}
    x1 = P.x[[now[int(i)] for i in ids], 0]
    assert np.allclose(x1 - x0, case.U_P * sim.time, rtol=0, atol=1e-16)
    assert P.n == n
    # the fluid at the piston's face is pushed along (the pressure wave is on its way)
    face = case.pistons(sim.time)[0]
    f = (P.kind == FLUID) & (P.x[:, 0] < face + 2 * case.dx)
    assert np.mean(P.u[f, 0]) > 0.5 * case.U_P


def test_breakthrough_is_the_first_non_wetting_particle_past_the_barrier():
    cfg = small()
    case, sim = setup(MPI.COMM_SELF, cfg)
    assert case.stop_reason(case.stop_flags(sim)) is None
    P = sim.particles
    k = np.flatnonzero((P.kind == FLUID) & (P.phase == 1))[0]
    P.x[k, 0] = case.x_w_res + 0.5 * case.dx
    assert case.stop_reason(case.stop_flags(sim)) == "breakthrough"
    assert "breakthrough" in FINAL_STOPS


def test_sample_measures_at_the_start():
    """a_wn = L_H / (L_W L_H) at t = 0 (§6.3.1), within 2 %; S_w is the pore space beyond
    the interface's first k h."""
    cfg = small()
    case, sim = setup(MPI.COMM_SELF, cfg)
    row = case.row(sim)
    assert row["a_wn"] == pytest.approx(1.0 / case.L_W, rel=0.02)
    P = sim.particles
    f = (P.kind == FLUID) & (P.x[:, 0] >= 0) & (P.x[:, 0] < case.L_W)
    assert row["S_w"] == pytest.approx(np.mean(P.phase[f] == 0), rel=1e-12)
    assert row["pc_ref"] == pytest.approx(2 * math.cos(math.radians(30)) * 5e-3 / 0.4e-3)


def test_3d_build_has_square_barrier_holes_and_spheres():
    cfg = small(case={"dim": 3}, drainage={
        "sample": [2e-3, 1.6e-3, 1.6e-3], "grains": [[1e-3, 0.8e-3, 0.8e-3, 1.0e-3]],
        "n_reservoir": 1.5, "w_reservoir": 0.5, "barrier_pitch": 2.0}, time={"t_end": 0.005})
    case = Drainage(cfg)
    init = case.build(0, (-1.0, 1.0), 0)
    fluid, x = init.kind == FLUID, init.x
    dx = case.dx
    assert case.channels == (2, 2)  # 32 dx across, holes 8 dx wide at a pitch of 16 dx
    hole = fluid & (x[:, 0] > case.x_barrier) & (x[:, 0] < case.x_w_res)
    # four square holes of 8 x 8 sites, through the plate
    columns = {tuple(np.round(p / dx - 0.5).astype(int)) for p in x[hole, 1:]}
    assert len(columns) == 4 * 64
    assert np.all(case.packing.signed_distance(x[fluid]) > 0)
    assert np.any(~fluid & (case.packing.signed_distance(x) < 0))


def tiny(**extra):
    """1.6 x 1.2 mm, two fibres, m_N / dx = 6, Ca = 0.1: 1,300 particles, breakthrough after
    about 4,000 steps (a minute on one core)."""
    raw = {"drainage": {"sample": [1.6e-3, 1.2e-3], "resolution": 6.0,
                        "grains": [[0.5e-3, 0.35e-3, 0.5e-3], [1.1e-3, 0.85e-3, 0.5e-3]],
                        "n_reservoir": 1.1, "barrier_channel": 3.0, "barrier_pitch": 3.0,
                        "barrier_thickness": 4.0},
           "sph": {"background_pressure": 0.5}, "time": {"t_end": 0.012}}
    for section, keys in extra.items():
        raw.setdefault(section, {}).update(keys)
    return small(**raw)


def test_reduced_sample_c15_is_half_of_c30_with_c_s_porosity():
    from dsph.geometry.fibres import drainage_sample

    p = drainage_sample("C15")
    assert len(p.diameters) == 15 and p.box == (6e-3, 8.7e-3)
    assert p.porosity == pytest.approx(0.443, abs=1e-9)
    assert np.mean(p.diameters) == pytest.approx(1.60e-3, rel=0.1)


def test_reduced_sample_c30_keeps_c_s_mean_throat_and_porosity():
    """The reduced preset: 30 fibres, porosity 44.3 % exactly, m_N within 5 % of C's 0.41 mm
    (the widths scatter more with so few throats; dsph/geometry/fibres.py)."""
    from dsph.analysis.throats import packing_statistics
    from dsph.geometry.fibres import drainage_sample

    p = drainage_sample("C30")
    s = packing_statistics(p)
    assert len(p.diameters) == 30 and p.box == (12e-3, 8.7e-3)
    assert s.porosity == pytest.approx(0.443, abs=1e-9)
    assert s.m_N == pytest.approx(0.41e-3, rel=0.05)


def test_dispersion_width_between_the_asymptotes():
    """L_C (§6.3.3): from the last slice at the residual profile to the first still
    saturated, on constructed profiles with a known transition zone."""
    from dsph.analysis.drainage import (
        Profiles,
        dispersion_width,
        dispersion_widths,
        mean_dispersion_width,
    )

    centres = (np.arange(20) + 0.5) * 1e-3
    residual = np.full(20, 0.1)
    front = np.clip((centres - 5.5e-3) / 6e-3, 0.0, 1.0) * 0.9 + 0.1  # 0.1 up to 1 over 6 mm
    assert dispersion_width(front, residual, centres, 0.02) == pytest.approx(6e-3)
    assert math.isnan(dispersion_width(np.ones(20), residual, centres, 0.02))
    # a saturated slice trapped upstream and the last profile taken as its own residual
    # (a run stopped before breakthrough) are not asymptotes
    trapped, trapped_residual = front.copy(), residual.copy()
    trapped[1] = trapped_residual[1] = 1.0
    assert dispersion_width(trapped, trapped_residual, centres, 0.02) == pytest.approx(6e-3)
    stopped_early = np.where(centres < 9e-3, 0.1, 1.0)  # the last profile of such a run
    assert dispersion_width(front, stopped_early, centres, 0.02) == pytest.approx(6e-3)
    assert math.isnan(dispersion_width(np.full(20, 0.1), residual, centres, 0.02))
    shifted = np.clip((centres - 8.5e-3) / 6e-3, 0.0, 1.0) * 0.9 + 0.1
    profiles = Profiles(time=np.array([0.0, 1.0, 2.0]), step=np.array([0, 1, 2]),
                        centres=centres, saturation=np.array([front, shifted, residual]))
    # the window 0.3 < S_w < 0.7 keeps the two snapshots with the zone inside the sample
    assert mean_dispersion_width(profiles, np.array([0.6, 0.5, 0.1]), 0.02) == pytest.approx(
        6e-3)
    # a run stopped before breakthrough: its last profile is the residual one, and has no
    # width against itself
    unfinished = Profiles(time=profiles.time[:2], step=profiles.step[:2], centres=centres,
                          saturation=np.array([front, shifted]))
    widths = dispersion_widths(unfinished, 0.02)
    assert math.isnan(widths[-1])
    assert mean_dispersion_width(unfinished, np.array([0.6, 0.5]), 0.02) >= 0.0


def test_disconnected_composition_is_each_class_share_of_s_w_d():
    """Fig. 6.17's stacked shares: each class' saturation over S_w,D, summing to one."""
    from dsph.analysis.drainage import disconnected_composition

    totals = {"saturation_w_disconnected": 0.08, "saturation_film": 0.02,
              "saturation_cap": 0.05, "saturation_pendular": 0.01,
              "saturation_unresolved": 0.0, "saturation_spanning": 0.0}
    shares = disconnected_composition(totals)
    assert shares["S_w_D"] == 0.08
    assert (shares["share_film"], shares["share_cap"], shares["share_pendular"]) == \
        pytest.approx((0.25, 0.625, 0.125))
    assert sum(v for k, v in shares.items() if k.startswith("share_")) == pytest.approx(1.0)
    nothing = disconnected_composition({**totals, "saturation_w_disconnected": 0.0})
    assert math.isnan(nothing["share_cap"])


def test_fluid_past_a_ghost_shell_stops_the_run_with_the_remedy():
    """A fluid particle inside a grain is counted and its depth reported; past the ghost
    shell (the grain's empty interior) the next step stops the run, naming the remedy."""
    from dsph.numerics import SimulationError

    case, sim = setup(MPI.COMM_SELF, small())
    row = case.diagnostics(sim)
    assert (row["fluid_in_solid"], row["solid_depth"]) == (0.0, 0.0)
    case.on_step(sim)  # nothing to stop
    P = sim.particles
    k = np.flatnonzero(P.kind == FLUID)[0]
    centre, radius = np.array([2.2e-3, 2.2e-3]), 0.65e-3  # the second grain of small()
    P.x[k] = centre + [radius - 2.0 * case.dx, 0.0]  # 2 dx in: inside the shell, a warning
    row = case.diagnostics(sim)
    assert row["fluid_in_solid"] == 1.0
    assert row["solid_depth"] == pytest.approx(2.0, rel=1e-9)
    case.on_step(sim)
    P.x[k] = centre + [radius - case.shell - case.dx, 0.0]
    case.diagnostics(sim)
    with pytest.raises(SimulationError, match="pressure_density_variation"):
        case.on_step(sim)
