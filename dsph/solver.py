"""The time loop: force evaluation (thesis Algorithm 2), predictor-corrector (3.64-3.66),
periodic wrap, migration, checks and output cadence. The only module that sequences the
parallel layer and the numba kernels."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from mpi4py import MPI

from dsph import step_checks
from dsph.domain import Domain
from dsph.neighbors import (
    bin_particles,
    build_neighbour_lists,
    sort_into_cells,
    stencil_offsets,
)
from dsph.parallel import balance, exchange, reductions
from dsph.parallel.balance import Rebalancing
from dsph.parallel.decomposition import Slabs
from dsph.particles import FLUID, WALL, Particles
from dsph.physics import eos, single_phase, surface_stress, transport_velocity, walls
from dsph.physics.kernels import normalisation
from dsph.physics.single_phase import number_density

log = logging.getLogger("dsph")

CELL_ORDER_EVERY = 50  # steps between re-sorting the owned particles' storage
LIST_SKIN = 0.2  # Verlet skin of the neighbour lists in units of h


class SimulationError(RuntimeError):
    """The run cannot go on (a particle escaped, a field went NaN, ...).

    collective: every rank raised it at the same point, so they can still write a final
    diagnostic snapshot together."""

    def __init__(self, message: str, collective: bool = True) -> None:
        super().__init__(message)
        self.collective = collective


@dataclass(frozen=True)
class Numerics:
    """Scalars every kernel call needs."""

    dim: int
    dx: float
    h: float
    kernel_id: int
    support: float  # k
    body: np.ndarray  # (dim,)
    p0: float
    dt: float
    skin: float  # fraction of k h
    transport_pressure: float = 0.0  # p_b of the transport-velocity correction; 0: off
    n_phases: int = 2  # fluid phases and the solid (the last phase), surface_stress numbering
    tension: np.ndarray | None = None  # sigma between phases; None: no interfacial forces
    colour_s0: bool = True  # (3.60) as printed (with S0); False: its difference form

    @property
    def solid(self) -> int:
        return self.n_phases - 1

    @property
    def cutoff(self) -> float:
        return self.support * self.h

    @property
    def halo_width(self) -> float:
        return self.cutoff * (1.0 + self.skin)

    @property
    def list_skin(self) -> float:
        """Extra radius of the neighbour lists (Verlet skin): the lists, the halo plan and the
        owned set stay valid until some particle has moved list_skin / 2 since they were
        built, which takes several steps."""
        return LIST_SKIN * self.h

    @property
    def rehome_margin(self) -> float:
        """How far a particle may sit outside its slab (or outside the box along a periodic
        axis) before it is handed over (or wrapped): the halo still holds every neighbour of a
        particle that far out, so re-homing can wait and happen in batches."""
        return max(0.0, 0.9 * (self.halo_width - self.cutoff - self.list_skin))

    @property
    def alpha(self) -> float:
        return normalisation(self.kernel_id, self.dim)


@dataclass(frozen=True)
class StepSummary:
    """What every rank knows after a step's one reduction."""

    problem: bool  # some rank found a check failing: stop
    mid_stale: bool  # some particle's mid-step position outran the lists: redo the half step
    drift_ahead: float  # largest |x - x_ref| + 0.55 dt |u|: rebuild before the next step?
    box_excess: float  # furthest outside the periodic box (negative: all inside)
    slab_excess: float  # furthest fluid particle outside its slab
    flags: np.ndarray  # the caller's flags, maximum over ranks


@dataclass
class Fields:
    """What one force evaluation leaves behind for the owned particles (output, diagnostics)."""

    acc: np.ndarray
    pressure: np.ndarray
    number_density: np.ndarray
    pairs: int
    pair_state: np.ndarray | None = None  # packed rows of the evaluation (cell order)


