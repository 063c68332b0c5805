"""Which particles a rank owns and how it stores them: the slabs and the rank's cell-grid window,
lazy periodic wrapping, migration to the owner, rebalancing of the slab faces by the work of the
neighbour lists (`parallel/balance.py`), and storage in cell order.

Called only when the neighbour lists are rebuilt (`Simulation.current_fields`): the halo plan
indexes the owned arrays and must stay valid until the next rebuild."""

from __future__ import annotations

import math

import numpy as np
from mpi4py import MPI

from dsph.domain import Domain
from dsph.kinds import WALL
from dsph.neighbourhood import CellGrid, make_grid
from dsph.numerics import Numerics
from dsph.parallel import balance, exchange
from dsph.parallel.balance import Rebalancing
from dsph.parallel.decomposition import Slabs
from dsph.particles import Particles

CELL_ORDER_EVERY = 50  # steps between re-sorting the owned particles' storage


class Ownership:
    """The owned particles of one rank, their slab and their storage order."""

    def __init__(self, comm: MPI.Comm, particles: Particles, domain: Domain, slabs: Slabs,
                 num: Numerics, rebalancing: Rebalancing) -> None:
        self.comm = comm
        self.rank = comm.Get_rank()
        self.particles = particles
        self.domain = domain
        self.num = num
        self.rebalancing = rebalancing
        self.slabs = slabs
        self.grid: CellGrid = make_grid(domain, slabs, self.rank, num)
        self.rebalances: list[dict[str, float]] = []  # step, before, predicted, after
        self.sorted_at = 0  # step of the last sort into cell order

    def wrap(self) -> None:
        """Bring every particle outside the periodic box back in."""
        self.domain.wrap(self.particles.x)

    def migrate(self, walls_too: bool = False) -> None:
        """Hand fluid particles outside this slab to their owner (positions just outside the
        box along a periodic slab axis belong to the end slabs until they are wrapped). Fixed
        walls change owner only when the slabs do (walls_too); pistons (walls with a velocity)
        move like the fluid."""
        P = self.particles
        dest = np.clip(self.slabs.owner(P.x[:, self.slabs.axis]), 0, self.slabs.nranks - 1)
        if not walls_too:
            dest[(P.kind == WALL) & ~np.any(P.u != 0.0, axis=1)] = self.rank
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

    def set_slabs(self, slabs: Slabs) -> None:
        """New slab faces: every particle, walls included, goes to its new owner."""
        self.slabs = slabs
        self.grid = make_grid(self.domain, slabs, self.rank, self.num)
        self.migrate(walls_too=True)

    @property
    def may_rebalance(self) -> bool:
        return self.rebalancing.enabled and self.comm.Get_size() > 1

    def rebalance(self, work: np.ndarray, step: int) -> bool:
        """Move the slab faces if the work (per owned particle) is uneven; True if they
        moved (collective)."""
        s, d = self.slabs, self.domain
        lo, hi = d.lo[s.axis], d.hi[s.axis]
        # the work of the last lists at the current (wrapped) positions, on bins finer than
        # the lattice: once the fluid has moved, a face may fall anywhere
        width = self.num.dx / balance.BINS_PER_DX
        bins = int(round((hi - lo) / width))
        hist = balance.work_histogram(self.comm, self.particles.x[:, s.axis], work, lo, width,
                                      bins)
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
        self.rebalances.append({"step": step, "before": before, "predicted": predicted})
        return True

    def cell_order_due(self, step: int) -> bool:
        return step >= self.sorted_at + CELL_ORDER_EVERY

    def store_in_cell_order(self, step: int) -> None:
        """Keep owned particles roughly in cell order so the pair loops walk memory forwards.
        Storage order never changes results: sums run in (cell, id) order regardless."""
        P = self.particles
        cell, _ = self.grid.cells(P.x)
        P.reorder(np.lexsort((P.id, cell)))
        self.sorted_at = step
