"""Positions in a box with periodic axes: wrapping into the box with the integer image kept,
and k-d trees that measure minimum-image distances (clusters.py, euler.py)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from dsph.domain import Domain


def periodic_lengths(domain: Domain) -> np.ndarray:
    """Period along each axis, 0 along walled axes (so that K L is 0 there)."""
    return np.where(domain.periodic, domain.length, 0.0)


def wrap_into_box(x: np.ndarray, domain: Domain) -> tuple[np.ndarray, np.ndarray]:
    """(x_w, K): x = x_w + K L with x_w in [lo, hi) along periodic axes; K = 0 (int64) and
    x_w = x along walled axes. A position inside the box keeps every bit."""
    xw = np.array(x, dtype=float)
    k = np.zeros(xw.shape, dtype=np.int64)
    for a in np.flatnonzero(domain.periodic):
        lo, hi, length = domain.lo[a], domain.hi[a], float(domain.length[a])
        ka = np.floor((xw[:, a] - lo) / length).astype(np.int64)
        col = xw[:, a] - ka * length
        up = col >= hi  # round-off of x - K L
        col[up] -= length
        ka[up] += 1
        down = col < lo
        col[down] += length
        ka[down] -= 1
        xw[:, a] = col
        k[:, a] = ka
    return xw, k


def periodic_tree(xw: np.ndarray, domain: Domain, reach: float
                  ) -> tuple[cKDTree, np.ndarray, np.ndarray]:
    """k-d tree of wrapped positions, periodic along the periodic axes (minimum image). Along
    walled axes the tree's box spans three times the domain (and the points) plus `reach`
    either side, so that no distance between points of that span wraps. Returns the tree,
    the origin subtracted from the positions and the tree's box (query points go through
    `into_tree_box(q - origin, box, periodic)`)."""
    periodic = np.asarray(domain.periodic)
    length = np.asarray(domain.length, dtype=float)
    short = periodic & (length < 2.0 * reach)
    if short.any():
        a = int(np.flatnonzero(short)[0])
        raise ValueError(f"the period {length[a]:g} along axis {a} is shorter than twice the "
                         f"reach {reach:g}: minimum images are not unique")
    lo, hi = np.asarray(domain.lo, dtype=float), np.asarray(domain.hi, dtype=float)
    if len(xw):
        lo, hi = np.minimum(lo, xw.min(axis=0)), np.maximum(hi, xw.max(axis=0))
    origin = np.where(periodic, np.asarray(domain.lo, dtype=float), lo - reach)
    size = np.where(periodic, length, 3.0 * (hi - lo + 2.0 * reach))
    data = into_tree_box(xw - origin, size, periodic)
    return cKDTree(data, boxsize=size), origin, size


def into_tree_box(p: np.ndarray, size: np.ndarray, periodic: np.ndarray) -> np.ndarray:
    """Coordinates in [0, size) along periodic axes (x_w - lo may round to the period)."""
    p = p.copy()
    for a in np.flatnonzero(periodic):
        col = p[:, a]
        col[col >= size[a]] -= size[a]
        col[col < 0.0] += size[a]
    return p
