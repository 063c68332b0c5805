"""Time integrators: one step of the owned particles from the accelerations of the scheme.

An integrator gets the simulation's services (`StepServices`: the fields at the current state,
an evaluation with the current lists, the step's one reduction, provisional lists) and returns
the new state with the summary of its checks; `Simulation.advance` then stops on a failed check
or commits the state. `PredictorCorrector` is the thesis' scheme (3.64)-(3.66).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dsph.neighbourhood import Neighbourhood
from dsph.numerics import Numerics
from dsph.particles import Particles
from dsph.schemes import Fields, NoCorrection, TransportVelocity
from dsph.step_summary import Scan, StepSummary


class StepServices(Protocol):
    """What an integrator may ask of the simulation during a step."""

    particles: Particles
    num: Numerics
    neighbourhood: Neighbourhood | None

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


class Integrator(ABC):
    """One time step dt of the owned particles."""

    @abstractmethod
    def step(self, sim: StepServices, flags: np.ndarray) -> StepResult:
        """Advance from the current state; flags: the caller's per-rank numbers, to be
        reduced with the step's checks (sim.summarise, once per accepted step)."""


class PredictorCorrector(Integrator):
    """(3.64)-(3.66): half a step with the accelerations at the start, the accelerations at
    that mid-point, then the full step from them. Positions may be corrected by the
    transport velocity (`position_correction`)."""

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
