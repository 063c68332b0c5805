"""Cartesian lattices of particles, generated slab by slab so no rank sees the whole system."""

from __future__ import annotations

import numpy as np


def lattice_in_slab(
    counts: tuple[int, ...], origin: tuple[float, ...], dx: float, axis: int,
    slab: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """Sites origin + (i + 1/2) dx of a counts[0] x counts[1] (x counts[2]) lattice whose
    coordinate along `axis` lies in [slab[0], slab[1]).

    Returns (global ids, positions). The id is the site's index in the whole lattice (C order),
    so it is the same whichever rank builds the site.
    """
    dim = len(counts)
    along = origin[axis] + (np.arange(counts[axis]) + 0.5) * dx
    keep = np.flatnonzero((along >= slab[0]) & (along < slab[1]))
    axes = [np.arange(c) for c in counts]
    axes[axis] = keep
    grids = np.meshgrid(*axes, indexing="ij")
    index = np.stack([g.ravel() for g in grids], axis=1)
    ids = np.ravel_multi_index(tuple(index.T), counts).astype(np.int64)
    pos = np.asarray(origin, dtype=float)[None, :dim] + (index + 0.5) * dx
    return ids, pos
