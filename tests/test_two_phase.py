"""Two-phase flow (§2.4.6, §3.5.3-3.5.4, chapter 4): case keys, and the validation cases at low
resolution against their closed forms."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from dsph.cases import make_case
from dsph.cases.droplet import fit_period, rayleigh_velocity
from dsph.cases.layered_flow import yiotis
from dsph.config import ConfigError, load, resolve, tomllib
from dsph.physics import eos
from dsph.run import RunLimits, run

ROOT = Path(__file__).resolve().parents[1]
TWO = ["non_wetting.density=1000", "non_wetting.viscosity=1e-3"]


def one_fluid_layered_flow(sets: list[str]):
    """runs/layered_flow.toml (a two-phase builder) without its second fluid, plus `sets`."""
    raw = tomllib.loads((ROOT / "runs/layered_flow.toml").read_text())
    single = {k: v for k, v in raw.items() if k not in ("non_wetting", "tension")}
    return resolve(single, overrides=sets)


def test_contact_angle_sets_sigma_ns_by_young():
    cfg = one_fluid_layered_flow(TWO + ["tension.wn=0.02", "tension.ws=0.001",
                                        "tension.contact_angle=30"])
    assert cfg["tension"]["ns"] == pytest.approx(0.001 + 0.02 * math.cos(math.radians(30)),
                                                 rel=1e-14)
    # the resolved case (as written to OUT/case.toml) resolves again to the same tensions
    again = resolve(tomllib.loads(cfg.to_toml()))
    assert again["tension"] == cfg["tension"]


@pytest.mark.parametrize("sets, message", [
    (["non_wetting.density=1000"], r"\[non_wetting\] viscosity: a non-wetting phase needs "
                                   r"both density and viscosity"),
    (["tension.wn=0.01"], r"\[tension\] wn: interfacial tensions need a second fluid"),
    (TWO + ["tension.wn=0.01", "tension.contact_angle=120"],
     r"contact_angle: 120 degrees with ws = 0 N/m needs a negative sigma_ns .* raise ws to "
     r"at least 0.005"),
    (TWO + ["tension.wn=0.01", "tension.contact_angle=30", "tension.ns=0.5"],
     r"give either ns or contact_angle, not both"),
    (TWO + ["tension.contact_angle=200"], r"must lie in \[0, 180\] degrees"),
])
def test_bad_two_phase_keys_are_refused_with_the_fix(sets, message):
    with pytest.raises(ConfigError, match=message):
        one_fluid_layered_flow(sets)


def test_droplet_needs_two_fluids_and_room_in_the_box():
    raw = tomllib.loads((ROOT / "runs/droplet.toml").read_text())
    single = {k: v for k, v in raw.items() if k not in ("non_wetting", "tension")}
    with pytest.raises(ConfigError, match="the droplet builder needs two fluids"):
        make_case(resolve(single))
    with pytest.raises(ConfigError, match=r"\[droplet\] box: 1.5 R does not hold the droplet"):
        make_case(load(ROOT / "runs/droplet.toml", ["droplet.box=1.5"]))


def test_capillary_and_viscous_time_step_bounds():
    # (3.67) capillary term: sqrt(h^3 min rho / (32 pi sigma))
    dt = eos.stable_time_step(1e-3, 1e-9, 1.0, 1e-12, 0.0, tension=0.5, min_density=2.0)
    assert dt == pytest.approx(math.sqrt(1e-9 * 2.0 / (32 * math.pi * 0.5)), rel=1e-14)
    # viscous: the light, low-viscosity phase of the oscillating droplet diffuses fastest
    # (mu_w / rho_w = 0.1 m^2/s against mu_n / rho_n = 0.01), its cross-phase harmonic mean
    # 2 mu_w mu_n / (mu_w + mu_n) / rho_w = 0.198 more so
    rho, mu = eos.viscous_limit_pair([(0.001, 1e-4), (1.0, 1e-2)])
    assert mu / rho == pytest.approx(2 * 1e-4 * 1e-2 / (1e-4 + 1e-2) / 0.001, rel=1e-14)
    # single phase: exactly (3.67)
    assert eos.viscous_limit_pair([(1000.0, 1e-3)]) == (1000.0, 1e-3)


# measured at 2L/dx = 20 (p_0 = 0.01 max c^2 rho_0, the case file): M = 10 (mu 1e-3 / 1e-2
# Pa s): k_r,n -0.23 %, k_r,w +1.45 %; M = 0.1 (1e-2 / 1e-3): +1.36 %, +2.06 %; M = 0.01
# (1e-1 / 1e-3): +0.78 %, +2.45 %. The thesis: within 7 % at 2L/dx = 45 for 0.2 <= S_n <= 0.8.
# M = 0.01 reaches a steady state only with the case file's small p_0: with the thesis' 0.1
# the rows of the low-viscosity core rub on each other as they slide and k_r,n swings by
# +-20 % (see runs/layered_flow.toml).
@pytest.mark.parametrize("mu_w, mu_n", [(1e-3, 1e-2), (1e-2, 1e-3), (1e-1, 1e-3)])
def test_layered_flow_relative_permeabilities_match_yiotis(tmp_path, mu_w, mu_n):
    cfg = load(ROOT / "runs/layered_flow.toml", [f"fluid.viscosity={mu_w}",
                                                  f"non_wetting.viscosity={mu_n}",
                                                  "layered_flow.resolution=20"])
    summary = run(MPI.COMM_SELF, cfg, tmp_path, RunLimits(20.0, None))
    assert summary["stopped_by"] == "steady"
    s_n = summary["saturation_n"]
    assert s_n == pytest.approx(0.5)
    kn, kw = yiotis(s_n, mu_n / mu_w)
    assert summary["kr_n"] == pytest.approx(kn, rel=0.03)
    assert summary["kr_w"] == pytest.approx(kw, rel=0.03)
    assert summary["profile_rms_error"] < 0.02


def test_square_droplet_relaxes_to_the_young_laplace_pressure(tmp_path):
    """§4.4 at R/dx = 8 (Wendland, p_0 = 0.5 max c^2 rho_0): the square relaxes to the disc of
    its volume; measured at t = 0.2 s: P_C^sa +0.03 %, P_C^va -15.5 % (the diffuse interface,
    k h = 3.4 dx wide, holds a large share of the particles at this resolution; the thesis'
    Fig. 4.9 shows P_C^va errors falling linearly with R/dx), mu max|u| / sigma 8e-6; over
    the bulk particles only (§4.4's remedy) P_C^va -2.2 % at t = 0.15 s."""
    cfg = load(ROOT / "runs/droplet.toml", ["droplet.resolution=8"])
    summary = run(MPI.COMM_SELF, cfg, tmp_path, RunLimits(0.15, None))
    assert summary["pc_exact"] == pytest.approx(0.01 / summary["radius"], rel=1e-12)
    assert abs(summary["pc_sa_error"]) < 0.02
    assert abs(summary["pc_va_error"]) < 0.2
    assert abs(summary["pc_va_bulk_error"]) < 0.05
    rows = list(csv.DictReader(open(tmp_path / "diagnostics.csv")))
    last = rows[-1]
    assert float(last["area_wn"]) == pytest.approx(2 * math.pi * summary["radius"], rel=0.02)
    box = 4 * cfg["droplet"]["radius"]  # [droplet] box = 4 R
    assert float(last["saturation_n"]) == pytest.approx(
        math.pi * summary["radius"] ** 2 / box**2, rel=1e-12)
    # the square's corners set the fluid moving; at equilibrium only spurious currents remain
    peak = max(float(r["kinetic_energy"]) for r in rows)
    assert float(last["kinetic_energy"]) < 0.01 * peak
    assert summary["capillary_number_spurious"] < 1e-3


def test_capillary_rise_geometry_and_reference_height():
    cfg = load(ROOT / "runs/capillary_rise.toml", ["capillary_rise.resolution=8"])
    case = make_case(cfg)
    init = case.build(0, (-1.0, 1.0), 0)
    lo, hi = case.gap_x()
    assert hi - lo == pytest.approx(cfg["capillary_rise"]["gap"], rel=1e-12)
    x, y = init.x[:, 0], init.x[:, 1]
    fluid = init.kind == 0
    above_plate_ends = y > case.plate_rows * case.dx
    in_gap = fluid & (x > lo) & (x < hi) & above_plate_ends
    # one row of the gap holds D / dx fluid particles, and the plates beside it are walls
    row = np.abs(y - y[in_gap].min()) < 1e-12 * case.D
    assert np.sum(in_gap & row) == 8
    plate = (init.kind == 1) & (y > 0) & (y < case.rows * case.dx)
    assert np.all((x[plate] < lo) | (x[plate] > hi))
    assert np.sum(plate & row) == 2 * case.thick  # both plates, 2 k h thick each
    # below the plates' lower ends the fluid passes under them, above their tops over them
    assert np.all(fluid[(y > 0) & (y < case.plate_rows * case.dx)])
    assert np.all(fluid[(y > case.top_rows * case.dx) & (y < case.rows * case.dx)])
    assert np.all(~fluid[(x > lo - case.thick * case.dx) & (x < lo) & (y > case.plate_rows
                                                                          * case.dx)
                         & (y < case.top_rows * case.dx)])
    # the reservoir is the wetting phase, the rest the non-wetting one
    res = case.res_rows * case.dx
    assert np.all(init.phase[fluid & (y < res)] == 0) and np.all(init.phase[fluid & (y > res)]
                                                                  == 1)
    # contact angle 30 degrees from the tensions (Young), H_min^eq from Jurin's height
    assert case.theta == pytest.approx(30.0, rel=1e-12)
    jurin = 2 * 0.01 * math.cos(math.radians(30)) / ((100 - 10) * 0.5 * 0.01)
    radius = 0.01 / (2 * math.cos(math.radians(30)))
    assert case.exact() == pytest.approx(jurin - 0.5 * (radius - math.sqrt(radius**2
                                                                            - 0.01**2 / 4)))


def test_capillary_rise_can_start_with_a_column_in_the_gap():
    """gap_fill = 3 D: the wetting phase fills the gap 3 D above the reservoir, and only the
    gap; the rest of the set-up is unchanged."""
    cfg = load(ROOT / "runs/capillary_rise.toml", ["capillary_rise.resolution=8",
                                                    "capillary_rise.gap_fill=3.0"])
    case = make_case(cfg)
    init = case.build(0, (-1.0, 1.0), 0)
    lo, hi = case.gap_x()
    x, y = init.x[:, 0], init.x[:, 1]
    fluid = init.kind == 0
    in_gap = (x > lo) & (x < hi)
    top = (case.res_rows + 3 * 8) * case.dx
    res = case.res_rows * case.dx
    assert np.all(init.phase[fluid & in_gap & (y < top)] == 0)
    assert np.all(init.phase[fluid & in_gap & (y > top)] == 1)
    assert np.all(init.phase[fluid & ~in_gap & (y > res)] == 1)
    assert np.sum(fluid & in_gap & (y > res) & (y < top)) == 3 * 8 * 8


@pytest.mark.parametrize("sets, message", [
    (["body_force.acceleration=[0.0, 0.5]"], r"needs gravity along -y"),
    (["capillary_rise.reservoir=0.5"], r"need 0 < plate_bottom < reservoir < height"),
    (["capillary_rise.width=1.0"], r"the box must hold the gap and both plates"),
    (["capillary_rise.gap_fill=6.5"], r"the column in the gap would reach the plates' tops"),
    (["capillary_rise.plate_top=8.9"], r"need reservoir < plate_top <= height - 0.125 \(k h"),
    (["capillary_rise.plate_top=6.0", "tension.contact_angle=15.0"],
     r"equilibrium gap meniscus .* would stand above the plates' tops"),
    (["fluid.density=5.0"], r"the wetting reservoir must be the heavier phase"),
])
def test_capillary_rise_refuses_impossible_set_ups(sets, message):
    with pytest.raises(ConfigError, match=message):
        make_case(load(ROOT / "runs/capillary_rise.toml", sets))


def test_rayleigh_field_is_divergence_free():
    """(4.10) is the divergence-free field §4.7 starts the droplet with: central differences
    of its divergence vanish to 1e-8 of its velocity gradients."""
    x = np.random.default_rng(0).uniform(-0.3, 0.3, (500, 2))
    step = 1e-6
    grads = []
    for a in range(2):
        e = np.zeros(2)
        e[a] = step
        grads.append((rayleigh_velocity(x + e, 10.0, 0.05)[:, a]
                      - rayleigh_velocity(x - e, 10.0, 0.05)[:, a]) / (2 * step))
    assert np.abs(grads[0] + grads[1]).max() < 1e-8 * np.abs(grads[0]).max()


def test_period_fit_recovers_a_damped_oscillation():
    """The period of (4.11) is read off the quarter's centre of mass by fitting a damped sine;
    over 1.5 periods with noise of 2 % of the amplitude and a guess 20 % off, the fit returns
    the true period within 0.5 % and a standard error that covers the miss."""
    rng = np.random.default_rng(1)
    tau = 0.3259
    t = np.linspace(0.0, 1.5 * tau, 240)
    y = 0.08 + 0.004 * np.exp(-1.5 * t) * np.sin(2 * np.pi * t / tau + 0.7)
    y += rng.normal(0.0, 8e-5, t.size)
    period, err = fit_period(t, y, 1.2 * tau)
    assert period == pytest.approx(tau, rel=0.005)
    assert 0 < err < 0.005 * tau
    assert abs(period - tau) < 4 * err


def test_single_plate_meniscus_solves_young_laplace_with_the_contact_angle():
    """plate_meniscus: sigma kappa = (rho_w - rho_n) g y along the profile (curvature
    y'' / (1 + y'^2)^(3/2) = y / l_c^2), the interface meets the plate at theta, and the
    surface is flat far away."""
    from dsph.cases.capillary_rise import plate_meniscus

    length = 1.5e-2
    d = np.linspace(0.0, 6 * length, 6001)
    for theta in (15.0, 30.0, 60.0):
        y = plate_meniscus(d, theta, length)
        s = np.diff(y) / np.diff(d)
        assert math.degrees(math.atan(-1 / s[0])) == pytest.approx(theta, abs=0.3)
        yp = np.gradient(y, d)
        ypp = np.gradient(yp, d)
        kappa = ypp / (1 + yp**2) ** 1.5
        inner = slice(50, -50)
        assert np.allclose(kappa[inner], y[inner] / length**2, rtol=2e-3,
                           atol=1e-3 * y[0] / length**2)
        assert y[-1] < 0.01 * y[0] and np.all(np.diff(y) < 0)


def test_capillary_rise_can_start_with_static_outer_menisci():
    """outer_menisci = true: outside the plates the wetting phase reaches up to the reservoir
    level plus the single-plate menisci of both outer faces (superposed); the gap is
    unchanged."""
    from dsph.cases.capillary_rise import capillary_length, plate_meniscus

    cfg = load(ROOT / "runs/capillary_rise.toml", ["capillary_rise.resolution=8",
                                                    "capillary_rise.outer_menisci=true"])
    case = make_case(cfg)
    init = case.build(0, (-1.0, 1.0), 0)
    lo, hi = case.gap_x()
    t = case.thick * case.dx
    x, y = init.x[:, 0], init.x[:, 1]
    fluid = init.kind == 0
    res = case.res_rows * case.dx
    length = capillary_length(0.01, 100.0, 10.0, 0.5)
    right = fluid & (x > hi + t) & (x < hi + t + 2 * case.D)  # near the right outer face
    outer = case.cols * case.dx - (hi - lo + 2 * t)  # from there to the left outer face
    d = x[right] - hi - t
    rise = plate_meniscus(d, 30.0, length) + plate_meniscus(outer - d, 30.0, length)
    assert np.all(init.phase[right][y[right] < res + rise] == 0)
    assert np.all(init.phase[right][y[right] > res + rise] == 1)
    assert rise.max() > 0.9 * length  # at the face: l_c sqrt(2 (1 - sin 30)) = l_c
    assert plate_meniscus(np.zeros(1), 30.0, length)[0] == pytest.approx(length, rel=1e-12)
    in_gap = fluid & (x > lo) & (x < hi)
    assert np.all(init.phase[in_gap & (y > res)] == 1)


@pytest.mark.parametrize("theta, menisci", [(30.0, True), (60.0, True), (30.0, False)])
def test_outer_surface_fit_finds_the_flat_level_and_the_contact_angle(theta, menisci):
    """Built on a reservoir 2.5 D deep with the static outer menisci of theta (or flat), the
    fit of the reservoir surface gives H_0 = 25 mm to dx / 4 and theta_outer to 1.5 degrees
    (flat: the fit's smallest menisci, theta_outer near 90); the far region's mean level
    stands above 25 mm by the menisci's tails."""
    from types import SimpleNamespace

    from mpi4py import MPI

    cfg = load(ROOT / "runs/capillary_rise.toml", [
        "capillary_rise.resolution=20", f"tension.contact_angle={theta}",
        f"capillary_rise.outer_menisci={'true' if menisci else 'false'}"])
    case = make_case(cfg)
    init = case.build(0, (-1.0, 1.0), 0)
    particles = SimpleNamespace(kind=init.kind, x=init.x, phase=init.phase)
    h = case.heights(SimpleNamespace(particles=particles, comm=MPI.COMM_SELF))
    assert h["free_level"] == pytest.approx(0.025, abs=case.dx / 4)
    if menisci:
        assert h["outer_contact_angle"] == pytest.approx(theta, abs=1.5)
        assert h["reservoir_level"] > 0.025 + case.dx  # the tails
    else:
        assert h["outer_contact_angle"] > 85.0
        assert h["reservoir_level"] == pytest.approx(0.025, abs=1e-12)


def test_late_means_average_the_last_quarter_of_the_run():
    from dsph.cases.capillary_rise import late_means

    rows = [{"time": 0.1 * k, "h": float(k)} for k in range(11)]  # t = 0 ... 1 s
    got = late_means(rows, ("h",))
    assert got["h_late_mean"] == pytest.approx(np.mean([8.0, 9.0, 10.0]))
    assert got["h_late_std"] == pytest.approx(np.std([8.0, 9.0, 10.0]))



def test_difference_form_leaves_the_bulk_of_a_shaken_droplet_without_interfacial_force():
    """[tension] colour_gradient = "difference" through the solver: on a droplet whose
    particles are shaken by up to 0.1 dx, fluid particles with no particle of the other fluid
    within 2 k h feel exactly no interfacial force (3.62); with (3.60) as printed the
    non-wetting ones do (the gradient of a constant, S0, gives them a stress)."""
    from scipy.spatial import cKDTree

    from dsph.analysis import measures
    from dsph.particles import FLUID
    from dsph.run import setup

    def interfacial_force(sets):
        cfg = load(ROOT / "runs/droplet.toml", ["droplet.resolution=12", "droplet.shape=circle",
                                                 *sets])
        _, sim = setup(MPI.COMM_SELF, cfg)
        P = sim.particles
        fluid = P.kind == FLUID
        shake = np.random.default_rng(7).uniform(-0.1, 0.1, P.x.shape) * sim.num.dx
        P.arrays["x"] = np.where(fluid[:, None], P.x + shake, P.x)
        force = measures.phase_sums(sim, cfg["tension"]["wn"])["force_wn"]  # owned fluid
        x, phase = P.x[fluid], P.phase[fluid]
        far = np.zeros(len(x), dtype=bool)
        for p in (0, 1):
            d, _ = cKDTree(x[phase != p]).query(x[phase == p])
            far[np.flatnonzero(phase == p)[d > 2 * sim.num.cutoff]] = True
        return force, far, phase

    difference, far, phase = interfacial_force(["tension.colour_gradient=difference"])
    printed, _, _ = interfacial_force([])
    bulk_n = far & (phase == 1)
    assert bulk_n.sum() > 10 and (far & (phase == 0)).sum() > 10
    scale = np.abs(printed).max()
    assert scale > 0
    assert np.abs(difference[far]).max() == 0.0
    assert np.abs(printed[bulk_n]).max() > 1e-4 * scale


@pytest.mark.parametrize(("scheme", "p0", "warned"), [("transport", 0.0, True),
                                                      ("transport", 0.5, False),
                                                      ("thesis", 0.5, False)])
def test_two_phase_runs_without_a_background_pressure_are_warned_about_their_interfaces(
        caplog, scheme, p0, warned):
    # measured (docs/two_phase.md): the R/dx = 8 droplet's spurious currents are 0.044 m/s
    # with the transport scheme and no p_0, 7e-4 m/s with p_0 = 0.5 (and p_b = 1), as the
    # thesis' scheme with p_0 = 0.5
    from dsph.run.build import setup, warn_tensile

    sets = ["droplet.resolution=8", f'sph.scheme="{scheme}"', f"sph.background_pressure={p0}"]
    cfg = load(ROOT / "runs/droplet.toml", sets)
    case, sim = setup(MPI.COMM_SELF, cfg)
    with caplog.at_level("WARNING"):
        warn_tensile(cfg, sim.num, case)
    assert ("below 4 sigma" in caplog.text) == warned
    assert ("transport_pressure = 1" in caplog.text) == warned
