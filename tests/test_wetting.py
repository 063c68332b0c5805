"""Ghost-colour wetting (dsph/physics/wetting.py) on a fixed lattice: the wall ghosts continue
a straight w/n interface at Young's angle, and the fluid next to the contact line then
receives Young's balance; an interface at another angle is turned towards Young's."""

import math
from pathlib import Path

import numpy as np
import pytest

from dsph.analysis.lattice_probe import Lattice
from dsph.physics import surface_stress as ss
from dsph.physics import wetting

DX = 1e-5
W, N, S = 0, 1, 2
WALL_X = -20.0 * DX  # the wall surface, between two lattice columns; ghosts at x < WALL_X
SIDE = 90


@pytest.fixture(scope="module")
def lattice():
    return Lattice("quintic", SIDE, DX)


def phases(lat: Lattice, phi: float) -> np.ndarray:
    """Ghosts left of the wall; in the fluid a straight interface through the wall surface
    at y = 0 making the angle phi [deg] with the wall, measured in w (w below)."""
    return lat.contact_line(WALL_X, phi, S)


def ghost_colours_and_forces(lat, phi, theta, monkeypatch):
    seen = {}
    real = wetting.colours_from_anchors

    def recording(walls, xs, anchors, shepard, ramp, out):
        real(walls, xs, anchors, shepard, 0.0, out)
        seen["walls"], seen["colours"] = walls.copy(), out.copy()

    monkeypatch.setattr(wetting, "colours_from_anchors", recording)
    phase = phases(lat, phi)
    _, force = lat.ghost_colour_interfaces(phase, 1.0, math.radians(theta))
    return phase, seen["walls"], seen["colours"], force


@pytest.mark.parametrize("theta", [15.0, 30.0, 60.0, 120.0, 150.0])
def test_the_ghosts_continue_the_interface_into_the_wall_at_youngs_angle(
        lattice, theta, monkeypatch):
    phase, walls, colours, _ = ghost_colours_and_forces(lattice, theta, theta, monkeypatch)
    x = lattice.x[walls]
    t = math.radians(theta)
    continued = (x[:, 1] > -(x[:, 0] - WALL_X) * math.cos(t) / math.sin(t)).astype(float)
    near = (np.abs(x[:, 1]) < 12 * DX) & (colours >= 0)
    assert near.sum() > 60  # the whole ghost layer (4.35 dx deep) around the contact line
    # the anchors lie within a fraction of dx of the interface, so only ghosts that sit on
    # the continued line may fall on its other side
    assert np.sum(colours[near] != continued[near]) <= 2


def tangential_pull(lat, phase, force, columns=6, window=5.0):
    """Tangential (along the wall, + towards n) force on the fluid columns next to the
    wall within window k h of the contact line, per unit sigma_wn."""
    x = lat.x[lat.inner]
    sel = ((np.hypot(x[:, 0] - WALL_X, x[:, 1]) < window * lat.cut)
           & (phase[lat.inner] != S) & ((x[:, 0] - WALL_X) < columns * DX))
    return float(force[sel, 1].sum())


@pytest.mark.parametrize("theta", [15.0, 30.0, 90.0, 150.0])
def test_the_fluid_alone_receives_youngs_balance(lattice, theta, monkeypatch):
    phase, _, _, force = ghost_colours_and_forces(lattice, theta, theta, monkeypatch)
    pull = tangential_pull(lattice, phase, force)
    # the thesis' stresses leave -0.07 ... -0.11 sigma_wn on these columns at Young's angle
    # (docs/validation/contact_line_forces.md); lattice staircases give about 0.01
    assert abs(pull) < 0.03


def test_the_thesis_stresses_do_not_give_the_fluid_youngs_balance(lattice):
    """The reference the tests above improve on: (3.60)-(3.63) at 30 degrees."""
    theta = 30.0
    phase = phases(lattice, theta)
    sigma = ss.tension_matrix(2, {(W, N): 1.0, (N, S): math.cos(math.radians(theta))})
    grad_mid, force = lattice.interfaces(phase, sigma)
    row = {int(i): k for k, i in enumerate(lattice.mid)}
    grad = np.ascontiguousarray(grad_mid[[row[int(i)] for i in lattice.inner]])
    ss.reduce_at_solid(force, grad, phase[lattice.inner], S)
    assert tangential_pull(lattice, phase, force) < -0.05


