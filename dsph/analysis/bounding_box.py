"""Minimum bounding boxes of point sets: the box Omega^bbox of a cluster in the
classification (6.7) of §6.4.

- 2D: the minimum-area enclosing rectangle (Freeman & Shapira 1975): one of its sides is
  collinear with an edge of the convex hull, so the rectangle aligned with each hull edge is
  measured and the smallest kept (rotating the hull's edges).
- 3D: an oriented box with one face flush with a face of the convex hull: for each distinct
  hull-face normal, the points' extent along it times the minimum-area rectangle of their
  projection onto the face's plane; the smallest such box is kept. (The exact minimum box,
  O'Rourke 1985, may instead have two faces flush with hull edges; the face-flush box is within
  a few per cent of it on compact shapes and is what the classification needs: a region around
  the cluster that excludes the far-away fluid.)

Ties (a square, a lattice-aligned cluster) are broken the same way on every rank and in the
serial analysis: among boxes within a relative 1e-9 of the smallest, the one with the smallest
angle (2D) or the lexicographically smallest normal (3D).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

TIE = 1e-9  # relative difference of areas / volumes counted as a tie
ANGLE_DIGITS = 10  # edge angles and normals are compared after rounding to this many digits


@dataclass(frozen=True)
class OrientedBox:
    """centre (d,), axes (d, d) with one unit vector per row, half lengths (d,)."""

    centre: np.ndarray
    axes: np.ndarray
    half: np.ndarray

    @property
    def volume(self) -> float:
        return float(np.prod(2.0 * self.half))

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Mask of the points (m, d) inside the box, faces included."""
        local = (points - self.centre) @ self.axes.T
        return np.all(np.abs(local) <= self.half, axis=1)


def bounding_box(points: np.ndarray) -> OrientedBox:
    """The minimum bounding box of points (m, 2) or (m, 3) spanning the plane / space."""
    dim = points.shape[1]
    if dim == 2:
        return min_area_rectangle(points)
    if dim == 3:
        return min_volume_box(points)
    raise ValueError(f"bounding boxes are for 2 or 3 dimensions, not {dim}")


def min_area_rectangle(points: np.ndarray) -> OrientedBox:
    """Minimum-area rectangle enclosing points (m, 2) that span the plane (Freeman &
    Shapira): the best of the rectangles aligned with the convex hull's edges."""
    hull_pts = points[ConvexHull(points).vertices]
    edges = np.roll(hull_pts, -1, axis=0) - hull_pts
    # a rectangle at angle t is the one at t + pi/2: angles modulo pi/2, rounded, so that an
    # axis-aligned edge gives 0 on every rank whatever its round-off
    angles = np.mod(np.arctan2(edges[:, 1], edges[:, 0]), 0.5 * np.pi)
    angles[angles > 0.5 * np.pi - 10.0**-ANGLE_DIGITS] = 0.0
    angles = np.unique(np.round(angles, ANGLE_DIGITS))
    along = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (k, 2)
    across = np.stack([-np.sin(angles), np.cos(angles)], axis=1)
    pa, pc = hull_pts @ along.T, hull_pts @ across.T  # (m, k)
    area = np.ptp(pa, axis=0) * np.ptp(pc, axis=0)
    best = int(np.flatnonzero(area <= area.min() * (1.0 + TIE))[0])  # smallest angle of ties
    lo = np.array([pa[:, best].min(), pc[:, best].min()])
    hi = np.array([pa[:, best].max(), pc[:, best].max()])
    axes = np.stack([along[best], across[best]])
    mid = 0.5 * (lo + hi)
    return OrientedBox(centre=mid @ axes, axes=axes, half=0.5 * (hi - lo))


def min_volume_box(points: np.ndarray) -> OrientedBox:
    """Smallest box enclosing points (m, 3) that span space with one face flush with a face
    of their convex hull (see the module docstring)."""
    hull = ConvexHull(points)
    pts = points[hull.vertices]
    normals = _distinct_directions(hull.equations[:, :3])
    best: tuple[float, OrientedBox] | None = None
    for n in normals:  # lexicographic order: the first of tied boxes wins
        u, v = _plane_basis(n)
        rect = min_area_rectangle(np.stack([pts @ u, pts @ v], axis=1))
        height = pts @ n
        box = OrientedBox(
            centre=0.5 * (height.max() + height.min()) * n + rect.centre[0] * u
            + rect.centre[1] * v,
            axes=np.stack([n, rect.axes[0, 0] * u + rect.axes[0, 1] * v,
                           rect.axes[1, 0] * u + rect.axes[1, 1] * v]),
            half=np.array([0.5 * np.ptp(height), *rect.half]))
        if best is None or box.volume < best[0] * (1.0 - TIE):
            best = (box.volume, box)
    assert best is not None
    return best[1]


def _distinct_directions(normals: np.ndarray) -> np.ndarray:
    """Unit normals up to sign (first clearly nonzero component positive), rounded and
    deduplicated, in lexicographic order."""
    n = normals / np.linalg.norm(normals, axis=1)[:, None]
    first = np.argmax(np.abs(n) > 1e-6, axis=1)
    sign = np.sign(n[np.arange(len(n)), first])
    n = np.round(n * sign[:, None], ANGLE_DIGITS) + 0.0  # + 0.0: no negative zeros
    n = np.unique(n, axis=0)
    return n / np.linalg.norm(n, axis=1)[:, None]


def _plane_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane normal to n, from the axis least aligned with n."""
    e = np.zeros(3)
    e[int(np.argmin(np.abs(n)))] = 1.0
    u = np.cross(n, e)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)
