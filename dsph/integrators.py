"""Time integrators: one step of the owned particles from the accelerations of the scheme.

An integrator gets the simulation's services (`StepServices`: the fields at the current state,
an evaluation with the current lists, the step's one reduction, provisional lists) and returns
the new state with the summary of its checks; `Simulation.advance` then stops on a failed check
or commits the state. Two integrators (`[time] integrator`):

- `PredictorCorrector`, the thesis' scheme (3.64)-(3.66): two force evaluations per step;
- `KickDriftKick`, velocity Verlet as Adami et al. (2013, J. Comput. Phys. 241) and PySPH step
  it: one force evaluation per step, at the new positions, whose accelerations (and transport
  shift) are carried as particle fields into the next step's first kick.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from dsph.neighbourhood import Neighbourhood
from dsph.numerics import Numerics
from dsph.particles import Particles
from dsph.schemes import Fields, NoCorrection, TransportVelocity, make_position_correction
from dsph.step_summary import Scan, StepSummary


class StepServices(Protocol):
    """What an integrator may ask of the simulation during a step."""

    particles: Particles
    num: Numerics
    neighbourhood: Neighbourhood | None

    def prepare_lists(self) -> None:
        """Make the lists valid for this step (rebuilding, and re-homing the owned particles
        first, if they might not last to the step's evaluation point); comes before any use
        of the particle arrays. Releases fields cached at the current state."""

    def current_fields(self) -> Fields:
        """Fields at the current state; may rebuild the lists (and re-home the owned
        particles) first, so it comes before any use of the particle arrays."""

    def start_accelerations(self) -> np.ndarray:
        """current_fields().acc for a step that reads nothing else of those fields: the
        simulation lets go of them before the step's own evaluations."""

    def evaluate(self, x: np.ndarray, u: np.ndarray) -> Fields:
        """Force evaluation at owned positions x and velocities u with the current lists."""

    def summarise(self, x0: np.ndarray, x_mid: np.ndarray, x1: np.ndarray, u1: np.ndarray,
                  fields: Fields, flags: np.ndarray) -> tuple[StepSummary, Scan]:
        """The checks of the step x0 -> x1 (x_mid: where `fields` were evaluated) and the
        caller's flags, reduced over ranks in the step's one collective."""

    def rebuild_provisional(self, x: np.ndarray) -> None:
        """Lists built at positions x without re-homing (owned arrays cannot change
        mid-step); the next step starts with a proper rebuild. Every rank must call it
        together (decide from a reduced summary)."""


@dataclass
class StepResult:
    """The state after one step and what its checks found."""

    x: np.ndarray
    u: np.ndarray
    fields: Fields  # of the step's last force evaluation (kept for a failure snapshot)
    summary: StepSummary
    scan: Scan
    carry: dict[str, np.ndarray] = field(default_factory=dict)  # particle fields to commit


class Integrator(ABC):
    """One time step dt of the owned particles."""

    # where in the step the forces are evaluated, in units of dt: the lists must reach there
    lookahead: float = 0.5
    # the step's last evaluation is at the state it ends in (positions, so pressures and
    # number densities), which outputs can then read without evaluating again
    evaluates_at_end: bool = False

    def state(self) -> dict[str, int]:
        """What a checkpoint must keep besides the particle fields."""
        return {}

    def describe(self) -> str:
        """One line for the log."""
        return type(self).__name__

    def restore(self, state: dict[str, int]) -> None:
        """After a restart, from `state()` of the checkpoint (empty for older ones)."""
        return None

    @abstractmethod
    def step(self, sim: StepServices, flags: np.ndarray) -> StepResult:
        """Advance from the current state; flags: the caller's per-rank numbers, to be
        reduced with the step's checks (sim.summarise, once per accepted step)."""


class PredictorCorrector(Integrator):
    """(3.64)-(3.66): half a step with the accelerations at the start, the accelerations at
    that mid-point, then the full step from them. Positions may be corrected by the
    transport velocity (`position_correction`)."""

    def describe(self) -> str:
        return "predictor-corrector (3.64)-(3.66), two force evaluations per step"

    def __init__(self, position_correction: NoCorrection | TransportVelocity) -> None:
        self.position_correction = position_correction

    def step(self, sim: StepServices, flags: np.ndarray) -> StepResult:
        P, dt = sim.particles, sim.num.dt
        a0 = sim.start_accelerations()  # first: a rebuild may wrap, migrate or reorder
        x0, u0 = P.x, P.u
        u_pred = u0 + 0.5 * dt * a0
        x_pred = x0 + 0.5 * dt * u_pred
        mid = sim.evaluate(x_pred, u_pred)
        while True:
            u_half = u0 + 0.5 * dt * mid.acc
            x_half = x0 + 0.5 * dt * u_half
            u1 = 2.0 * u_half - u0
            x1 = 2.0 * x_half - x0
            self.position_correction.correct_positions(x1, P, sim.neighbourhood, mid)
            summary, scan = sim.summarise(x0, x_pred, x1, u1, mid, flags)
            if not summary.mid_stale:
                return StepResult(x=x1, u=u1, fields=mid, summary=summary, scan=scan)
            # some particle outran the lists by the mid-point: redo the half step with lists
            # built there (a global decision, so every rank redoes it)
            sim.rebuild_provisional(x_pred)
            mid = sim.evaluate(x_pred, u_pred)


class KickDriftKick(Integrator):
    """Velocity Verlet, one force evaluation per step (Adami et al. 2013, J. Comput. Phys.
    241, eqs. (13)-(15); PySPH's kick-drift-kick), with the velocity-dependent forces at a
    predicted velocity u~ (the modified velocity Verlet of Groot & Warren 1997, J. Chem.
    Phys. 107, with its lambda):

        u_{n+1/2} = u_n + dt/2 a_n,
        x_{n+1}   = x_n + dt (u_{n+1/2} + du_n),
        a_{n+1}   = a(x_{n+1}, u~ = u_n + lambda dt a_n),
        u_{n+1}   = u_{n+1/2} + dt/2 a_{n+1},

    du_n the transport-velocity shift (zero without the correction). lambda = 1 makes the
    scheme second order in the viscous forces; lambda = 1/2 (u~ = u_{n+1/2}, the plain
    kick-drift-kick) first order in them. On viscous decay at rate k, the step is stable for
    k dt < 1 / lambda, so lambda = 1 needs dt at most half the viscous bound of (3.67) (walls
    and viscosity contrasts bring k dt above 1 at the bound: the layered flow of §4.5 blows
    up); `predicted` chooses lambda = 1 where dt allows it, 1/2 elsewhere.

    a_n and du_n are the particle fields `acc` and `shift`, so they move with their particles
    between ranks and a checkpoint keeps them (a restart continues bit for bit). Without them
    (the first step, a checkpoint of the other integrator) they are evaluated at the current
    state."""

    lookahead = 1.0
    evaluates_at_end = True

    def __init__(self, position_correction: NoCorrection | TransportVelocity,
                 predicted: bool = True) -> None:
        self.position_correction = position_correction
        self.prediction = 1.0 if predicted else 0.5  # lambda
        self.carried = False  # acc and shift hold the last evaluation's values

    def state(self) -> dict[str, int]:
        return {"carried": int(self.carried)}

    def describe(self) -> str:
        if self.prediction == 1.0:
            return ("kick-drift-kick, one force evaluation per step; viscous forces at the "
                    "predicted u_n + dt a_n (second order)")
        return ("kick-drift-kick, one force evaluation per step; viscous forces at u_{n+1/2} "
                "(first order in them: dt is above half the viscous bound of (3.67), where "
                "the predicted velocity would be unstable)")

    def restore(self, state: dict[str, int]) -> None:
        self.carried = bool(state.get("carried", 0))

    def step(self, sim: StepServices, flags: np.ndarray) -> StepResult:
        P, dt = sim.particles, sim.num.dt
        if self.carried:
            sim.prepare_lists()  # first: a rebuild may wrap, migrate or reorder
            a0 = P.acc
            du0 = None if isinstance(self.position_correction, NoCorrection) else P.shift
        else:
            now = sim.current_fields()
            a0, du0 = now.acc, self._shift(P, sim, now)
            del now  # its pair state would be held through the step's evaluation
            sim.prepare_lists()  # lets go of the cached fields
        x0, u0 = P.x, P.u
        u_half = u0 + 0.5 * dt * a0
        x1 = x0 + dt * u_half
        if du0 is not None:
            x1 += dt * du0
        u_pred = u0 + (self.prediction * dt) * a0
        while True:
            new = sim.evaluate(x1, u_pred)
            u1 = u_half + 0.5 * dt * new.acc
            summary, scan = sim.summarise(x0, x1, x1, u1, new, flags)
            if not summary.mid_stale:
                break
            # some particle outran the lists by the step's end: evaluate again with lists
            # built there (a global decision, so every rank does it)
            sim.rebuild_provisional(x1)
        carry = {"acc": new.acc}
        du1 = self._shift(P, sim, new)
        if du1 is not None:
            carry["shift"] = du1
        self.carried = True
        return StepResult(x=x1, u=u1, fields=new, summary=summary, scan=scan, carry=carry)

    def _shift(self, P: Particles, sim: StepServices, fields: Fields) -> np.ndarray | None:
        if isinstance(self.position_correction, NoCorrection):
            return None
        return self.position_correction.shift(P, sim.neighbourhood, fields)


INTEGRATORS = {"predictor_corrector": PredictorCorrector, "kick_drift_kick": KickDriftKick}


def make_integrator(name: str, num: Numerics, dt_viscous: float = math.inf) -> Integrator:
    """The integrator named by [time] integrator, with the run's position correction;
    dt_viscous: the viscous bound of (3.67), which decides the kick-drift-kick's lambda."""
    correction = make_position_correction(num)
    if name == "predictor_corrector":
        return PredictorCorrector(correction)
    if name == "kick_drift_kick":
        return KickDriftKick(correction, predicted=num.dt <= 0.5 * dt_viscous)
    raise ValueError(f"unknown integrator {name!r}; choose one of "
                     f"{', '.join(sorted(INTEGRATORS))}")