@dataclass
class Neighbourhood:
    """Halo membership, cell order and neighbour lists (Verlet lists of radius k h + list
    skin), reused by every force evaluation until some particle has moved half the skin."""

    plan: exchange.HaloPlan
    order: np.ndarray  # cell-sorted position -> index into [owned, halo]
    send_pos: np.ndarray  # sorted positions of the rows this rank sends
    recv_pos: np.ndarray  # sorted positions of the halo rows received
    own_pos: np.ndarray  # sorted position of each owned particle
    own_fluid: np.ndarray
    own_wall: np.ndarray
    fluid_t: np.ndarray  # sorted positions of the owned fluid (targets, first)
    wall_t: np.ndarray  # sorted positions of the owned walls (targets, after the fluid)
    nbr_start: np.ndarray
    nbr: np.ndarray
    kinds: np.ndarray
    ms: np.ndarray
    mus: np.ndarray
    phases: np.ndarray


@dataclass
class CellGrid:
    """One rank's window onto the global cell grid."""

    origin: np.ndarray
    cell: float
    first: np.ndarray  # global index of the window's first (padding) cell per axis
    ncell: np.ndarray
    stencil: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.stencil = stencil_offsets(self.ncell)

    @property
    def total(self) -> int:
        return int(np.prod(self.ncell))


def make_grid(domain: Domain, slabs: Slabs, rank: int, num: Numerics) -> CellGrid:
    cell = num.cutoff + num.list_skin  # the 3^dim stencil must reach the list radius
    width = num.halo_width
    origin = np.asarray(domain.lo, dtype=float) - 2.0 * width
    first = np.zeros(domain.dim, dtype=np.int64)
    ncell = np.zeros(domain.dim, dtype=np.int64)
    for a in range(domain.dim):
        if a == slabs.axis:
            wlo, whi = slabs.slab(rank)
        else:
            wlo, whi = domain.lo[a], domain.hi[a]
        wlo -= width
        whi += width
        f = math.floor((wlo - origin[a]) / cell) - 1
        last = math.floor((whi - origin[a]) / cell) + 1
        first[a] = f
        ncell[a] = last - f + 1
    return CellGrid(origin=origin, cell=cell, first=first, ncell=ncell)


