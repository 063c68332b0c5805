"""Random packings of polydisperse, non-overlapping grains: discs (2D, fibres seen end-on,
thesis §5.2 and §6.2.2) or spheres (3D), in a box periodic along some axes and bounded by open
faces along the others (the drainage sample of §6.2.2, Fig. 6.1: periodic along e2 (and e3),
bounded along e1 by the reservoirs).

Algorithm, seeded and repeatable:
  1. diameters from a normal distribution (mean, standard deviation; non-positive draws are
     redrawn), either `count` of them or drawn until the solid volume reaches
     (1 - phi) V; with a target porosity all diameters are then shifted by one common
     amount so that the porosity is exact (drawing until: by less than one grain's worth;
     with a count: the mean then follows from count and porosity, the standard deviation
     stays the one asked for);
  2. centres uniformly at random, along a bounded axis inside [r_i + g_f, L - r_i - g_f]
     (radius r_i, face gap g_f);
  2b. spreading (with a `shell` s >= g): for a number of sweeps, every pair whose surfaces
     are closer than s is pushed apart by a small fraction of the missing distance, a
     gradient descent of soft overlapping shells of width s/2 towards their balance. When
     the shells cannot all fit, the balance spaces the grains evenly, so the pore throats
     (`dsph.analysis.throats`) are distributed normally around their mean, as §6.2.2
     reports of its event-driven packings, instead of piling up at the gap;
  3. separation: every pair whose surfaces are closer than the gap g is pushed apart along
     the line of centres, each grain by half the missing distance (slightly over-relaxed),
     with minimum images along the periodic axes; grains are put back into their range
     along the bounded axes after every sweep; repeated until no pair violates the gap.
     This soft-grain relaxation reaches area fractions beyond random sequential addition's
     jamming limit (0.547 in 2D), which the Narvaez domain (0.3627 solid, gap r/2, i.e.
     0.567 with the gap) needs; without spreading, many pairs end at exactly the gap.
The thesis generated its packings by event-driven dynamics (Donev et al.); the presets that
imitate them are `dsph.geometry.fibres.DRAINAGE`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.optimize import brentq
from scipy.spatial import cKDTree

from dsph.geometry.microstructure import GeometryError, Microstructure


def ball_volume(diameters: np.ndarray, dim: int) -> np.ndarray:
    """Area (2D) or volume (3D) of grains of the given diameters."""
    if dim == 2:
        return np.pi * np.asarray(diameters) ** 2 / 4.0
    if dim == 3:
        return np.pi * np.asarray(diameters) ** 3 / 6.0
    raise GeometryError(f"grains are discs (dim = 2) or spheres (dim = 3), not dim = {dim}")


def _periodic_mask(box: Sequence[float], periodic: Sequence[bool] | None) -> np.ndarray:
    if periodic is None:
        return np.ones(len(box), dtype=bool)
    if len(periodic) != len(box):
        raise GeometryError(f"periodic has {len(periodic)} entries for a {len(box)}D box; "
                            f"give one per axis")
    return np.asarray(periodic, dtype=bool)


def wrap(x: np.ndarray, box: np.ndarray) -> np.ndarray:
    """x mod box in [0, box): np.mod rounds a tiny negative x up to box itself, which
    cKDTree's periodic box refuses."""
    out = np.mod(x, box)
    return np.where(out >= box, 0.0, out)


def minimum_image(sep: np.ndarray, box: np.ndarray, periodic: np.ndarray) -> np.ndarray:
    """Separations folded to their nearest image along the periodic axes only."""
    return sep - np.where(periodic, box * np.round(sep / box), 0.0)


