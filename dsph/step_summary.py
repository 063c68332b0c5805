"""The step's one reduction: the after-step scan of the owned particles (`step_checks.py`: health
checks and the distances the next decisions need) and the caller's flags, reduced over ranks in
one vector, and the first problem in words when a check fails."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mpi4py import MPI

from dsph import step_checks
from dsph.domain import Domain
from dsph.kinds import FLUID
from dsph.numerics import Numerics
from dsph.parallel import reductions
from dsph.parallel.decomposition import Slabs
from dsph.particles import Particles
from dsph.schemes import Fields


@dataclass(frozen=True)
class StepSummary:
    """What every rank knows after a step's one reduction."""

    problem: bool  # some rank found a check failing: stop
    mid_stale: bool  # some particle's evaluation point outran the lists: evaluate again
    drift_ahead: float  # largest |x - x_ref| + 1.1 lookahead dt |u|: rebuild before the step?
    box_excess: float  # furthest outside the periodic box (negative: all inside)
    slab_excess: float  # furthest fluid particle outside its slab
    flags: np.ndarray  # the caller's flags, maximum over ranks


@dataclass
class Scan:
    """This rank's part of a step's checks, kept to name the problem if one is found."""

    found: np.ndarray  # step_checks slots of indices
    extent: np.ndarray  # step_checks slots of distances and deviations
    fields: dict[str, np.ndarray]  # position, velocity, density, pressure after the step


class StepChecks:
    """Checks of the owned particles after a step (or at the current positions)."""

    def __init__(self, comm: MPI.Comm, particles: Particles, domain: Domain, num: Numerics,
                 max_density_deviation: float, lookahead: float = 0.5) -> None:
        self.comm = comm
        self.rank = comm.Get_rank()
        self.particles = particles
        self.domain = domain
        self.num = num
        self.max_density_deviation = max_density_deviation
        # how far ahead drift_ahead looks: to the step's evaluation point, + 10 %
        self.ahead_dt = 1.1 * lookahead * num.dt
        self._box_lo = np.asarray(domain.lo, dtype=np.float64)
        self._box_hi = np.asarray(domain.hi, dtype=np.float64)
        self._periodic = np.asarray(domain.periodic)

    def _scan(self, slabs: Slabs, x0: np.ndarray, x_mid: np.ndarray, x1: np.ndarray,
              u1: np.ndarray, nd: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        P = self.particles
        found = np.empty(5, dtype=np.int64)
        extent = np.empty(6)
        lo, hi = slabs.slab(self.rank)
        step_checks.scan_step(
            x0, x_mid, x1, u1, nd, p, P.m, P.rho0, P.kind == FLUID, P.x_ref,
            self.ahead_dt, self._box_lo, self._box_hi, self._periodic, slabs.axis, lo, hi,
            found, extent)
        return found, extent

    def summarise(self, slabs: Slabs, x0: np.ndarray, x_mid: np.ndarray, x1: np.ndarray,
                  u1: np.ndarray, mid: Fields, flags: np.ndarray) -> tuple[StepSummary, Scan]:
        """The step from x0 over x_mid (the evaluation `mid`) to x1, u1: one collective."""
        found, extent = self._scan(slabs, x0, x_mid, x1, u1, mid.number_density, mid.pressure)
        num = self.num
        problem = (found[step_checks.NONFINITE_FIELD] >= 0 or found[step_checks.ESCAPED] >= 0
                   or extent[step_checks.MOVE] >= num.skin * num.cutoff
                   or extent[step_checks.DEVIATION] > self.max_density_deviation)
        local = np.concatenate([[float(problem)], extent, flags])
        glob = reductions.max_over_ranks(self.comm, local)
        e = glob[1:1 + extent.size]
        summary = StepSummary(
            problem=bool(glob[0]), mid_stale=2.0 * e[step_checks.MID_DRIFT] >= num.list_skin,
            drift_ahead=float(e[step_checks.DRIFT_AHEAD]),
            box_excess=float(e[step_checks.BOX_EXCESS]),
            slab_excess=float(e[step_checks.SLAB_EXCESS]), flags=glob[1 + extent.size:])
        fields = {"position": x1, "velocity": u1, "pressure": mid.pressure}
        if problem:  # what report() names; formed only then
            fields["density"] = self.particles.m * mid.number_density
        return summary, Scan(found, extent, fields)

    def summarise_positions(self, slabs: Slabs) -> StepSummary:
        """The summary of the current positions alone (at the first step, after a restart or
        a wrap): one collective."""
        P = self.particles
        x, n = P.x, P.n
        # number density rho0 / m: densities at rest, so only the distances count
        found, extent = self._scan(slabs, x, x, x, P.u, P.rho0 / P.m, np.zeros(n))
        e = reductions.max_over_ranks(self.comm, extent)
        return StepSummary(problem=False, mid_stale=False,
                           drift_ahead=float(e[step_checks.DRIFT_AHEAD]),
                           box_excess=float(e[step_checks.BOX_EXCESS]),
                           slab_excess=float(e[step_checks.SLAB_EXCESS]), flags=np.zeros(0))

    def report(self, scan: Scan) -> str | None:
        """This rank's first problem in words: rank, particle id, field, what to do."""
        P, c = self.particles, step_checks
        found, extent, fields = scan.found, scan.extent, scan.fields
        ident = f"rank {self.rank}: particle id"
        if found[c.NONFINITE_FIELD] >= 0:
            i = int(found[c.NONFINITE_INDEX])
            name = c.FIELD_NAMES[found[c.NONFINITE_FIELD]]
            return f"{ident} {int(P.id[i])}: {name} is {fields[name][i]} (not finite)"
        limit = self.num.skin * self.num.cutoff
        if extent[c.MOVE] >= limit:
            i = int(found[c.FASTEST])
            return (f"{ident} {int(P.id[i])}: position moved {extent[c.MOVE]:.3g} m in one "
                    f"step, more than the halo skin {limit:.3g} m; the flow is faster than the "
                    f"sound speed assumed in (3.68): raise sph.reference_velocity or lower "
                    f"time.dt")
        if extent[c.DEVIATION] > self.max_density_deviation:
            i = int(found[c.MOST_DEVIATING])
            return (f"{ident} {int(P.id[i])}: density {fields['density'][i]:.6g} deviates "
                    f"{extent[c.DEVIATION]:.3g} from rho_0 = {P.rho0[i]:g}, more than "
                    f"checks.max_density_deviation = {self.max_density_deviation:g}; the flow "
                    f"is too fast for the sound speed (3.68) or the run is unstable")
        if found[c.ESCAPED] >= 0:
            i = int(found[c.ESCAPED])
            x = fields["position"][i]
            return (f"{ident} {int(P.id[i])}: position {np.array2string(x, precision=6)} "
                    f"is outside the domain (escaped through a wall: reduce dt or thicken the "
                    f"wall)")
        return None
