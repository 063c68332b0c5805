"""Sphere packings: periodic cubic lattices (thesis §4.3, Table 4.1) and random polydisperse
packings (`random_sphere_packing`, the 3D analogue of the drainage sample of §6.2.2).

Lattices: SC, BCC and FCC unit cells of side L with equal spheres of diameter D, and the
diameter that gives a requested porosity.

Porosity phi = V_f / L^3 with N_s spheres per cell (SC 1, BCC 2, FCC 4):

- non-consolidated (D up to the close-touching limit D_CTL):  phi = 1 - N_s pi/6 (D/L)^3.
  (Table 4.1 of the thesis prints the factors as 1/16, 1/8, 1/4; those do not give the SC
  touching porosity 1 - pi/6 = 0.476 that the thesis and every other source use, so the
  sphere volume pi D^3 / 6 is used here. The consolidated expressions below join these
  continuously at D_CTL, which checks both.)
- close-touching limits: SC D_CTL = L, BCC D_CTL = sqrt(3)/2 L, FCC D_CTL = L / sqrt(2);
- consolidated (overlapping spheres, Hwang), with d = D/L:
  SC   phi = 1 + pi [d^3/3 - 3 d^2/4 + 1/4]
  BCC  phi = 1 + pi [d^3 - sqrt(3) d^2 + sqrt(3)/4]
  FCC  phi = 1 + pi [8 d^3/3 - 10 sqrt(2) d^2/4 + 5 sqrt(2)/12],
  valid until the pore space falls apart (where the lens overlaps of third neighbours begin);
  the root finder stays inside that range.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from dsph.geometry.microstructure import GeometryError, Microstructure
from dsph.geometry.packing import GrainPacking, random_grains

LATTICES = ("sc", "bcc", "fcc")
SPHERES_PER_CELL = {"sc": 1, "bcc": 2, "fcc": 4}
CLOSE_TOUCHING = {"sc": 1.0, "bcc": math.sqrt(3.0) / 2.0, "fcc": 1.0 / math.sqrt(2.0)}
# largest d = D/L for which the consolidated expression holds (second neighbours touch)
CONSOLIDATED_LIMIT = {"sc": math.sqrt(2.0), "bcc": 1.0, "fcc": 1.0}


class PackingError(GeometryError):
    """A porosity or diameter this lattice cannot have."""


def porosity(lattice: str, d: float) -> float:
    """phi of a cubic cell with spheres of diameter d L (d = D / L)."""
    if d <= CLOSE_TOUCHING[lattice]:
        return 1.0 - SPHERES_PER_CELL[lattice] * math.pi / 6.0 * d**3
    if lattice == "sc":
        return 1.0 + math.pi * (d**3 / 3.0 - 0.75 * d**2 + 0.25)
    if lattice == "bcc":
        s3 = math.sqrt(3.0)
        return 1.0 + math.pi * (d**3 - s3 * d**2 + s3 / 4.0)
    s2 = math.sqrt(2.0)
    return 1.0 + math.pi * (8.0 / 3.0 * d**3 - 10.0 * s2 / 4.0 * d**2 + 5.0 * s2 / 12.0)


def porosity_range(lattice: str) -> tuple[float, float]:
    """(lowest, highest) porosity the expressions cover for this lattice."""
    return porosity(lattice, CONSOLIDATED_LIMIT[lattice]), 1.0


def diameter_for_porosity(lattice: str, phi: float) -> float:
    """d = D / L with porosity(lattice, d) = phi (porosity decreases monotonically in d)."""
    if lattice not in LATTICES:
        raise PackingError(f"unknown lattice {lattice!r}; choose one of {', '.join(LATTICES)}")
    lo, _ = porosity_range(lattice)
    if not lo < phi < 1.0:
        raise PackingError(f"a {lattice.upper()} packing has porosities between {lo:.4f} and "
                           f"1 (exclusive); {phi:g} is outside")
    return brentq(lambda d: porosity(lattice, d) - phi, 1e-12,
                  CONSOLIDATED_LIMIT[lattice], xtol=1e-14)


def sphere_centres(lattice: str, length: float) -> np.ndarray:
    """Centres of the spheres of one cubic cell [0, L)^3."""
    basis = {"sc": [[0, 0, 0]],
             "bcc": [[0, 0, 0], [0.5, 0.5, 0.5]],
             "fcc": [[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]}[lattice]
    return np.array(basis, dtype=float) * length


def distance_to_solid(x: np.ndarray, centres: np.ndarray, radius: float,
                      length: float) -> np.ndarray:
    """Signed distance from points to the nearest sphere surface in the periodic cell
    (negative inside a sphere), minimum image convention."""
    best = np.full(len(x), np.inf)
    for c in centres:
        d = x - c
        d -= length * np.round(d / length)
        best = np.minimum(best, np.sqrt(np.einsum("ij,ij->i", d, d)))
    return best - radius


class SpherePacking(Microstructure):
    """One periodic cubic cell [0, L)^3 of a SC, BCC or FCC packing at porosity phi."""

    length_scale_name = "D"

    def __init__(self, lattice: str, phi: float, length: float) -> None:
        self.lattice = lattice
        self.d_over_l = diameter_for_porosity(lattice, phi)
        self.length = length
        self.lo, self.hi = (0.0,) * 3, (length,) * 3
        self.sample_lo, self.sample_hi = self.lo, self.hi
        self.periodic = (True,) * 3
        self.porosity = porosity(lattice, self.d_over_l)
        self.length_scale = self.d_over_l * length
        self.centres = sphere_centres(lattice, length)

    def signed_distance(self, x: np.ndarray, depth: float = math.inf) -> np.ndarray:
        return distance_to_solid(x, self.centres, 0.5 * self.length_scale, self.length)

    def describe(self) -> dict[str, float | str]:
        return {"lattice": self.lattice, "porosity": self.porosity, "D": self.length_scale,
                "D_over_L": self.d_over_l}


def random_sphere_packing(box: tuple[float, float, float], mean_diameter: float | None, *,
                          porosity: float | None = None, count: int | None = None,
                          diameter_std: float = 0.0, min_gap: float = 0.0,
                          face_gap: float | None = None, shell: float | None = None,
                          spread_sweeps: int = 2000,
                          periodic: tuple[bool, bool, bool] = (False, True, True),
                          seed: int = 0, max_sweeps: int = 20000) -> GrainPacking:
    """Random polydisperse, non-overlapping spheres in L1 x L2 x L3, by default periodic along
    e2 and e3 and bounded along e1 (the drainage sample in 3D); the same relaxation as the
    fibres (`dsph.geometry.packing.random_grains`, which documents the keywords)."""
    if len(box) != 3:
        raise GeometryError(f"a sphere packing is 3D; the box {tuple(box)} has {len(box)} "
                            f"sides")
    return random_grains(box, mean_diameter, porosity=porosity, count=count,
                         diameter_std=diameter_std, min_gap=min_gap, face_gap=face_gap,
                         shell=shell, spread_sweeps=spread_sweeps, periodic=periodic,
                         seed=seed, max_sweeps=max_sweeps)