class GrainPacking(Microstructure):
    """Grains (centres, diameters) in the box [0, L_1) x ... x [0, L_dim), periodic along the
    axes flagged in `periodic` (default all). Along a bounded axis every grain lies inside
    [0, L]; the faces there are open (no wall: fluid is on both sides), so the signed
    distance is that to the grains alone."""

    length_scale_name = "D"

    def __init__(self, centres: np.ndarray, diameters: np.ndarray, box: Sequence[float],
                 periodic: Sequence[bool] | None = None) -> None:
        self.centres = np.asarray(centres, dtype=float)
        self.diameters = np.asarray(diameters, dtype=float)
        self.box = tuple(float(b) for b in box)
        dim = len(self.box)
        mask = _periodic_mask(self.box, periodic)
        if self.centres.shape != (len(self.diameters), dim):
            raise GeometryError(f"centres have shape {self.centres.shape}; give one row of "
                                f"{dim} coordinates per diameter ({len(self.diameters)})")
        self.lo = (0.0,) * dim
        self.hi = self.box
        self.sample_lo, self.sample_hi = self.lo, self.hi
        self.periodic = tuple(bool(p) for p in mask)
        self._check_inside_faces(mask)
        self.porosity = 1.0 - float(np.sum(ball_volume(self.diameters, dim))) / math.prod(
            self.box)
        self.length_scale = float(np.mean(self.diameters))
        if self.porosity <= 0.0:
            raise GeometryError("the grains fill the whole box: no pore space")
        self._L = np.asarray(self.box)
        self._mask = mask
        self._boxsize = np.where(mask, self._L, 0.0)  # cKDTree: 0 = not periodic
        self._tree = cKDTree(self._wrap(self.centres), boxsize=self._boxsize)
        self._reach = float(self.diameters.max())

    def _check_inside_faces(self, mask: np.ndarray) -> None:
        r = 0.5 * self.diameters[:, None]
        bounded = ~mask
        out = bounded & ((self.centres - r < 0.0) | (self.centres + r > np.asarray(self.box)))
        if out.any():
            i, a = np.argwhere(out)[0]
            raise GeometryError(f"grain {i} (centre {self.centres[i].tolist()}, diameter "
                                f"{self.diameters[i]:g}) crosses a face of the bounded axis "
                                f"e{a + 1}; move it inside [0, {self.box[a]:g}]")

    def _wrap(self, x: np.ndarray) -> np.ndarray:
        return np.where(self._mask, wrap(x, self._L), x)

    def signed_distance(self, x: np.ndarray, depth: float = math.inf) -> np.ndarray:
        """Minimum over grains of |x - c| - D/2 (minimum image along periodic axes). Only
        grains whose centre is closer than (nearest centre distance - its radius + largest
        radius) can hold the nearest surface; the k nearest centres cover them almost
        always, and the few points where they might not are searched exhaustively."""
        pts = self._wrap(np.asarray(x, dtype=float))
        k = min(len(self.centres), 16)
        dist, idx = self._tree.query(pts, k=k)
        dist, idx = dist.reshape(len(pts), k), idx.reshape(len(pts), k)
        out = (dist - 0.5 * self.diameters[idx]).min(axis=1)
        bound = dist[:, 0] - 0.5 * self.diameters[idx[:, 0]] + 0.5 * self._reach
        for i in np.flatnonzero((dist[:, -1] < bound) & (k < len(self.centres))):
            js = self._tree.query_ball_point(pts[i], bound[i])
            d = minimum_image(pts[i] - self.centres[js], self._L, self._mask)
            out[i] = np.min(np.sqrt(np.einsum("ij,ij->i", d, d)) - 0.5 * self.diameters[js])
        return out

    def gaps(self) -> np.ndarray:
        """Surface-to-surface distances of all pairs closer than three largest diameters."""
        if len(self.centres) < 2:
            return np.empty(0)
        periodic_sides = self._L[self._mask]
        radius = 3.0 * self._reach
        if periodic_sides.size:
            radius = min(radius, 0.49 * float(periodic_sides.min()))
        pairs = self._tree.query_pairs(radius, output_type="ndarray")
        if pairs.size == 0:
            return np.array([radius - self._reach])  # a lower bound: no two centres closer
        d = minimum_image(self.centres[pairs[:, 0]] - self.centres[pairs[:, 1]], self._L,
                          self._mask)
        return (np.sqrt(np.einsum("ij,ij->i", d, d))
                - 0.5 * (self.diameters[pairs[:, 0]] + self.diameters[pairs[:, 1]]))

    def min_gap(self) -> float:
        """Smallest surface-to-surface distance between two grains."""
        g = self.gaps()
        return float(g.min()) if g.size else math.inf

    def face_gap(self) -> float:
        """Smallest distance from a grain surface to a face of a bounded axis (inf if every
        axis is periodic)."""
        bounded = ~self._mask
        if not bounded.any() or len(self.diameters) == 0:
            return math.inf
        r = 0.5 * self.diameters[:, None]
        c = self.centres[:, bounded]
        return float(min((c - r).min(), (self._L[bounded] - c - r).min()))

    def describe(self) -> dict[str, float | str]:
        out = {"porosity": self.porosity, "D_mean": self.length_scale,
               "D_std": float(np.std(self.diameters)), "count": len(self.diameters),
               "box": list(self.box), "min_gap": self.min_gap()}
        if not all(self.periodic):
            out["periodic"] = list(self.periodic)
            out["face_gap"] = self.face_gap()
        return out


