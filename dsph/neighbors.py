"""Cell-linked list and neighbour lists (numba).

Cells form a Cartesian grid of edge (list radius) / reach whose cell boundaries are the same on
every rank (a rank's grid is a window of one global grid, with `reach` empty padding layers on
every side); a particle's neighbours lie in the (2 reach + 1)^dim cells around its own. Inside a
cell, particles are ordered by (global id, periodic-image code). The neighbours of a particle are
therefore visited in an order that does not depend on how the domain is decomposed, which is what
makes one-rank and many-rank runs bit-identical.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dsph.kinds import FLUID


def stencil_offsets(ncell: np.ndarray, reach: int = 1) -> np.ndarray:
    """Linear index offsets of the (2 reach + 1)^dim cells around a cell (fixed,
    decomposition-free order: axis 0 fastest, so every 2 reach + 1 consecutive offsets are
    one row of adjacent cells)."""
    dim = len(ncell)
    strides = np.ones(dim, dtype=np.int64)
    for a in range(1, dim):
        strides[a] = strides[a - 1] * ncell[a - 1]
    offsets = []
    for combo in np.ndindex(*(2 * reach + 1,) * dim):
        offsets.append(sum((c - reach) * s for c, s in zip(combo[::-1], strides,
                                                            strict=True)))
    return np.array(offsets, dtype=np.int64)


@numba.njit(cache=True, error_model="numpy")
def bin_particles(x, origin, inv_cell, first_cell, ncell, reach):
    """Local linear cell index of each particle; second value: first particle off the grid (in
    the `reach` padding layers or beyond) or -1.

    The global cell index floor((x - origin) / cell) is computed from global constants and the
    local window subtracted as an integer, so that the binning is identical on every rank.
    """
    n, dim = x.shape
    cell = np.empty(n, dtype=np.int64)
    bad = -1
    for i in range(n):
        c = 0
        stride = 1
        for a in range(dim):
            k = np.int64(math.floor((x[i, a] - origin[a]) * inv_cell)) - first_cell[a]
            if k < reach or k > ncell[a] - 1 - reach:
                if bad < 0:
                    bad = i
                k = reach
            c += k * stride
            stride *= ncell[a]
        cell[i] = c
    return cell, bad


@numba.njit(cache=True, error_model="numpy")
def sort_into_cells(cell, key_id, key_image, ncells_total):
    """Counting sort by cell, then by (id, image) inside each cell. Returns (order, cell_start)."""
    n = cell.size
    start = np.zeros(ncells_total + 1, dtype=np.int64)
    for i in range(n):
        start[cell[i] + 1] += 1
    for c in range(ncells_total):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1
    for c in range(ncells_total):
        lo = start[c]
        hi = start[c + 1]
        for k in range(lo + 1, hi):
            cur = order[k]
            m = k - 1
            while m >= lo and (
                key_id[order[m]] > key_id[cur]
                or (key_id[order[m]] == key_id[cur] and key_image[order[m]] > key_image[cur])
            ):
                order[m + 1] = order[m]
                m -= 1
            order[m + 1] = cur
    return order, start


@numba.njit(cache=True, error_model="numpy")
def build_neighbour_lists(x, kind, cell, cell_start, rows, span, targets, cutoff, nbr_start,
                          nbr, walls_list_walls=False):
    """Neighbour lists (CSR) of `targets` within `cutoff`, in cell-sorted index space.

    The stencil is walked as rows of `span` cells consecutive along axis 0 (`rows`: offset of
    each row's first cell): their particles are one contiguous range of the cell-sorted
    arrays, visited in the order of the full stencil. Fluid targets list every neighbour;
    wall targets list fluid neighbours only (all the wall extrapolation needs), or with
    walls_list_walls wall neighbours only (the ghosts' colour gradients of
    physics/wetting.py, a list of their own). A particle is
    not its own neighbour. Returns the number of pairs found: if it exceeds nbr.size the
    lists are incomplete and the caller retries larger.
    """
    n_t = targets.size
    three = x.shape[1] == 3
    rc2 = cutoff * cutoff
    cap = nbr.size
    count = 0
    nbr_start[0] = 0
    for t in range(n_t):
        i = targets[t]
        fluid_target = kind[i] == FLUID
        xi0, xi1 = x[i, 0], x[i, 1]
        xi2 = x[i, 2] if three else 0.0
        c = cell[i]
        for s in range(rows.size):
            cc = c + rows[s]
            for k in range(cell_start[cc], cell_start[cc + span]):
                if k == i:
                    continue
                if not fluid_target and (kind[k] == FLUID) == walls_list_walls:
                    continue
                d0 = xi0 - x[k, 0]
                d1 = xi1 - x[k, 1]
                d2 = xi2 - x[k, 2] if three else 0.0
                if d0 * d0 + d1 * d1 + d2 * d2 < rc2:
                    if count < cap:
                        nbr[count] = k
                    count += 1
        nbr_start[t + 1] = count
    return count
