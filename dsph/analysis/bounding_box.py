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

import numba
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
    pts = np.ascontiguousarray(points, dtype=np.float64)
    hull = _convex_hull_2d(pts)
    if len(hull) < 3:
        raise ValueError("the points of a bounding box must span the plane")
    angle, lo_a, hi_a, lo_c, hi_c, _ = _min_rectangle(pts, hull)
    return _rectangle(angle, np.array([lo_a, lo_c]), np.array([hi_a, hi_c]))


def min_volume_box(points: np.ndarray) -> OrientedBox:
    """Smallest box enclosing points (m, 3) that span space with one face flush with a face
    of their convex hull (see the module docstring)."""
    hull = ConvexHull(points)
    pts = np.ascontiguousarray(points[hull.vertices], dtype=np.float64)
    normals = _distinct_directions(hull.equations[:, :3])
    f, angle, lo_a, hi_a, lo_c, hi_c, h_lo, h_hi = _best_face_box(pts, normals)
    n = normals[f]
    u, v = _plane_basis(n)
    rect = _rectangle(angle, np.array([lo_a, lo_c]), np.array([hi_a, hi_c]))
    return OrientedBox(
        centre=0.5 * (h_lo + h_hi) * n + rect.centre[0] * u + rect.centre[1] * v,
        axes=np.stack([n, rect.axes[0, 0] * u + rect.axes[0, 1] * v,
                       rect.axes[1, 0] * u + rect.axes[1, 1] * v]),
        half=np.array([0.5 * (h_hi - h_lo), *rect.half]))


def _rectangle(angle: float, lo: np.ndarray, hi: np.ndarray) -> OrientedBox:
    """The rectangle [lo, hi] in the frame rotated by angle."""
    axes = np.array([[np.cos(angle), np.sin(angle)], [-np.sin(angle), np.cos(angle)]])
    return OrientedBox(centre=(0.5 * (lo + hi)) @ axes, axes=axes, half=0.5 * (hi - lo))


def _distinct_directions(normals: np.ndarray) -> np.ndarray:
    """Unit normals up to sign (first clearly nonzero component positive), rounded and
    deduplicated, in lexicographic order."""
    n = normals / np.linalg.norm(normals, axis=1)[:, None]
    first = np.argmax(np.abs(n) > 1e-6, axis=1)
    sign = np.sign(n[np.arange(len(n)), first])
    n = np.round(n * sign[:, None], ANGLE_DIGITS) + 0.0  # + 0.0: no negative zeros
    n = np.unique(n, axis=0)
    return np.ascontiguousarray(n / np.linalg.norm(n, axis=1)[:, None])


def _plane_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.empty(3), np.empty(3)
    _plane_basis_into(n, u, v)
    return u, v


# Kernels (numba: a 3D box measures a rectangle for each of tens to hundreds of hull faces).

@numba.njit(cache=True)
def _plane_basis_into(n, u, v):
    """Two unit vectors spanning the plane normal to n, from the axis least aligned with n."""
    k = 0
    for a in range(1, 3):
        if abs(n[a]) < abs(n[k]):
            k = a
    e = np.zeros(3)
    e[k] = 1.0
    u[0] = n[1] * e[2] - n[2] * e[1]
    u[1] = n[2] * e[0] - n[0] * e[2]
    u[2] = n[0] * e[1] - n[1] * e[0]
    norm = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    for a in range(3):
        u[a] /= norm
    v[0] = n[1] * u[2] - n[2] * u[1]
    v[1] = n[2] * u[0] - n[0] * u[2]
    v[2] = n[0] * u[1] - n[1] * u[0]


@numba.njit(cache=True)
def _turn(p, a, b, c):
    return (p[b, 0] - p[a, 0]) * (p[c, 1] - p[a, 1]) - (p[b, 1] - p[a, 1]) * (p[c, 0] - p[a, 0])