def draw_diameters(rng: np.random.Generator, mean: float | None, std: float, dim: int,
                   count: int | None, porosity: float | None, volume: float) -> np.ndarray:
    """Step 1 of the module docstring: `count` diameters, or drawn until the solid volume
    (1 - porosity) volume is reached; with a porosity, shifted together to hit it exactly."""
    if count is None and porosity is None:
        raise GeometryError("give a target porosity or a grain count")
    if (mean is None or mean <= 0.0) and (count is None or porosity is None or std > 0.0):
        raise GeometryError(f"mean diameter {mean}: give a positive one (only count and "
                            f"porosity with a zero standard deviation fix it)")
    if count is not None and count < 1:
        raise GeometryError(f"count = {count}: a packing needs at least one grain")
    if porosity is not None and not 0.0 < porosity < 1.0:
        raise GeometryError(f"porosity = {porosity:g} is outside (0, 1)")
    if std < 0.0:
        raise GeometryError(f"diameter_std = {std:g} is negative")
    if porosity is not None and std == 0.0:
        n = count if count is not None else max(1, round(
            (1.0 - porosity) * volume / float(ball_volume(np.array(mean), dim))))
        # written as the fixed-diameter formula, so equal fibres keep their former bits
        if dim == 2:
            return np.full(n, math.sqrt(4.0 * (1.0 - porosity) * volume / (math.pi * n)))
        return np.full(n, (6.0 * (1.0 - porosity) * volume / (math.pi * n)) ** (1.0 / 3.0))

    def draw(n: int) -> np.ndarray:
        if std == 0.0:
            return np.full(n, mean)
        out = rng.normal(mean, std, n)
        while np.any(bad := out <= 0.0):
            out[bad] = rng.normal(mean, std, int(bad.sum()))
        return out

    if porosity is None:
        return draw(count)
    target = (1.0 - porosity) * volume
    if count is not None:
        return _shift_to_volume(draw(count), target, dim)
    d = draw(max(1, int(target / float(ball_volume(np.array(mean), dim)))))
    while ball_volume(d, dim).sum() < target:
        d = np.append(d, draw(1))
    # the first grain that reaches the target is the last one kept
    d = d[: int(np.searchsorted(np.cumsum(ball_volume(d, dim)), target)) + 1]
    return _shift_to_volume(d, target, dim)


def _shift_to_volume(d: np.ndarray, target: float, dim: int) -> np.ndarray:
    """d + delta with the solid volume `target`: a common shift keeps the standard deviation
    that was asked for (the mean follows from count and porosity)."""
    def excess(delta: float) -> float:
        return float(ball_volume(d + delta, dim).sum()) - target

    lo = -float(d.min())
    if excess(lo) >= 0.0:
        raise GeometryError(f"{len(d)} grains with the standard deviation {np.std(d):g} "
                            f"cannot be that small: the porosity needs a smaller grain than "
                            f"zero; lower diameter_std or the count")
    hi = float(d.mean())
    while excess(hi) <= 0.0:
        hi *= 2.0
    return d + brentq(excess, lo, hi, xtol=1e-15 * float(d.mean()), rtol=1e-15)


def random_grains(box: Sequence[float], mean_diameter: float | None, *,
                  porosity: float | None = None, count: int | None = None,
                  diameter_std: float = 0.0, min_gap: float = 0.0,
                  face_gap: float | None = None, shell: float | None = None,
                  spread_sweeps: int = 2000, periodic: Sequence[bool] | None = None,
                  seed: int = 0, max_sweeps: int = 20000) -> GrainPacking:
    """Random packing of discs (2D box) or spheres (3D box), algorithm in the module
    docstring. `face_gap` (default: min_gap) is the smallest distance from a grain to a face
    of a bounded axis; `shell` (>= min_gap, default none) the range of the soft repulsion
    that spreads the grains evenly for `spread_sweeps` sweeps before the gap is enforced."""
    L = np.asarray(box, dtype=float)
    dim = len(L)
    mask = _periodic_mask(box, periodic)
    if mask.all() and face_gap is not None:
        raise GeometryError("face_gap: every axis is periodic, so there are no faces; "
                            "remove face_gap or make an axis bounded")
    if min_gap < 0.0 or (face_gap is not None and face_gap < 0.0):
        raise GeometryError("min_gap and face_gap must be >= 0")
    if shell is not None and shell < min_gap:
        raise GeometryError(f"shell = {shell:g} is below min_gap = {min_gap:g}; the soft "
                            f"shell must reach at least as far as the gap")
    g_face = min_gap if face_gap is None else face_gap
    rng = np.random.default_rng(seed)
    d = draw_diameters(rng, mean_diameter, diameter_std, dim, count, porosity,
                       float(np.prod(L)))
    lo, hi = _ranges(d, L, mask, g_face)
    x = lo + rng.random((len(d), dim)) * (hi - lo)
    if len(d) > 1:
        if shell is not None:
            x = _relax(x, d, L, mask, lo, hi, shell, 0.2 / dim, spread_sweeps, False)
        x = _relax(x, d, L, mask, lo, hi, min_gap, SEPARATION_STEP, max_sweeps, True)
    return GrainPacking(x, d, box, periodic=mask)


