"""The time loop's sequencer: when the neighbour lists are rebuilt (and the owned particles
re-homed first), the force evaluation of the scheme, the integrator's step, the step's checks,
and the state a checkpoint needs. The parts are chosen once at set-up:

- `schemes.py`: the force evaluation (single-phase, two-phase) and the transport-velocity
  correction;
- `integrators.py`: the time integrator (the predictor-corrector (3.64)-(3.66));
- `ownership.py`: slabs, lazy wrapping, migration, rebalancing, cell-order storage;
- `neighbourhood.py`: halo transfer (`parallel/halo.py`), cell sort and Verlet lists;
- `step_summary.py`: the after-step checks and the step's one reduction.
Measurements at the current state are in `dsph/analysis/measures.py`."""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
from mpi4py import MPI

from dsph.domain import Domain
from dsph.integrators import Integrator, PredictorCorrector
from dsph.neighbourhood import CellGrid, NeighbourBuilder, Neighbourhood
from dsph.numerics import Numerics, SimulationError
from dsph.ownership import Ownership
from dsph.parallel import balance, reductions
from dsph.parallel.balance import Rebalancing
from dsph.parallel.decomposition import Slabs
from dsph.particles import Particles
from dsph.schemes import Fields, make_position_correction, make_scheme
from dsph.step_summary import Scan, StepChecks, StepSummary

__all__ = ["Numerics", "Simulation", "SimulationError"]

log = logging.getLogger("dsph")


