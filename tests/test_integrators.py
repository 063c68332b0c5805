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
