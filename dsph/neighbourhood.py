"""Neighbour-list builds: the halo transfer, the cell sort of owned and halo particles and the
Verlet lists (radius k h + list skin), reused by every force evaluation until some particle has
moved half the skin. Inside a cell, particles are ordered by (global id, image code), so the
lists, and every sum over them, do not depend on the decomposition."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from mpi4py import MPI

from dsph.domain import Domain
from dsph.kinds import FLUID, WALL
from dsph.neighbors import (
    bin_particles,
    build_neighbour_lists,
    sort_into_cells,
    stencil_offsets,
)
from dsph.numerics import Numerics, SimulationError
from dsph.parallel import exchange
from dsph.parallel.decomposition import Slabs
from dsph.parallel.halo import HaloTransfer
from dsph.particles import Particles
from dsph.physics import gather

# Cells of the list radius / REACH: the (2 REACH + 1)^dim cells around a particle cover its
# list sphere more tightly than 3^dim cells of the full radius (fewer candidates to test), and
# walked as rows of adjacent cells their particles are contiguous (few, long inner loops).
REACH = 3


@dataclass
class CellGrid:
    """One rank's window onto the global cell grid."""

    origin: np.ndarray
    cell: float
    first: np.ndarray  # global index of the window's first (padding) cell per axis
    ncell: np.ndarray
    reach: int = 1  # cells per side a particle's neighbours may lie in (and padding layers)
    rows: np.ndarray = field(init=False)  # linear offset of each stencil row's first cell

    def __post_init__(self) -> None:
        self.rows = np.ascontiguousarray(stencil_offsets(self.ncell, self.reach)[::self.span])

    @property
    def span(self) -> int:
        """Cells in a stencil row."""
        return 2 * self.reach + 1

    @property
    def total(self) -> int:
        return int(np.prod(self.ncell))

    def cells(self, x: np.ndarray) -> tuple[np.ndarray, int]:
        """Local cell of each position; second value: first position off the grid or -1."""
        return bin_particles(x, self.origin, 1.0 / self.cell, self.first, self.ncell,
                             self.reach)


def make_grid(domain: Domain, slabs: Slabs, rank: int, num: Numerics) -> CellGrid:
    cell = (num.cutoff + num.list_skin) / REACH  # REACH cells span the list radius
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
        f = math.floor((wlo - origin[a]) / cell) - REACH
        last = math.floor((whi - origin[a]) / cell) + REACH
        first[a] = f
        ncell[a] = last - f + 1
    return CellGrid(origin=origin, cell=cell, first=first, ncell=ncell, reach=REACH)