class Simulation:
    """Particles of one rank plus everything needed to advance them."""

    def __init__(self, comm: MPI.Comm, particles: Particles, domain: Domain, slabs: Slabs,
                 num: Numerics, rebalancing: Rebalancing | None = None,
                 max_density_deviation: float = math.inf,
                 integrator: Integrator | None = None) -> None:
        self.comm = comm
        self.rank = comm.Get_rank()
        self.particles = particles
        self.domain = domain
        self.num = num
        self.ownership = Ownership(comm, particles, domain, slabs, num,
                                   rebalancing or Rebalancing(enabled=False))
        self.scheme = make_scheme(num)
        self.integrator = integrator or PredictorCorrector(make_position_correction(num))
        self.checks = StepChecks(comm, particles, domain, num, max_density_deviation,
                                 self.integrator.lookahead)
        self._builder = NeighbourBuilder(num)
        self.step = 0
        self.neighbourhood: Neighbourhood | None = None  # the current lists
        self.last_evaluation: Fields | None = None  # fields of the last step's last evaluation
        self._fields_now: Fields | None = None  # forces at the current state, reused by step
        # the last step's evaluation when it was made at the state the step ended in (the
        # kick-drift-kick): its pressures and number densities are the current ones
        self._end_fields: Fields | None = None
        self._provisional = False  # lists built mid-step: rebuild at the next step
        self._lists_ready = False  # prepare_lists has run at the current state
        self._summary: StepSummary | None = None  # of the last step; None: compute afresh

    @property
    def time(self) -> float:
        return self.step * self.num.dt

    @property
    def slabs(self) -> Slabs:
        return self.ownership.slabs

    @property
    def grid(self) -> CellGrid:
        return self.ownership.grid

    @property
    def rebalances(self) -> list[dict[str, float]]:
        """step, imbalance before, predicted and after, of every rebalance of this run."""
        return self.ownership.rebalances

    # ------------------------------------------------------------------ force evaluation
    def evaluate(self, x: np.ndarray, u: np.ndarray) -> Fields:
        """Accelerations of the owned particles at positions x and velocities u with the
        current lists (built at positions no further than list_skin / 2 from x)."""
        return self.scheme.evaluate(self.particles, x, u, self.neighbourhood)

    def current_fields(self) -> Fields:
        """Fields at the current state; cached so the next step starts from them. May
        rebuild the lists and so wrap, migrate or reorder the owned particles: take masks
        and copies of particle arrays after it, not before."""
        if self._fields_now is None:
            self.prepare_lists()
            self._fields_now = self.evaluate(self.particles.x, self.particles.u)
        return self._fields_now

    def state_fields(self) -> Fields:
        """Pressure and number density at the current state (what outputs read), from the
        last evaluation if it was made at these positions, else from current_fields() (which
        may reorder the particles: read them after this); their accelerations may be at
        another velocity, their pair state absent."""
        return self._fields_now or self._end_fields or self.current_fields()

    def prepare_lists(self) -> None:
        """Lists that last to this step's evaluation point, built (after re-homing the owned
        particles) if the current ones might not; once per state. Releases fields cached at
        the current state: the step's own evaluations follow."""
        if self._lists_ready:
            self._fields_now = None
            return
        s = self._summary or self.checks.summarise_positions(self.slabs)
        self._summary = None
        # rebuild now if the lists would not last to the evaluation point (x moves about
        # lookahead dt u by then; 10 % allows for the acceleration, the integrator redoes
        # the evaluation for the rest)
        if (self.neighbourhood is None or self._provisional
                or 2.0 * s.drift_ahead >= self.num.list_skin):
            # the only place owned particles are wrapped, migrated, handed to new slabs or
            # reordered: the halo plan indexes the owned arrays and must stay valid until
            # the next rebuild. Rebuild times do not depend on the decomposition, so
            # neither does anything done here.
            self._end_fields = None  # re-homing may reorder the particles
            rebalanced = self._rehome(s)
            self._rebuild(self.particles.x)
            if rebalanced:
                self._log_rebalance()
        self._lists_ready = True

    def start_accelerations(self) -> np.ndarray:
        """current_fields().acc, the cache released: a step reads nothing else of those
        fields, and their packed pair state would otherwise be held through its evaluations
        (asked again within the step, they are evaluated afresh at the same state)."""
        acc = self.current_fields().acc
        self._fields_now = None
        return acc

    def _rehome(self, s: StepSummary) -> bool:
        """Wrap, rebalance or migrate, lazily, and keep the storage in cell order; True if the
        slabs moved."""
        own = self.ownership
        margin = self.num.rehome_margin
        slab_excess = s.slab_excess
        if s.box_excess > margin:  # then every particle outside the box is wrapped
            own.wrap()
            slab_excess = self.checks.summarise_positions(self.slabs).slab_excess
        rebalanced = self._maybe_rebalance()
        if not rebalanced and slab_excess > margin:  # every fluid particle outside moves
            own.migrate()
        if own.cell_order_due(self.step):
            own.store_in_cell_order(self.step)
        return rebalanced

    def _rebuild(self, x: np.ndarray, provisional: bool = False) -> None:
        """provisional: lists built at the mid-step positions without re-homing (the owned
        arrays cannot change mid-step); the next step starts with a proper rebuild, so
        particles never stay outside the re-homing margin."""
        self.neighbourhood = None  # freed first: two sets of lists are never alive at once
        self.neighbourhood = self._builder.build(self.comm, self.particles, x, self.slabs,
                                                 self.domain, self.grid, self.step)
        self.particles.arrays["x_ref"] = x.copy()
        self._provisional = provisional

    # ------------------------------------------------------------------ time stepping
    def rebuild_provisional(self, x: np.ndarray) -> None:
        self._rebuild(x, provisional=True)

    def summarise(self, x0: np.ndarray, x_mid: np.ndarray, x1: np.ndarray, u1: np.ndarray,
                  fields: Fields, flags: np.ndarray) -> tuple[StepSummary, Scan]:
        return self.checks.summarise(self.slabs, x0, x_mid, x1, u1, fields, flags)

    def advance(self, flags: np.ndarray | None = None) -> np.ndarray:
        """One step of the integrator and the checks after it, with one global reduction.
        flags: the caller's own per-rank numbers (e.g. "a signal arrived"), reduced in the same
        collective; returns their maximum over ranks."""
        P = self.particles
        flags = np.zeros(0) if flags is None else np.asarray(flags, dtype=np.float64)
        result = self.integrator.step(self, flags)
        # also of a failing step: the failure snapshot; without the packed pair state, which
        # served the step's position correction and is read by no one later
        self.last_evaluation = dataclasses.replace(result.fields, pair_state=None)
        self._end_fields = None
        if result.summary.problem:
            raise SimulationError(f"step {self.step + 1}, " + reductions.first_report(
                self.comm, self.checks.report(result.scan)))
        P.arrays["x"] = result.x
        P.arrays["u"] = result.u
        P.arrays.update(result.carry)
        if self.integrator.evaluates_at_end:
            self._end_fields = self.last_evaluation
        self._fields_now = None
        self._lists_ready = False
        self._summary = result.summary
        self.step += 1
        return result.summary.flags

    # ------------------------------------------------------------------ checkpoints
    def list_state(self) -> dict[str, int]:
        """What, besides the particle arrays (x_ref among them), a restart needs to rebuild the
        neighbour lists exactly as they are now."""
        return {"has_lists": int(self.neighbourhood is not None and not self._provisional),
                "sorted_at": int(self.ownership.sorted_at)}

    def integrator_state(self) -> dict[str, int]:
        return self.integrator.state()

    def restore_lists(self, state: dict[str, int]) -> None:
        """After a restart: the lists of the interrupted run, rebuilt from x_ref. The owned
        sets may differ (other rank count), the lists do not (decomposition-free order)."""
        self.ownership.sorted_at = int(state["sorted_at"])
        if state["has_lists"]:
            self._rebuild(self.particles.x_ref)

    # ------------------------------------------------------------------ ownership
    def migrate(self, walls_too: bool = False) -> None:
        """Hand particles outside this slab to their owner (see Ownership.migrate)."""
        self.ownership.migrate(walls_too)

    # ------------------------------------------------------------------ load balance
    def work_per_particle(self) -> np.ndarray:
        """Neighbour-list entries of each owned particle in the current lists."""
        nb = self.neighbourhood
        w = np.zeros(self.particles.n)
        counts = np.diff(nb.nbr_start)
        nf = nb.own_fluid.size
        w[nb.own_fluid] = counts[:nf]
        w[nb.own_wall] = counts[nf:]
        return w

    def imbalance(self) -> float:
        """max / mean over ranks of the work in the current lists (collective)."""
        return balance.imbalance(reductions.values_by_rank(
            self.comm, self.neighbourhood.nbr_start[-1]))

    def _maybe_rebalance(self) -> bool:
        """Move the slab faces if the work is uneven; True if they moved."""
        if self.neighbourhood is None or not self.ownership.may_rebalance:
            return False
        moved = self.ownership.rebalance(self.work_per_particle(), self.step)
        if moved:
            self.neighbourhood = None
        return moved

    def _log_rebalance(self) -> None:
        event = self.rebalances[-1]
        event["after"] = self.imbalance()
        if self.rank == 0:
            log.debug("step %d: rebalanced slabs, imbalance %.3f -> %.3f (faces at %s)",
                     self.step, event["before"], event["after"],
                     np.array2string(self.slabs.bounds, precision=4))

    # ------------------------------------------------------------------ reductions
    def global_count(self) -> int:
        return int(reductions.sum_over_ranks(self.comm, self.particles.n))
