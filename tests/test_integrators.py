"""The integrator interface: the predictor-corrector is (3.64)-(3.66) to the bit, and another
integrator plugged into the Simulation drives it through the same services."""

import numpy as np
from mpi4py import MPI

from dsph.config import resolve
from dsph.integrators import Integrator, StepResult
from dsph.run import setup
from dsph.solver import Simulation


def box():
    return resolve({
        "case": {"builder": "periodic_box", "dim": 2},
        "periodic_box": {"cells": [12.0, 12.0], "dx": 0.05, "mean_velocity": [0.3, -0.2],
                         "amplitude": 0.5, "noise": 0.1, "seed": 3},
        "fluid": {"density": 1.0, "viscosity": 0.01},
        "time": {"t_end": 10.0},
    })


def test_predictor_corrector_is_3_64_to_3_66():
    _, sim = setup(MPI.COMM_SELF, box())
    for _ in range(3):
        sim.advance()
    P, dt = sim.particles, sim.num.dt
    a0 = sim.current_fields().acc
    x0, u0 = P.x.copy(), P.u.copy()
    u_pred = u0 + 0.5 * dt * a0  # (3.64)
    x_pred = x0 + 0.5 * dt * u_pred
    mid = sim.evaluate(x_pred, u_pred)  # (3.65): the accelerations at the mid-point
    u_half = u0 + 0.5 * dt * mid.acc
    x_half = x0 + 0.5 * dt * u_half
    sim.advance()
    assert np.array_equal(P.u, 2.0 * u_half - u0)  # (3.66)
    assert np.array_equal(P.x, 2.0 * x_half - x0)
    assert not np.array_equal(P.x, x0 + dt * u0)  # the test means something


class ForwardEuler(Integrator):
    """x1 = x0 + dt u0, u1 = u0 + dt a0: not a scheme to use, a second implementation."""

    def __init__(self):
        self.steps = 0

    def step(self, sim, flags):
        self.steps += 1
        P, dt = sim.particles, sim.num.dt
        now = sim.current_fields()
        x1 = P.x + dt * P.u
        u1 = P.u + dt * now.acc
        summary, scan = sim.summarise(P.x, P.x, x1, u1, now, flags)
        return StepResult(x=x1, u=u1, fields=now, summary=summary, scan=scan)


def test_another_integrator_advances_the_simulation():
    _, ref = setup(MPI.COMM_SELF, box())
    euler = ForwardEuler()
    sim = Simulation(MPI.COMM_SELF, ref.particles, ref.domain, ref.slabs, ref.num,
                     integrator=euler)
    P, dt = sim.particles, sim.num.dt
    x0, u0 = P.x.copy(), P.u.copy()
    a0 = sim.current_fields().acc.copy()
    flags = sim.advance(np.array([2.0]))
    assert euler.steps == 1 and sim.step == 1
    assert list(flags) == [2.0]  # the caller's flags reduced with the integrator's checks
    assert np.array_equal(P.x, x0 + dt * u0)
    assert np.array_equal(P.u, u0 + dt * a0)
    assert sim.last_evaluation is not None


def kdk_box(**sph):
    raw = {"case": {"builder": "periodic_box", "dim": 2},
           "periodic_box": {"cells": [12.0, 12.0], "dx": 0.05, "mean_velocity": [0.3, -0.2],
                            "amplitude": 0.5, "noise": 0.1, "seed": 3},
           "fluid": {"density": 1.0, "viscosity": 0.01},
           "time": {"t_end": 10.0, "integrator": "kick_drift_kick"}, "sph": sph}
    return resolve(raw)


def test_kick_drift_kick_is_velocity_verlet_with_one_evaluation():
    _, sim = setup(MPI.COMM_SELF, kdk_box())
    for _ in range(3):
        sim.advance()
    sim.prepare_lists()  # any re-homing (which reorders the particles) before reading them
    P, dt = sim.particles, sim.num.dt
    a0 = P.acc.copy()
    x0, u0 = P.x.copy(), P.u.copy()
    u_half = u0 + 0.5 * dt * a0
    x1 = x0 + dt * u_half
    u_pred = u0 + dt * a0
    calls = []
    evaluate = sim.evaluate
    sim.evaluate = lambda x, u: calls.append(1) or evaluate(x, u)
    sim.advance()
    new = evaluate(x1, u_pred)  # the one evaluation: new positions, predicted velocities
    assert len(calls) == 1
    assert np.array_equal(P.x, x1)
    assert np.array_equal(P.u, u_half + 0.5 * dt * new.acc)
    assert np.array_equal(P.acc, new.acc)  # carried into the next step's first kick
    assert not np.array_equal(new.acc, a0)


