"""Pore-throat and grain-diameter statistics of a packing, thesis §6.2.2 and Table 6.1.

- Pore throats (§6.2.2, Fig. 6.2 left): the Delaunay triangulation of the grain centres (in
  3D its tetrahedra); the throat between two neighbouring grains is the length of the
  connecting Delaunay edge minus the two radii. The triangulation is taken over the centres
  and their images (periodic images across a periodic boundary, mirror images across the
  bounded faces X1 = 0 and L_W), so the triangles next to a boundary are the true ones and
  no long edge runs along a face; edges that cross the system boundaries (to an image) are
  excluded, as in the thesis.
- Histograms of throat sizes and grain diameters (Fig. 6.2 centre, right) fitted to
  G(x) = A exp(-(x - m)^2 / (2 v^2)) by least squares (scipy.optimize.curve_fit): m_N, v_N
  for the throats, m_F, v_F for the diameters; porosity phi = 1 - sum of grain volumes / V.
- Reference capillary pressure (§6.2.2): P_C^ref = 2 cos(Theta) sigma_wn / m_N, the pressure
  jump across a meniscus pinned between walls m_N apart (4.9).
The intrinsic permeability k_I of Table 6.1 needs a flow run (`dsph.cases.porous_flow`) and
is not computed here.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import curve_fit
from scipy.spatial import Delaunay

from dsph.geometry.packing import GrainPacking


@dataclass(frozen=True)
class Throats:
    """Pore throats of a packing: grain pairs (k, 2), their sizes (k,), and how many Delaunay
    edges were left out because they cross a boundary (to a periodic or mirror image)."""

    pairs: np.ndarray
    sizes: np.ndarray
    crossing: int


@dataclass(frozen=True)
class GaussianFit:
    """G(x) = amplitude exp(-(x - mean)^2 / (2 std^2)) fitted to a histogram."""

    amplitude: float
    mean: float
    std: float
    edges: np.ndarray
    counts: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return gaussian(np.asarray(x, dtype=float), self.amplitude, self.mean, self.std)


@dataclass(frozen=True)
class PackingStatistics:
    """Table 6.1's microstructure parameters (lengths in the packing's units)."""

    throats: Throats
    throat_fit: GaussianFit
    diameter_fit: GaussianFit
    porosity: float
    count: int

    @property
    def m_N(self) -> float:
        return self.throat_fit.mean

    @property
    def v_N(self) -> float:
        return self.throat_fit.std

    @property
    def m_F(self) -> float:
        return self.diameter_fit.mean

    @property
    def v_F(self) -> float:
        return self.diameter_fit.std

    def reference_capillary_pressure(self, sigma_wn: float, contact_angle: float) -> float:
        """P_C^ref = 2 cos(Theta) sigma_wn / m_N, contact angle in degrees."""
        return reference_capillary_pressure(self.m_N, sigma_wn, contact_angle)

    def table(self) -> dict[str, float]:
        return {"m_N": self.m_N, "v_N": self.v_N, "m_F": self.m_F, "v_F": self.v_F,
                "porosity": self.porosity, "count": self.count,
                "throats": len(self.throats.sizes)}


def gaussian(x: np.ndarray, amplitude: float, mean: float, std: float) -> np.ndarray:
    return amplitude * np.exp(-((x - mean) ** 2) / (2.0 * std**2))


def reference_capillary_pressure(m_N: float, sigma_wn: float, contact_angle: float) -> float:
    """P_C^ref = 2 cos(Theta) sigma_wn / m_N (§6.2.2), Theta in degrees."""
    if m_N <= 0.0:
        raise ValueError(f"m_N = {m_N:g}: the mean throat size must be positive")
    return 2.0 * math.cos(math.radians(contact_angle)) * sigma_wn / m_N


def _images(centres: np.ndarray, box: np.ndarray, periodic: np.ndarray) -> np.ndarray:
    """The centres followed by their images: shifted by -L and +L along each periodic axis,
    mirrored at both faces of each bounded axis (the grains themselves first, so indices
    < N are real). With the mirrors, the grains along a face are joined to their mirror
    images instead of to each other by long edges across the face's hollows."""
    copies = []
    for combo in itertools.product((0, -1, 1), repeat=len(box)):
        x = centres.copy()
        for a, k in enumerate(combo):
            if k and periodic[a]:
                x[:, a] += k * box[a]
            elif k:
                x[:, a] = -x[:, a] if k < 0 else 2.0 * box[a] - x[:, a]
        copies.append(x)
    return np.concatenate(copies)


def _simplex_edges(simplices: np.ndarray) -> np.ndarray:
    """Unique vertex pairs (i < j) of the simplices (triangles, tetrahedra or hull facets)."""
    k = simplices.shape[1]
    e = np.concatenate([simplices[:, [a, b]] for a, b in itertools.combinations(range(k), 2)])
    return np.unique(np.sort(e, axis=1), axis=0)


def throat_sizes(centres: np.ndarray, diameters: np.ndarray, box: Sequence[float],
                 periodic: Sequence[bool]) -> Throats:
    """Pore throats from the Delaunay triangulation of the centres (module docstring)."""
    c = np.asarray(centres, dtype=float)
    d = np.asarray(diameters, dtype=float)
    L, mask = np.asarray(box, dtype=float), np.asarray(periodic, dtype=bool)
    n, dim = c.shape
    if n < dim + 1:
        raise ValueError(f"{n} grains: a {dim}D Delaunay triangulation needs at least "
                         f"{dim + 1}")
    tri = Delaunay(_images(c, L, mask))
    edges = _simplex_edges(tri.simplices)
    inside = edges < n
    pairs = edges[inside.all(axis=1)]
    length = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
    sizes = length - 0.5 * (d[pairs[:, 0]] + d[pairs[:, 1]])
    return Throats(pairs, sizes, int(np.count_nonzero(inside.any(axis=1)
                                                      & ~inside.all(axis=1))))


def gaussian_fit(samples: np.ndarray, bins: int | str = "auto") -> GaussianFit:
    """Least-squares fit of A exp(-(x - m)^2 / (2 v^2)) to the histogram of the samples
    (numpy's bin rule `bins`), started from the samples' mean and standard deviation."""
    x = np.asarray(samples, dtype=float)
    if x.size < 5:
        raise ValueError(f"{x.size} samples: a histogram fit needs at least 5")
    counts, edges = np.histogram(x, bins=bins)
    if np.count_nonzero(counts) < 3:
        raise ValueError(f"the histogram has {np.count_nonzero(counts)} filled bins; a "
                         f"Gaussian needs at least 3: use more bins or more samples")
    mid = 0.5 * (edges[1:] + edges[:-1])
    p0 = (float(counts.max()), float(x.mean()), float(max(x.std(), edges[1] - edges[0])))
    try:
        (a, m, v), _ = curve_fit(gaussian, mid, counts.astype(float), p0=p0, maxfev=10000)
    except RuntimeError as err:
        raise ValueError(f"the Gaussian fit did not converge ({err}); try other bins") from None
    return GaussianFit(float(a), float(m), float(abs(v)), edges, counts)


def packing_statistics(packing: GrainPacking, bins: int | str = "auto") -> PackingStatistics:
    """m_N, v_N, m_F, v_F and porosity of a packing (Table 6.1 without k_I)."""
    t = throat_sizes(packing.centres, packing.diameters, packing.box, packing.periodic)
    return PackingStatistics(t, gaussian_fit(t.sizes, bins), gaussian_fit(packing.diameters,
                             bins), packing.porosity, len(packing.diameters))