@dataclass
class Neighbourhood:
    """Halo transfer, cell order and neighbour lists of one build. Rows of the cell-ordered
    arrays are owned and halo particles together; the lists hold the owned fluid targets
    first, then the owned walls (which list fluid neighbours only)."""

    halo: HaloTransfer  # sent and received rows placed in cell order
    n_rows: int  # owned + halo rows
    own_pos: np.ndarray  # cell-order row of each owned particle
    own_fluid: np.ndarray  # owned (storage) indices of the fluid, in target order
    own_wall: np.ndarray  # owned (storage) indices of the walls, in target order
    fluid_t: np.ndarray  # cell-order rows of the owned fluid (targets, first)
    wall_t: np.ndarray  # cell-order rows of the owned walls (targets, after the fluid)
    nbr_start: np.ndarray
    nbr: np.ndarray
    kinds: np.ndarray  # cell-ordered
    ms: np.ndarray  # masses, cell-ordered
    mus: np.ndarray  # viscosities, cell-ordered
    phases: np.ndarray  # cell-ordered
    # material of the owned walls in target order, for the ghost pass (3.54): constant
    # between builds, so gathered once per build rather than once per evaluation
    wall_rho0: np.ndarray
    wall_c2: np.ndarray
    wall_u: np.ndarray
    # lists of the owned walls' wall neighbours (CSR over wall_t), for runs whose ghosts take
    # part in the colour gradients (physics/wetting.py); None otherwise
    wall_wall_start: np.ndarray | None = None
    wall_wall: np.ndarray | None = None

    @property
    def fluid_starts(self) -> np.ndarray:
        """List offsets of the fluid targets (nbr_start of the fluid alone)."""
        return self.nbr_start[:self.fluid_t.size + 1]

    @property
    def wall_starts(self) -> np.ndarray:
        return self.nbr_start[self.fluid_t.size:]

    @functools.cached_property
    def phase_codes(self) -> np.ndarray:
        """phases as int8, made once per build: the two-phase pair loop reads one per
        neighbour."""
        return self.phases.astype(np.int8)

    @property
    def targets(self) -> np.ndarray:
        """Cell-order rows of all owned targets, fluid then walls."""
        return np.concatenate([self.fluid_t, self.wall_t])

    @property
    def halo_rows(self) -> np.ndarray:
        """Cell-order rows of the halo particles."""
        return self.halo.recv_pos

    def to_cell_order(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell-ordered positions and velocities of all rows, owned rows from x and u
        (storage order), halo rows zero until a refresh fills them."""
        shape = (self.n_rows, x.shape[1])
        xs, vs = np.empty(shape), np.empty(shape)
        gather.owned_into_rows(x, u, self.own_pos, self.halo_rows, xs, vs)
        return xs, vs


class NeighbourBuilder:
    """Builds Neighbourhoods; remembers how much room the lists needed."""

    def __init__(self, num: Numerics) -> None:
        self.num = num
        self._capacity = 0  # list entries reserved for the next build
        self._wall_wall_capacity = 0

    def build(self, comm: MPI.Comm, particles: Particles, x: np.ndarray, slabs: Slabs,
              domain: Domain, grid: CellGrid, step: int) -> Neighbourhood:
        """Halo transfer, cell sort and neighbour lists at positions x of the owned
        particles."""
        num, P = self.num, particles
        n_own = P.n
        halo = HaloTransfer.plan(comm, x, slabs, domain, num.halo_width)
        idx = halo.index
        halo_f = halo.send_owned(np.column_stack([x[idx] + halo.shift, P.m[idx], P.mu[idx]]))
        halo_i = halo.send_owned(np.column_stack([P.id[idx], P.kind[idx], halo.codes,
                                                  P.phase[idx]]))
        d = num.dim
        home = exchange.image_code((0,) * d)
        X = np.concatenate([x, halo_f[:, :d]])
        ids = np.concatenate([P.id, halo_i[:, 0]])
        codes = np.concatenate([np.full(n_own, home, dtype=np.int64), halo_i[:, 2]])
        cell, bad = grid.cells(X)
        if bad >= 0:
            who = "owned" if bad < n_own else "halo"
            raise SimulationError(
                f"step {step}, rank {comm.Get_rank()}: {who} particle id {int(ids[bad])}: "
                f"position {np.array2string(X[bad], precision=6)} is outside the domain "
                f"{domain.lo}..{domain.hi} (escaped through a wall?)", collective=False)
        order, cell_start = sort_into_cells(cell, ids, codes, grid.total)
        del ids, codes  # the build's temporaries go before the lists take their room
        inv = np.empty_like(order)
        inv[order] = np.arange(order.size)
        xs = np.ascontiguousarray(X[order])
        del X
        kinds = np.concatenate([P.kind, halo_i[:, 1]])[order]
        own_fluid = np.flatnonzero(P.kind == FLUID)
        own_wall = np.flatnonzero(P.kind == WALL)
        targets = np.concatenate([inv[own_fluid], inv[own_wall]])
        cells = cell[order]
        del cell
        nbr_start, nbr = self._lists(xs, kinds, cells, cell_start, targets, grid)
        wall_wall_start = wall_wall = None
        if num.wall_wall_lists:
            wall_wall_start, wall_wall = self._lists(xs, kinds, cells, cell_start,
                                                     inv[own_wall], grid, walls_list_walls=True)
        del xs, cells, cell_start, targets
        halo.place(send_pos=inv[idx], recv_pos=inv[n_own:])
        return Neighbourhood(
            halo=halo, n_rows=order.size, own_pos=inv[:n_own], own_fluid=own_fluid,
            own_wall=own_wall, fluid_t=inv[own_fluid], wall_t=inv[own_wall],
            nbr_start=nbr_start, nbr=nbr, kinds=kinds,
            ms=np.concatenate([P.m, halo_f[:, d]])[order],
            mus=np.concatenate([P.mu, halo_f[:, d + 1]])[order],
            phases=np.ascontiguousarray(np.concatenate([P.phase, halo_i[:, 3]])[order]),
            wall_rho0=P.rho0[own_wall], wall_c2=P.c2[own_wall], wall_u=P.wall_u[own_wall],
            wall_wall_start=wall_wall_start, wall_wall=wall_wall)

    def _lists(self, xs: np.ndarray, kinds: np.ndarray, cells: np.ndarray,
               cell_start: np.ndarray, targets: np.ndarray, grid: CellGrid,
               walls_list_walls: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """nbr_start (int64) and nbr (`index_dtype(rows)`, exactly the entries needed)."""
        num = self.num
        cutoff = num.cutoff + num.list_skin
        slot = "_wall_wall_capacity" if walls_list_walls else "_capacity"
        if getattr(self, slot) == 0:
            per = int(1.5 * (2 * cutoff / num.dx + 1) ** num.dim) + 8
            setattr(self, slot, max(1024, targets.size * per))
        dtype = index_dtype(xs.shape[0])
        while True:
            capacity = getattr(self, slot)
            nbr_start = np.empty(targets.size + 1, dtype=np.int64)
            nbr = np.empty(capacity, dtype=dtype)
            needed = build_neighbour_lists(xs, kinds, cells, cell_start, grid.rows, grid.span,
                                           targets, cutoff, nbr_start, nbr, walls_list_walls)
            if needed <= capacity:
                # the capacity's untouched tail is given back in place (realloc), not copied
                nbr.resize(needed, refcheck=False)
                return nbr_start, nbr
            setattr(self, slot, int(needed * 1.2) + 1024)


def index_dtype(rows: int) -> type:
    """The narrowest of int32 / int64 that indexes `rows` rows: the lists are most of the
    memory a particle costs, and the pair loops read them as indices only."""
    return np.int32 if rows <= np.iinfo(np.int32).max else np.int64