def _ranges(d: np.ndarray, L: np.ndarray, periodic: np.ndarray, g_face: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """Where each centre may lie: [0, L) along periodic axes, [r + g_f, L - r - g_f] along
    bounded ones."""
    inset = np.where(periodic, 0.0, 0.5 * d[:, None] + g_face)
    lo, hi = inset, L - inset
    if np.any(hi < lo):
        a = int(np.flatnonzero(np.any(hi < lo, axis=0))[0])
        raise GeometryError(f"a grain of diameter {d.max():g} with the face gap {g_face:g} "
                            f"does not fit across L = {L[a]:g} along e{a + 1}; lower the "
                            f"diameter or the face gap")
    return lo, hi


#: each grain of a pair moves by this fraction of the missing distance when separating: half,
#: slightly over-relaxed (the spreading steps are smaller: many overlaps act on each grain
#: there, and a larger step would oscillate instead of settling)
SEPARATION_STEP = 0.5 * 1.05


def _relax(x: np.ndarray, d: np.ndarray, L: np.ndarray, periodic: np.ndarray,
           lo: np.ndarray, hi: np.ndarray, gap: float, step: float, sweeps: int,
           separate: bool) -> np.ndarray:
    """Step 3 (separate, gap = min_gap: until no pair is closer than the gap) or step 2b
    (spreading, gap = shell: a fixed number of sweeps towards the soft shells' balance)."""
    reach = float(d.max()) + gap
    boxsize = np.where(periodic, L, 0.0)
    for _ in range(sweeps):
        x = np.where(periodic, x, np.clip(x, lo, hi))  # back into range
        inside = np.where(periodic, wrap(x, L), x)
        tree = cKDTree(inside, boxsize=boxsize)
        pairs = tree.query_pairs(reach, output_type="ndarray")
        if pairs.size == 0:
            return inside
        i, j = pairs[:, 0], pairs[:, 1]
        sep = minimum_image(x[i] - x[j], L, periodic)
        dist = np.sqrt(np.einsum("ij,ij->i", sep, sep))
        need = 0.5 * (d[i] + d[j]) + gap
        short = dist < need
        if not short.any():
            return inside
        i, j, sep, dist, need = i[short], j[short], sep[short], dist[short], need[short]
        unit = sep / np.maximum(dist, 1e-300)[:, None]
        # a hair beyond the gap, so round-off never leaves a pair just inside it
        push = (step * (need * (1.0 + 1e-9) - dist))[:, None] * unit
        dx = np.zeros_like(x)
        np.add.at(dx, i, push)
        np.add.at(dx, j, -push)
        x = x + dx
        if not separate and np.abs(dx).max() < 1e-6 * float(d.mean()):
            break  # the soft shells balance: further sweeps change nothing
    if not separate:
        return np.where(periodic, wrap(x, L), np.clip(x, lo, hi))
    raise GeometryError(f"could not separate {len(d)} grains to the minimum gap {gap:g} in "
                        f"{sweeps} sweeps: the packing is too dense for this gap; lower "
                        f"min_gap or the solid fraction")


def save_packing(packing: GrainPacking, path: str | Path) -> None:
    """Write centres, diameters, box and periodic flags to an .npz file."""
    np.savez(path, centres=packing.centres, diameters=packing.diameters,
             box=np.asarray(packing.box), periodic=np.asarray(packing.periodic))


def load_packing(path: str | Path) -> GrainPacking:
    """Read a packing written by save_packing (or any .npz with the same four arrays)."""
    with np.load(path) as f:
        missing = [k for k in ("centres", "diameters", "box", "periodic") if k not in f]
        if missing:
            raise GeometryError(f"{path}: not a packing file, it lacks {', '.join(missing)}; "
                                f"write one with dsph.geometry.packing.save_packing")
        return GrainPacking(f["centres"], f["diameters"], tuple(f["box"]),
                            tuple(bool(p) for p in f["periodic"]))
