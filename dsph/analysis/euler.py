"""Euler characteristic of each phase, the topological measure users of other pore-scale codes
expect beside the interfacial areas of §6.2.3 (Minkowski functionals), and for §6.4's
question of how the trapped phase is connected.

- Voxelisation: the lattice of spacing dx over the box, voxel i covering
  [lo + i dx, lo + (i + 1) dx); each voxel takes the phase of the particle nearest to its
  centre (minimum image along periodic axes), or none when no particle is within `reach`
  (default 2 dx). Particles of an undisturbed lattice sit at the voxel centres.
- chi of a phase is that of the union of its closed voxels (closed squares / cubes) as a
  cubical complex: vertices - edges + faces (2D), - cubes (3D); along a periodic axis the
  complex lives on the torus, so nothing is counted twice. The closed complex makes voxels
  that touch at a corner connected: 8-connectivity of the phase, 4 of the rest in 2D, where
  chi = components - holes; 26 and 6 in 3D, where chi = components - tunnels + cavities. (The
  clusters of clusters.py connect 8 (2D) and 18 (3D) lattice neighbours.)
- Examples: a disc 1, an annulus 0, the rest of a doubly periodic box around a disc -1; a
  ball 1, a hollow sphere 2, a solid torus 0.
- In parallel each rank counts the cells of its voxel layers along the slab axis (a voxel
  belongs to the slab holding its centre), reading one layer below its own (`block_euler`):
  the sum over ranks is the serial count exactly.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from dsph.analysis.periodic import into_tree_box, periodic_tree, wrap_into_box
from dsph.domain import Domain

REACH = 2.0  # voxels with no particle within REACH dx are empty
EMPTY = -1


def voxel_counts(domain: Domain, dx: float) -> np.ndarray:
    """Voxels along each axis; the box must be a whole number of dx long."""
    n = np.asarray(domain.length, dtype=float) / dx
    whole = np.rint(n)
    bad = np.abs(n - whole) > 1e-6 * np.maximum(1.0, whole)
    if bad.any():
        a = int(np.flatnonzero(bad)[0])
        raise ValueError(f"the box is {n[a]:.6g} dx long along axis {a}: voxels of side dx "
                         f"need a whole number")
    return whole.astype(np.int64)


def voxel_centres(domain: Domain, dx: float, counts: np.ndarray, axis: int = 0,
                  first: int = 0, stop: int | None = None) -> np.ndarray:
    """Centres (*shape, dim) of the voxels, layers first..stop-1 along `axis` (all by
    default; layer indices may lie outside the box)."""
    stop = int(counts[axis]) if stop is None else stop
    ranges = [np.arange(first, stop) if a == axis else np.arange(counts[a])
              for a in range(domain.dim)]
    idx = np.stack(np.meshgrid(*ranges, indexing="ij"), axis=-1)
    return np.asarray(domain.lo, dtype=float) + (idx + 0.5) * dx


def nearest_phase(tree: cKDTree, phases: np.ndarray, points: np.ndarray, reach: float
                  ) -> np.ndarray:
    """Phase of the tree's point nearest to each of points (already in the tree's frame),
    EMPTY where none is within reach."""
    shape = points.shape[:-1]
    _, idx = tree.query(points.reshape(-1, points.shape[-1]), distance_upper_bound=reach)
    out = np.full(idx.shape, EMPTY, dtype=np.int64)
    found = idx < tree.n
    out[found] = phases[idx[found]]
    return out.reshape(shape)


def voxelise(x: np.ndarray, phase: np.ndarray, domain: Domain, dx: float,
             reach: float = REACH) -> np.ndarray:
    """Phase of every voxel of the box (nearest particle, minimum image)."""
    counts = voxel_counts(domain, dx)
    xw, _ = wrap_into_box(x, domain)
    tree, origin, size = periodic_tree(xw, domain, reach * dx)
    centres = voxel_centres(domain, dx, counts)
    flat = into_tree_box(centres.reshape(-1, domain.dim) - origin, size,
                          np.asarray(domain.periodic))
    return nearest_phase(tree, phase, flat.reshape(centres.shape), reach * dx)


def block_euler(block: np.ndarray, periodic: Sequence[bool], axis: int, top: bool) -> int:
    """chi of the closed voxels `block` (bool) counted on its own layers along `axis`:
    layer 0 along `axis` is the layer below them (read, not counted), each own layer counts
    its voxels' cells and the vertex layer below it, and with `top` also the vertex layer
    above the last one (the box's end along a walled axis). Along the other axes the block is
    the whole box (periodic: on the torus)."""
    chi = 0
    dim = block.ndim
    for thin in itertools.product((False, True), repeat=dim):
        cells = block
        for a in range(dim):
            cells = _cells_along(cells, a, thin[a], a == axis, periodic[a], top)
        chi += (-1) ** (dim - sum(thin)) * int(np.count_nonzero(cells))
    return chi


def _cells_along(v: np.ndarray, a: int, thin: bool, own_layers: bool, periodic: bool,
                 top: bool) -> np.ndarray:
    """Presence of the cells along axis a: a voxel extent (thin False) or a vertex position
    (thin True: present when either voxel beside it is)."""
    v = np.moveaxis(v, a, 0)
    if own_layers:
        own = v[1:]
        cells = own | v[:-1] if thin else own
        if thin and top and len(own):
            cells = np.concatenate([cells, own[-1:]])
    elif not thin:
        cells = v
    elif periodic:
        cells = v | np.roll(v, 1, axis=0)
    else:
        pad = np.zeros((1,) + v.shape[1:], dtype=bool)
        padded = np.concatenate([pad, v, pad])
        cells = padded[1:] | padded[:-1]
    return np.moveaxis(cells, 0, a)


def euler_characteristic(mask: np.ndarray, periodic: Sequence[bool]) -> int:
    """chi of the closed voxels of mask (the whole box)."""
    below = mask[-1:] if periodic[0] else np.zeros((1,) + mask.shape[1:], dtype=bool)
    return block_euler(np.concatenate([below, mask]), periodic, 0, top=not periodic[0])


def euler_characteristics(x: np.ndarray, phase: np.ndarray, domain: Domain, dx: float,
                          phases: Sequence[int] | None = None, reach: float = REACH
                          ) -> dict[int, int]:
    """chi of each phase (all the codes present by default) of the particles' voxelisation."""
    grid = voxelise(x, phase, domain, dx, reach)
    codes = np.unique(phase) if phases is None else phases
    return {int(p): euler_characteristic(grid == p, domain.periodic) for p in codes}


def slab_layers(face_lo: float, face_hi: float, lo: float, dx: float) -> tuple[int, int]:
    """Voxel layers [first, stop) whose centres lie in the slab [face_lo, face_hi)."""
    return (int(np.ceil((face_lo - lo) / dx - 0.5)), int(np.ceil((face_hi - lo) / dx - 0.5)))