@numba.njit(cache=True)
def _convex_hull_2d(p):
    """Vertices of the convex hull of p (m, 2), counter-clockwise from the lowest (x, y),
    collinear points left out (Andrew's monotone chain): the same for the same point set in
    any order."""
    m = p.shape[0]
    by_y = np.argsort(p[:, 1], kind="mergesort")
    order = by_y[np.argsort(p[by_y, 0], kind="mergesort")]
    hull = np.empty(2 * m + 1, dtype=np.int64)
    k = 0
    for i in range(m):
        while k >= 2 and _turn(p, hull[k - 2], hull[k - 1], order[i]) <= 0.0:
            k -= 1
        hull[k] = order[i]
        k += 1
    lower = k + 1
    for i in range(m - 2, -1, -1):
        while k >= lower and _turn(p, hull[k - 2], hull[k - 1], order[i]) <= 0.0:
            k -= 1
        hull[k] = order[i]
        k += 1
    return hull[:max(k - 1, 1)]


@numba.njit(cache=True)
def _min_rectangle(p, hull):
    """(angle, lo and hi along the angle's direction, lo and hi across it, area) of the
    smallest rectangle aligned with an edge of the hull. Angles are taken modulo pi/2 and
    rounded (ANGLE_DIGITS), so that an axis-aligned edge gives 0 whatever its round-off; of
    areas within TIE of the smallest, the smallest angle wins."""
    h = hull.size
    quarter = 0.5 * np.pi
    scale = 10.0**ANGLE_DIGITS
    angles = np.empty(h)
    areas = np.empty(h)
    extents = np.empty((h, 4))
    for e in range(h):
        a, b = hull[e], hull[(e + 1) % h]
        t = np.arctan2(p[b, 1] - p[a, 1], p[b, 0] - p[a, 0])
        t = t - np.floor(t / quarter) * quarter
        if t > quarter - 1.0 / scale:
            t = 0.0
        t = np.rint(t * scale) / scale
        c, s = np.cos(t), np.sin(t)
        lo_a = lo_c = np.inf
        hi_a = hi_c = -np.inf
        for q in range(h):
            x, y = p[hull[q], 0], p[hull[q], 1]
            along, across = c * x + s * y, c * y - s * x
            lo_a, hi_a = min(lo_a, along), max(hi_a, along)
            lo_c, hi_c = min(lo_c, across), max(hi_c, across)
        angles[e] = t
        areas[e] = (hi_a - lo_a) * (hi_c - lo_c)
        extents[e, 0], extents[e, 1], extents[e, 2], extents[e, 3] = lo_a, hi_a, lo_c, hi_c
    smallest = areas.min()
    best = -1
    for e in range(h):
        if areas[e] <= smallest * (1.0 + TIE) and (best < 0 or angles[e] < angles[best]):
            best = e
    return (angles[best], extents[best, 0], extents[best, 1], extents[best, 2],
            extents[best, 3], areas[best])


@numba.njit(cache=True)
def _best_face_box(pts, normals):
    """(face, angle, lo/hi along, lo/hi across, lo/hi along the normal) of the smallest box
    with a face normal to one of normals (lexicographic order: of volumes within TIE of the
    smallest, the first normal wins)."""
    f_count = normals.shape[0]
    m = pts.shape[0]
    volumes = np.empty(f_count)
    rects = np.empty((f_count, 5))
    heights = np.empty((f_count, 2))
    u, v = np.empty(3), np.empty(3)
    proj = np.empty((m, 2))
    for f in range(f_count):
        n = normals[f]
        _plane_basis_into(n, u, v)
        h_lo, h_hi = np.inf, -np.inf
        for q in range(m):
            proj[q, 0] = pts[q, 0] * u[0] + pts[q, 1] * u[1] + pts[q, 2] * u[2]
            proj[q, 1] = pts[q, 0] * v[0] + pts[q, 1] * v[1] + pts[q, 2] * v[2]
            height = pts[q, 0] * n[0] + pts[q, 1] * n[1] + pts[q, 2] * n[2]
            h_lo, h_hi = min(h_lo, height), max(h_hi, height)
        angle, lo_a, hi_a, lo_c, hi_c, area = _min_rectangle(proj, _convex_hull_2d(proj))
        volumes[f] = area * (h_hi - h_lo)
        rects[f, 0], rects[f, 1], rects[f, 2], rects[f, 3], rects[f, 4] = (angle, lo_a, hi_a,
                                                                            lo_c, hi_c)
        heights[f, 0], heights[f, 1] = h_lo, h_hi
    smallest = volumes.min()
    best = 0
    while volumes[best] > smallest * (1.0 + TIE):
        best += 1
    return (best, rects[best, 0], rects[best, 1], rects[best, 2], rects[best, 3],
            rects[best, 4], heights[best, 0], heights[best, 1])