@pytest.mark.parametrize("theta, phi", [(90.0, 80.0), (90.0, 100.0), (30.0, 40.0),
                                        (150.0, 140.0)])
def test_an_interface_off_youngs_angle_is_pulled_towards_it(lattice, theta, phi,
                                                            monkeypatch):
    phase, _, _, force = ghost_colours_and_forces(lattice, phi, theta, monkeypatch)
    # the kink at the wall turns the interface: the first columns are pulled one way, the
    # next ones partly back, so the whole window is summed
    pull = tangential_pull(lattice, phase, force, columns=SIDE)
    # phi > theta: the wetting phase should advance, pulling the contact line towards n (+)
    assert math.copysign(1.0, pull) == math.copysign(1.0, phi - theta)
    assert abs(pull) > 0.05


def test_youngs_angle_from_the_tensions_and_its_bounds():
    sigma = ss.tension_matrix(2, {(W, N): 2.0, (W, S): 0.5, (N, S): 1.5})
    assert wetting.young_angle(sigma, W, N, S) == pytest.approx(math.radians(60.0))
    bad = ss.tension_matrix(2, {(W, N): 1.0, (N, S): 1.5})
    with pytest.raises(ValueError, match="Young's equation"):
        wetting.young_angle(bad, W, N, S)


def test_an_anchor_spreads_only_within_the_reach_of_its_continued_band():
    """Ghosts in a row 1 apart; the first carries an anchor at its own position: sweeps pass
    it along to the ghosts closer than the reach (k h / sin theta in a run), not beyond,
    e.g. through a thin plate to the plate's other face."""
    x = np.column_stack([np.arange(8.0), np.zeros(8)])
    anchors = np.zeros((8, 5))
    anchors[0] = [0.0, 0.0, 1.0, 0.0, 1.0]
    nbr = np.array([1, 0, 2, 1, 3, 2, 4, 3, 5, 4, 6, 5, 7, 6], dtype=np.int64)
    start = np.array([0, 1, 3, 5, 7, 9, 11, 13, 14], dtype=np.int64)
    walls = np.arange(8)
    out = anchors.copy()
    for _ in range(8):
        wetting.spread_anchors(walls, start, nbr, x, anchors, 3.5, out)
        anchors, out = out, anchors
    assert anchors[:4, 4].tolist() == [1.0, 2.0, 2.0, 2.0]
    assert anchors[4:, 4].tolist() == [0.0] * 4


def sessile_angle(theta: float, drop: str, ws: float) -> float:
    """Circle-fit angle (through w) of a 2D sessile drop, R0/dx = 12, ghost-colour wetting,
    after 0.12 s from the half-disc (4,000 steps, 2,400 particles)."""
    from mpi4py import MPI

    from dsph.analysis.contact_angle import measure
    from dsph.config import load
    from dsph.particles import FLUID
    from dsph.run import setup

    root = Path(__file__).resolve().parents[1]
    cfg = load(root / "runs/sessile_droplet.toml", [
        "sessile_droplet.resolution=12", "sessile_droplet.width=5.0",
        "sessile_droplet.height=2.5", f"sessile_droplet.drop={drop}",
        f"tension.contact_angle={theta!r}", f"tension.ws={ws!r}",
        "tension.wetting=ghost_colour", "time.t_end=0.12"])
    case, sim = setup(MPI.COMM_SELF, cfg)
    steps = int(round(cfg["time"]["t_end"] / sim.num.dt))
    for _ in range(steps):
        sim.advance()
    P = sim.particles
    lengths = [sim.domain.length[0], None]
    found = measure(P.x, P.u, P.phase, P.kind, 0.0, sim.num.dx, sim.num.cutoff,
                    1 if drop == "n" else 0, lengths=lengths)
    assert np.any(P.kind == FLUID)
    return found.theta_circle


def test_a_sessile_drop_settles_near_youngs_angle_and_mirrors_between_the_phases():
    """60 degrees (an n drop, 120 inside) at R0/dx = 12: +4.6 degrees at t = 0.12 s (the
    thesis' stresses: +6.3; at R0/dx = 20 and 0.4 s: +1.1 and +2.75); a w drop at 120 degrees
    (the same drop with the phases swapped) shows the supplement to round-off."""
    n_drop = sessile_angle(60.0, "n", 0.0)
    assert abs(n_drop - 60.0) < 5.5
    w_drop = sessile_angle(120.0, "w", 0.005)
    assert w_drop == pytest.approx(180.0 - n_drop, abs=1e-6)