def test_kick_drift_kick_carries_the_transport_shift():
    _, sim = setup(MPI.COMM_SELF, kdk_box(transport_pressure=1.0))
    for _ in range(2):
        sim.advance()
    sim.prepare_lists()
    P, dt = sim.particles, sim.num.dt
    du0 = P.shift.copy()
    x1 = P.x + dt * (P.u + 0.5 * dt * P.acc) + dt * du0
    sim.advance()
    assert np.abs(du0).max() > 0.0
    assert np.array_equal(P.x, x1)
    fields = sim.evaluate(P.x, P.u)
    shift = sim.integrator.position_correction.shift(P, sim.neighbourhood, fields)
    assert not np.array_equal(P.shift, du0)
    assert np.abs(P.shift).max() > 0.0 and shift.shape == P.shift.shape


def _velocities_after(integrator, dt, steps, viscosity=1.0):
    """Velocities (by particle id) of a viscous Taylor-Green box with grid-scale noise after
    `steps` steps of dt; and the simulation."""
    raw = {"case": {"builder": "periodic_box", "dim": 2},
           "periodic_box": {"cells": [12.0, 12.0], "dx": 0.05, "amplitude": 0.5,
                            "mean_velocity": [0.3, -0.2], "noise": 0.1, "seed": 3},
           "fluid": {"density": 1.0, "viscosity": viscosity},
           "time": {"t_end": 10.0, "integrator": integrator}}
    if dt is not None:
        raw["time"]["dt"] = dt
    _, sim = setup(MPI.COMM_SELF, resolve(raw))
    for _ in range(steps):
        sim.advance()
    return sim.particles.u[np.argsort(sim.particles.id)], sim


def test_kick_drift_kick_is_second_order_with_viscous_forces():
    """At dt <= half the viscous bound (here dt = 1/2, 1/4 of it) the viscous forces take
    the predicted velocity: errors against a finer predictor-corrector run fall 4-fold when
    dt halves (2-fold with u_{n+1/2}: measured 2.0)."""
    _, ref = _velocities_after("predictor_corrector", None, 0)
    bound = ref.num.dt  # the viscous bound (3.67) binds at this viscosity
    exact, _ = _velocities_after("predictor_corrector", bound / 8, 80)  # the same t
    runs = [_velocities_after("kick_drift_kick", bound / f, 10 * f) for f in (2, 4)]
    assert all(sim.integrator.prediction == 1.0 for _, sim in runs)
    err = [np.abs(u - exact).max() for u, _ in runs]
    assert 3.3 < err[0] / err[1] < 4.7, err
    assert err[0] < 5e-3 * np.abs(exact).max()


def test_kick_drift_kick_at_the_viscous_bound_takes_the_half_step_velocity():
    """At the viscous bound the predicted velocity would be unstable (k dt < 1 / lambda):
    the viscous forces then take u_{n+1/2}, and the step is first order in them."""
    _, sim = _velocities_after("kick_drift_kick", None, 0)
    assert sim.integrator.prediction == 0.5
    for _ in range(2):
        sim.advance()
    sim.prepare_lists()
    P, dt = sim.particles, sim.num.dt
    u_half = P.u + 0.5 * dt * P.acc
    x1 = P.x + dt * u_half
    seen = []
    evaluate = sim.evaluate
    sim.evaluate = lambda x, u: seen.append((x.copy(), u.copy())) or evaluate(x, u)
    sim.advance()
    assert np.array_equal(seen[0][0], x1) and np.array_equal(seen[0][1], u_half)


def test_outputs_read_the_kick_drift_kick_evaluation_without_evaluating_again():
    """Pressures (walls' extrapolated ones included) and number densities of the step's one
    evaluation are those at the state it ended in, bit for bit."""
    from pathlib import Path

    from dsph.config import load
    root = Path(__file__).resolve().parents[1]
    cfg = load(root / "runs" / "poiseuille.toml", ["poiseuille.resolution=10",
                                                   "time.integrator=kick_drift_kick"])
    _, sim = setup(MPI.COMM_SELF, cfg)
    for _ in range(5):
        sim.advance()
    calls = []
    evaluate = sim.evaluate
    sim.evaluate = lambda x, u: calls.append(1) or evaluate(x, u)
    kept = sim.state_fields()
    assert calls == []
    fresh = evaluate(sim.particles.x, sim.particles.u)
    assert np.array_equal(kept.pressure, fresh.pressure)
    assert np.array_equal(kept.number_density, fresh.number_density)
    assert (sim.particles.kind == 1).any()