class Simulation:
    """Particles of one rank plus everything needed to advance them."""

    def __init__(self, comm: MPI.Comm, particles: Particles, domain: Domain, slabs: Slabs,
                 num: Numerics, rebalancing: Rebalancing | None = None,
                 max_density_deviation: float = math.inf) -> None:
        self.comm = comm
        self.rebalancing = rebalancing or Rebalancing(enabled=False)
        self.max_density_deviation = max_density_deviation
        self.rebalances: list[dict[str, float]] = []  # step, before, predicted, after
        self.rank = comm.Get_rank()
        self.particles = particles
        self.domain = domain
        self.slabs = slabs
        self.num = num
        self.grid = make_grid(domain, slabs, self.rank, num)
        self.step = 0
        self._capacity = 0
        self._cached: Fields | None = None  # forces at the current state, reused by step()
        self._nb: Neighbourhood | None = None
        self._sorted_at = 0
        self._provisional = False
        self._summary: StepSummary | None = None  # of the last step; None: compute afresh
        self.last: Fields | None = None

    @property
    def time(self) -> float:
        return self.step * self.num.dt

    # ------------------------------------------------------------------ force evaluation
    def build_neighbours(self, x: np.ndarray) -> Neighbourhood:
        """Halo plan, cell sort and neighbour lists at positions x (cutoff k h + list skin)."""
        comm, num, P = self.comm, self.num, self.particles
        n_own = P.n
        plan = exchange.plan_halo(comm, x, self.slabs, self.domain, num.halo_width)
        idx = plan.index
        halo_f = exchange.alltoallv(
            comm, np.column_stack([x[idx] + plan.shift, P.m[idx], P.mu[idx]]),
            plan.send_rows, plan.recv_rows)
        halo_i = exchange.alltoallv(
            comm, np.column_stack([P.id[idx], P.kind[idx], plan.code, P.phase[idx]]),
            plan.send_rows, plan.recv_rows)
        d = num.dim
        home = exchange.image_code((0,) * d)
        X = np.concatenate([x, halo_f[:, :d]])
        ids = np.concatenate([P.id, halo_i[:, 0]])
        codes = np.concatenate([np.full(n_own, home, dtype=np.int64), halo_i[:, 2]])
        g = self.grid
        cell, bad = bin_particles(X, g.origin, 1.0 / g.cell, g.first, g.ncell)
        if bad >= 0:
            self._off_grid(X, ids, bad, n_own)
        order, cell_start = sort_into_cells(cell, ids, codes, g.total)
        inv = np.empty_like(order)
        inv[order] = np.arange(order.size)
        xs = np.ascontiguousarray(X[order])
        kinds = np.concatenate([P.kind, halo_i[:, 1]])[order]
        own_fluid = np.flatnonzero(P.kind == FLUID)
        own_wall = np.flatnonzero(P.kind == WALL)
        targets = np.concatenate([inv[own_fluid], inv[own_wall]])
        nbr_start, nbr = self._neighbours(xs, kinds, cell[order], cell_start, targets,
                                          num.cutoff + num.list_skin)
        return Neighbourhood(
            plan=plan, order=order, send_pos=inv[idx], recv_pos=inv[n_own:],
            own_pos=inv[:n_own], own_fluid=own_fluid, own_wall=own_wall,
            fluid_t=inv[own_fluid], wall_t=inv[own_wall], nbr_start=nbr_start, nbr=nbr,
            kinds=kinds, ms=np.concatenate([P.m, halo_f[:, d]])[order],
            mus=np.concatenate([P.mu, halo_f[:, d + 1]])[order],
            phases=np.ascontiguousarray(np.concatenate([P.phase, halo_i[:, 3]])[order]))

    def evaluate(self, x: np.ndarray, u: np.ndarray, nb: Neighbourhood) -> Fields:
        """Accelerations of the owned particles at positions x and velocities u, with the
        neighbour lists nb (built at positions no further than list_skin / 2 from x)."""
        num, P = self.num, self.particles
        d = num.dim
        xs, vs, nds, ps = self._pair_fields(x, u, nb)
        nf = nb.fluid_t.size
        f = nb.own_fluid
        acc_t = np.empty((nf, d))
        state = single_phase.pack_pair_state(xs, vs, ps, nds, nb.mus, nb.kinds)
        s0 = None  # S0 of (3.60) as printed, summed by the momentum pass
        if num.tension is not None and num.colour_s0:
            s0 = np.empty((nf, 3))
            single_phase.accelerations_and_constant_gradient(
                nb.fluid_t, nb.nbr_start[:nf + 1], nb.nbr, state, nb.ms, num.body, num.h,
                num.kernel_id, num.alpha, acc_t, s0)
        else:
            single_phase.accelerations(
                nb.fluid_t, nb.nbr_start[:nf + 1], nb.nbr, state, nb.ms, num.body, num.h,
                num.kernel_id, num.alpha, acc_t)
        if num.tension is not None:
            force, _ = self._interfacial_forces(nb, xs, nds, num.tension, s0)
            acc_t += force / P.m[f][:, None]
        acc = np.zeros((P.n, d))
        acc[f] = acc_t
        return Fields(acc=acc, pressure=ps[nb.own_pos], number_density=nds[nb.own_pos],
                      pairs=int(nb.nbr_start[nf]), pair_state=state)

    def _pair_fields(self, x: np.ndarray, u: np.ndarray, nb: Neighbourhood
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities, number densities and pressures of owned and halo particles
        in cell order, wall ghosts extrapolated (3.48, 3.54): what every pair loop reads."""
        comm, num, P = self.comm, self.num, self.particles
        plan = nb.plan
        idx = plan.index
        d = num.dim
        moved = exchange.alltoallv(comm, np.column_stack([x[idx] + plan.shift, u[idx]]),
                                   plan.send_rows, plan.recv_rows)
        xs = np.ascontiguousarray(np.concatenate([x, moved[:, :d]])[nb.order])
        vs = np.ascontiguousarray(np.concatenate([u, moved[:, d:]])[nb.order])

        nf = nb.fluid_t.size
        nds = np.zeros(xs.shape[0])
        ps = np.zeros(xs.shape[0])
        nd_f = number_density(nb.fluid_t, nb.nbr_start[:nf + 1], nb.nbr, xs, num.h,
                              num.kernel_id, num.alpha)
        nds[nb.fluid_t] = nd_f
        p_f = np.empty(nf)
        f = nb.own_fluid
        eos.pressure_from_number_density(nd_f, P.m[f], P.rho0[f], P.c2[f], num.p0, p_f)
        ps[nb.fluid_t] = p_f

        sp, rp = nb.send_pos, nb.recv_pos
        got = exchange.alltoallv(comm, np.column_stack([nds[sp], ps[sp]]),
                                 plan.send_rows, plan.recv_rows)
        nds[rp] = got[:, 0]
        ps[rp] = got[:, 1]

        w = nb.own_wall
        walls.extrapolate_wall_ghosts(
            nb.wall_t, nb.nbr_start[nf:], nb.nbr, xs, ps, nds, vs, nb.ms,
            P.rho0[w], P.c2[w], P.wall_u[w], P.wall_acc[w],
            num.body, num.p0, num.h, num.kernel_id, num.alpha)

        got = exchange.alltoallv(comm, np.column_stack([ps[sp], nds[sp], vs[sp]]),
                                 plan.send_rows, plan.recv_rows)
        ps[rp] = got[:, 0]
        nds[rp] = got[:, 1]
        vs[rp] = got[:, 2:]
        return xs, vs, nds, ps

    def _interfacial_forces(self, nb: Neighbourhood, xs: np.ndarray, nds: np.ndarray,
                            tension: np.ndarray, s0: np.ndarray | None = None
                            ) -> tuple[np.ndarray, np.ndarray]:
        """Reduced interfacial force (3.60)-(3.63) on the owned fluid (in the order of
        nb.fluid_t) and the colour gradients of the owned fluid, then walls. The stress
        tensors of fluid and wall particles are computed by their owners and sent to the
        ranks that hold them as halo (or periodic image). s0: the owned fluid's S0 sums of
        (3.60) if the momentum pass has formed them."""
        num = self.num
        d = num.dim
        nf = nb.fluid_t.size
        targets = np.concatenate([nb.fluid_t, nb.wall_t])
        grad = np.empty((targets.size, num.n_phases, d))
        surface_stress.colour_gradients(targets, nb.nbr_start, nb.nbr, xs, nds, nb.phases,
                                        num.n_phases, num.solid, num.h, num.kernel_id,
                                        num.alpha, num.colour_s0,
                                        np.empty((0, 3)) if s0 is None else s0, grad)
        packed = np.empty((targets.size, surface_stress.stress_components(d)))
        surface_stress.interfacial_stress(grad, nb.phases[targets], tension, packed)
        stress = np.zeros((xs.shape[0], packed.shape[1]))
        stress[targets] = packed
        stress[nb.recv_pos] = exchange.alltoallv(self.comm, stress[nb.send_pos],
                                                  nb.plan.send_rows, nb.plan.recv_rows)
        force = np.empty((nf, d))
        surface_stress.interfacial_forces(nb.fluid_t, nb.nbr_start[:nf + 1], nb.nbr, xs,
                                          nds, stress, num.h, num.kernel_id, num.alpha, force)
        surface_stress.reduce_at_solid(force, np.ascontiguousarray(grad[:nf]),
                                       nb.phases[nb.fluid_t], num.solid)
        return force, grad

    def _shift_velocity(self, nb: Neighbourhood, state: np.ndarray) -> np.ndarray:
        """du of the transport-velocity correction from an evaluation's packed state."""
        num = self.num
        nf = nb.fluid_t.size
        du_t = np.empty((nf, num.dim))
        transport_velocity.shift_velocity(
            nb.fluid_t, nb.nbr_start[:nf + 1], nb.nbr, state, nb.ms, num.transport_pressure,
            num.dt, num.h, num.kernel_id, num.alpha, du_t)
        du = np.zeros((self.particles.n, num.dim))
        du[nb.own_fluid] = du_t
        return du

    def _neighbours(self, xs, kinds, cells, cell_start, targets, cutoff):
        num = self.num
        if self._capacity == 0:
            per = int(1.5 * (2 * cutoff / num.dx + 1) ** num.dim) + 8
            self._capacity = max(1024, targets.size * per)
        while True:
            nbr_start = np.empty(targets.size + 1, dtype=np.int64)
            nbr = np.empty(self._capacity, dtype=np.int64)
            needed = build_neighbour_lists(xs, kinds, cells, cell_start, self.grid.stencil,
                                           targets, cutoff, nbr_start, nbr)
            if needed <= self._capacity:
                return nbr_start, nbr
            self._capacity = int(needed * 1.2) + 1024

    def _off_grid(self, X: np.ndarray, ids: np.ndarray, bad: int, n_own: int) -> None:
        who = "owned" if bad < n_own else "halo"
        raise SimulationError(
            f"step {self.step}, rank {self.rank}: {who} particle id {int(ids[bad])}: position "
            f"{np.array2string(X[bad], precision=6)} is outside the domain "
            f"{self.domain.lo}..{self.domain.hi} (escaped through a wall?)", collective=False)

    # ------------------------------------------------------------------ time stepping
    def current_fields(self) -> Fields:
        """Fields at the current state; cached so the next step starts from them."""
        if self._cached is None:
            s = self._summary or self._summarise_positions()
            self._summary = None
            # rebuild now if the lists would not last through this step's mid-point (x moves
            # 0.5 dt u_pred by then; 10 % allows for the acceleration, advance() catches the
            # rest)
            if (self._nb is None or self._provisional
                    or 2.0 * s.drift_ahead >= self.num.list_skin):
                # the only place owned particles are wrapped, migrated, handed to new slabs or
                # reordered: the halo plan indexes the owned arrays and must stay valid until
                # the next rebuild. Rebuild times do not depend on the decomposition, so
                # neither does anything done here.
                rebalanced = self._rehome(s)
                self._rebuild(self.particles.x)
                if rebalanced:
                    self._log_rebalance()
            self._cached = self.evaluate(self.particles.x, self.particles.u, self._nb)
        return self._cached

    def _rehome(self, s: StepSummary) -> bool:
        """Wrap, rebalance or migrate, lazily, and keep the storage in cell order; True if the
        slabs moved."""
        margin = self.num.rehome_margin
        slab_excess = s.slab_excess
        if s.box_excess > margin:  # then every particle outside the box is wrapped
            self.domain.wrap(self.particles.x)
            slab_excess = self._summarise_positions().slab_excess
        rebalanced = self._maybe_rebalance()
        if not rebalanced and slab_excess > margin:  # every fluid particle outside moves
            self.migrate()
        if self.step >= self._sorted_at + CELL_ORDER_EVERY:
            self._store_in_cell_order()
        return rebalanced

    def _rebuild(self, x: np.ndarray, provisional: bool = False) -> None:
        """provisional: lists built at the mid-step positions without re-homing (the owned
        arrays cannot change mid-step); the next step starts with a proper rebuild, so
        particles never stay outside the re-homing margin."""
        self._nb = self.build_neighbours(x)
        self.particles.arrays["x_ref"] = x.copy()
        self._provisional = provisional

    def advance(self, flags: np.ndarray | None = None) -> np.ndarray:
        """One predictor-corrector step (3.64)-(3.66) and the checks after it, with one
        global reduction. flags: the caller's own per-rank numbers (e.g. "a signal arrived"),
        reduced in the same collective; returns their maximum over ranks."""
        P, dt = self.particles, self.num.dt
        flags = np.zeros(0) if flags is None else np.asarray(flags, dtype=np.float64)
        a0 = self.current_fields().acc  # first: a rebuild may wrap, migrate or reorder
        x0, u0 = P.x, P.u
        u_pred = u0 + 0.5 * dt * a0
        x_pred = x0 + 0.5 * dt * u_pred
        mid = self.evaluate(x_pred, u_pred, self._nb)
        while True:
            u_half = u0 + 0.5 * dt * mid.acc
            x_half = x0 + 0.5 * dt * u_half
            u1 = 2.0 * u_half - u0
            x1 = 2.0 * x_half - x0
            if self.num.transport_pressure > 0.0:  # advected with u~ = u + du, not with u
                x1 += dt * self._shift_velocity(self._nb, mid.pair_state)
            summary, scan = self._summarise(x0, x_pred, x1, u1, mid, flags)
            if not summary.mid_stale:
                break
            # some particle outran the lists by the mid-point: redo the half step with lists
            # built there (a global decision, so every rank redoes it)
            self._rebuild(x_pred, provisional=True)
            mid = self.evaluate(x_pred, u_pred, self._nb)
        if summary.problem:
            self.last = mid  # the fields of the failing evaluation, for the diagnostic snapshot
            raise SimulationError(f"step {self.step + 1}, "
                                  + reductions.first_report(self.comm, self._report(*scan)))
        P.arrays["x"] = x1
        P.arrays["u"] = u1
        self.last = mid
        self._cached = None
        self._summary = summary
        self.step += 1
        return summary.flags

    def _scan(self, x0: np.ndarray, x_mid: np.ndarray, x1: np.ndarray, u1: np.ndarray,
              nd: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        P, d, s = self.particles, self.domain, self.slabs
        found = np.empty(5, dtype=np.int64)
        extent = np.empty(6)
        lo, hi = s.slab(self.rank)
        step_checks.scan_step(
            x0, x_mid, x1, u1, nd, p, P.m, P.rho0, P.kind == FLUID, P.x_ref,
            0.55 * self.num.dt, np.asarray(d.lo, dtype=np.float64),
            np.asarray(d.hi, dtype=np.float64), np.asarray(d.periodic), s.axis, lo, hi,
            found, extent)
        return found, extent

    def _summarise(self, x0, x_mid, x1, u1, mid: Fields, flags: np.ndarray
                   ) -> tuple[StepSummary, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        found, extent = self._scan(x0, x_mid, x1, u1, mid.number_density, mid.pressure)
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
        fields = {"position": x1, "velocity": u1,
                  "density": self.particles.m * mid.number_density, "pressure": mid.pressure}
        return summary, (found, extent, fields)

    def _summarise_positions(self) -> StepSummary:
        """The summary of the current positions alone (at the first step, after a restart or
        a wrap): one collective."""
        P = self.particles
        x, n = P.x, P.n
        # number density rho0 / m: densities at rest, so only the distances count
        found, extent = self._scan(x, x, x, P.u, P.rho0 / P.m, np.zeros(n))
        e = reductions.max_over_ranks(self.comm, extent)
        return StepSummary(problem=False, mid_stale=False,
                           drift_ahead=float(e[step_checks.DRIFT_AHEAD]),
                           box_excess=float(e[step_checks.BOX_EXCESS]),
                           slab_excess=float(e[step_checks.SLAB_EXCESS]), flags=np.zeros(0))

    def _report(self, found: np.ndarray, extent: np.ndarray, fields: dict[str, np.ndarray]
                ) -> str | None:
        """This rank's first problem in words: rank, particle id, field, what to do."""
        P, c = self.particles, step_checks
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

    # ------------------------------------------------------------------ checkpoints
    def list_state(self) -> dict[str, int]:
        """What, besides the particle arrays (x_ref among them), a restart needs to rebuild the
        neighbour lists exactly as they are now."""
        return {"has_lists": int(self._nb is not None and not self._provisional),
                "sorted_at": int(self._sorted_at)}

    def restore_lists(self, state: dict[str, int]) -> None:
        """After a restart: the lists of the interrupted run, rebuilt from x_ref. The owned
        sets may differ (other rank count), the lists do not (decomposition-free order)."""
        self._sorted_at = int(state["sorted_at"])
        if state["has_lists"]:
            self._rebuild(self.particles.x_ref)

    # ------------------------------------------------------------------ load balance
    def work_per_particle(self) -> np.ndarray:
        """Neighbour-list entries of each owned particle in the current lists."""
        nb = self._nb
        w = np.zeros(self.particles.n)
        counts = np.diff(nb.nbr_start)
        nf = nb.own_fluid.size
        w[nb.own_fluid] = counts[:nf]
        w[nb.own_wall] = counts[nf:]
        return w

    def imbalance(self) -> float:
        """max / mean over ranks of the work in the current lists (collective)."""
        return balance.imbalance(reductions.values_by_rank(self.comm, self._nb.nbr_start[-1]))

    def _maybe_rebalance(self) -> bool:
        """Move the slab faces if the work is uneven; True if they moved."""
        if not self.rebalancing.enabled or self._nb is None or self.comm.Get_size() == 1:
            return False
        s, d = self.slabs, self.domain
        lo, hi = d.lo[s.axis], d.hi[s.axis]
        # the work of the last lists at the current (wrapped) positions, on bins finer than
        # the lattice: once the fluid has moved, a face may fall anywhere
        width = self.num.dx / balance.BINS_PER_DX
        bins = int(round((hi - lo) / width))
        hist = balance.work_histogram(self.comm, self.particles.x[:, s.axis],
                                      self.work_per_particle(), lo, width, bins)
        now = np.clip(np.round((s.bounds - lo) / width).astype(np.int64), 0, bins)
        before = balance.imbalance(balance.work_per_slab(hist, now))
        if before <= self.rebalancing.threshold:
            return False
        cuts = balance.balanced_cuts(hist, s.nranks,
                                     math.ceil(self.num.cutoff / width - 1e-9))
        predicted = balance.imbalance(balance.work_per_slab(hist, cuts))
        if predicted - 1.0 > 0.5 * (before - 1.0):  # not worth moving every particle for
            return False
        bounds = lo + cuts * width
        bounds[-1] = hi
        self.set_slabs(Slabs(axis=s.axis, bounds=bounds))
        self.rebalances.append({"step": self.step, "before": before, "predicted": predicted})
        return True

    def _log_rebalance(self) -> None:
        event = self.rebalances[-1]
        event["after"] = self.imbalance()
        if self.rank == 0:
            log.info("step %d: rebalanced slabs, imbalance %.3f -> %.3f (faces at %s)",
                     self.step, event["before"], event["after"],
                     np.array2string(self.slabs.bounds, precision=4))

    def set_slabs(self, slabs: Slabs) -> None:
        """New slab faces: every particle, walls included, goes to its new owner."""
        self.slabs = slabs
        self.grid = make_grid(self.domain, slabs, self.rank, self.num)
        self.migrate(walls_too=True)
        self._nb = None

    def _store_in_cell_order(self) -> None:
        """Keep owned particles roughly in cell order so the pair loops walk memory forwards.
        Storage order never changes results: sums run in (cell, id) order regardless."""
        P, g = self.particles, self.grid
        cell, _ = bin_particles(P.x, g.origin, 1.0 / g.cell, g.first, g.ncell)
        P.reorder(np.lexsort((P.id, cell)))
        self._sorted_at = self.step

    def migrate(self, walls_too: bool = False) -> None:
        """Hand fluid particles outside this slab to their owner (positions just outside the
        box along a periodic slab axis belong to the end slabs until they are wrapped). Walls
        do not move, so they change owner only when the slabs do (walls_too)."""
        P = self.particles
        dest = np.clip(self.slabs.owner(P.x[:, self.slabs.axis]), 0, self.slabs.nranks - 1)
        if not walls_too:
            dest[P.kind == WALL] = self.rank
        leaving = np.flatnonzero(dest != self.rank)
        order = np.argsort(dest[leaving], kind="stable")
        leaving = leaving[order]
        send_rows = np.bincount(dest[leaving], minlength=self.comm.Get_size()).astype(np.int64)
        recv_rows = exchange.exchange_counts(self.comm, send_rows)
        if self.comm.Get_size() == 1:
            return
        floats, ints = P.pack(leaving)
        f_in = exchange.alltoallv(self.comm, floats, send_rows, recv_rows)
        i_in = exchange.alltoallv(self.comm, ints, send_rows, recv_rows)
        stay = np.ones(P.n, dtype=bool)
        stay[leaving] = False
        P.keep(stay)
        P.extend(Particles.unpack(P.dim, f_in, i_in))

    def wall_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """(pressure, viscous) force of the walls on this rank's fluid at the current state;
        the drag on the solid (5.4) is minus their sum over ranks."""
        f, nb, num = self.current_fields(), self._nb, self.num
        pressure, viscous = np.zeros(num.dim), np.zeros(num.dim)
        nf = nb.fluid_t.size
        single_phase.wall_forces(nb.fluid_t, nb.nbr_start[:nf + 1], nb.nbr, f.pair_state,
                                 num.h, num.kernel_id, num.alpha, pressure, viscous)
        return pressure, viscous

    def phase_sums(self, tension_wn: float) -> dict[str, np.ndarray]:
        """This rank's part of the two-phase measures at the current state (the caller
        reduces): per owned particle phase, number density, pressure, velocity; colour gradients
        of fluid and wall particles; the reduced interfacial force of the wn interface alone
        (3.62, 3.63) on the fluid; viscous forces summed by phase pair; which fluid particles
        are interfacial (another fluid within k h)."""
        self.current_fields()  # valid lists at the current positions
        num, nb, P = self.num, self._nb, self.particles
        xs, vs, nds, ps = self._pair_fields(P.x, P.u, nb)
        wn = np.zeros((num.n_phases, num.n_phases))
        wn[0, 1] = wn[1, 0] = tension_wn
        force_wn, grad = self._interfacial_forces(nb, xs, nds, wn)
        nf = nb.fluid_t.size
        state = single_phase.pack_pair_state(xs, vs, ps, nds, nb.mus, nb.kinds)
        viscous = np.zeros((num.n_phases, num.n_phases, num.dim))
        single_phase.viscous_by_phase(nb.fluid_t, nb.nbr_start[:nf + 1], nb.nbr, state,
                                      nb.phases, num.h, num.kernel_id, num.alpha, viscous)
        interfacial = np.empty(nf, dtype=np.bool_)
        surface_stress.within_reach_of_other_fluid(
            nb.fluid_t, nb.nbr_start[:nf + 1], nb.nbr, xs, nb.phases, num.solid, num.cutoff,
            interfacial)
        targets = np.concatenate([nb.fluid_t, nb.wall_t])
        return {"phase": nb.phases[targets], "number_density": nds[targets],
                "interfacial": interfacial,
                "pressure": ps[targets], "velocity": vs[targets], "grad": grad,
                "force_wn": force_wn, "viscous": viscous, "fluid_rows": nf}

    # ------------------------------------------------------------------ reductions
    def global_count(self) -> int:
        return int(reductions.sum_over_ranks(self.comm, self.particles.n))

    def diagnostics(self) -> dict[str, float]:
        """step, time, dt, kinetic_energy, max_speed, max_density_error (global)."""
        P = self.particles
        f = self.current_fields()
        fluid = P.kind == FLUID
        u = P.u[fluid]
        ke = 0.5 * float(np.sum(P.m[fluid] * np.sum(u * u, axis=1)))
        speed = float(np.sqrt(np.max(np.sum(u * u, axis=1), initial=0.0)))
        derr = eos.density_error(f.number_density[fluid], P.m[fluid], P.rho0[fluid])
        speed, derr = reductions.max_over_ranks(self.comm, np.array([speed, derr]))
        return {
            "step": self.step,
            "time": self.time,
            "dt": self.num.dt,
            "kinetic_energy": reductions.sum_over_ranks(self.comm, ke),
            "max_speed": float(speed),
            "max_density_error": float(derr),
        }

