"""2D packings of fibres (discs in the transverse plane), thesis §5.2 and §6.2.2.

Square arrays: one fibre of diameter D = L sqrt(4 c / pi) per square cell of side L at solid
fraction c.

Random packings: N fibres in a box S1 x S2, periodic along both axes (chapter 5) or along e2
only (the drainage sample of §6.2.2, bounded along e1 by the reservoirs), diameters fixed or
drawn from a normal distribution, no two fibres closer than a minimum gap g (surface to
surface), by the soft-disc relaxation of `dsph.geometry.packing` (the same code packs the
spheres of `dsph.geometry.sphere_packing.random_sphere_packing`). With a target porosity the
diameters are shifted together so that the exact porosity 1 - sum(pi D_i^2 / 4) / (S1 S2) is
the target; it is reported next to the discretised one.

Narvaez et al. (2013) domain as the preset "narvaez": S2 = 0.4 S1, 266 equal fibres,
porosity 0.6373, minimum pore throat r/2 (g = D/4).

Drainage samples A, B, C (thesis Table 6.1; `drainage_sample`): see DRAINAGE.
"""

from __future__ import annotations

import math

import numpy as np

from dsph.geometry.microstructure import GeometryError
from dsph.geometry.packing import GrainPacking, random_grains

NARVAEZ = {"aspect": 0.4, "count": 266, "porosity": 0.6373, "min_gap": 0.25}


class FibrePacking(GrainPacking):
    """Discs (centres, diameters) in the box [0, S1) x [0, S2), periodic along both axes
    unless `periodic` says otherwise."""

    def __init__(self, centres: np.ndarray, diameters: np.ndarray,
                 box: tuple[float, float], periodic: tuple[bool, bool] = (True, True)
                 ) -> None:
        if len(box) != 2:
            raise GeometryError(f"a fibre packing is 2D; the box {tuple(box)} has "
                                f"{len(box)} sides")
        super().__init__(centres, diameters, box, periodic)


def square_array(solid_fraction: float, cell: float) -> FibrePacking:
    """One fibre per periodic square cell of side `cell` at the given solid fraction."""
    if not 0.0 < solid_fraction < math.pi / 4.0:
        raise GeometryError(f"a square array has solid fractions in (0, pi/4 = 0.7854); "
                            f"{solid_fraction:g} is outside")
    d = cell * math.sqrt(4.0 * solid_fraction / math.pi)
    return FibrePacking(np.array([[0.5 * cell, 0.5 * cell]]), np.array([d]), (cell, cell))


def random_packing(box: tuple[float, float], mean_diameter: float | None, *,
                   porosity: float | None = None, count: int | None = None,
                   diameter_std: float = 0.0, min_gap: float = 0.0,
                   face_gap: float | None = None, shell: float | None = None,
                   spread_sweeps: int = 2000, periodic: tuple[bool, bool] = (True, True),
                   seed: int = 0, max_sweeps: int = 20000) -> FibrePacking:
    """Random fibre packing (`dsph.geometry.packing.random_grains`). Give porosity or count
    (or both: then the diameters are shifted to the porosity, so with a fixed diameter the
    diameter follows from them and mean_diameter may be None)."""
    p = random_grains(box, mean_diameter, porosity=porosity, count=count,
                      diameter_std=diameter_std, min_gap=min_gap, face_gap=face_gap,
                      shell=shell, spread_sweeps=spread_sweeps, periodic=periodic, seed=seed,
                      max_sweeps=max_sweeps)
    return FibrePacking(p.centres, p.diameters, p.box, p.periodic)


#: the drainage sample of §6.2.2: L_W x L_H = 20 x 15 mm, periodic along e2 only [m]
DRAINAGE_BOX = (20e-3, 15e-3)

#: Microstructures A, B, C of Table 6.1 [m]. Count, porosity and diameter standard deviation
#: are the thesis'; the mean diameter follows from them (for fibres wholly inside the sample,
#: 88 / 85 / 86 fibres of m_F 1.63 / 1.61 / 1.60 mm cover 62 / 60 / 62 % of it, not the
#: 54.5 / 54.0 / 55.7 % the porosities give, so the thesis' count, m_F and porosity cannot all
#: hold; the fitted m_F comes out 3.5-5.5 % below the thesis'). min_gap 0.1 mm (m_N / 4,
#: >= 3 dx at the thesis' dx = 29.5 um) is the narrowest throat; face_gap 0.4 mm (about m_N)
#: keeps every fibre off the reservoirs' faces so the reservoir fluid reaches all of them
#: (and, making the interior denser, puts m_N on the thesis' value). shell sets v_N; the
#: seed is the best of `tools/throat_statistics.py --scan 30`: m_N, v_N, m_F, v_F and
#: porosity all within 10 % of Table 6.1 (docs/validation/drainage_microstructures.md).
DRAINAGE = {
    "A": {"count": 88, "porosity": 0.455, "diameter": 1.63e-3, "diameter_std": 0.20e-3,
          "min_gap": 0.1e-3, "face_gap": 0.4e-3, "shell": 0.70e-3, "seed": 12},
    "B": {"count": 85, "porosity": 0.460, "diameter": 1.61e-3, "diameter_std": 0.34e-3,
          "min_gap": 0.1e-3, "face_gap": 0.4e-3, "shell": 0.75e-3, "seed": 21},
    "C": {"count": 86, "porosity": 0.443, "diameter": 1.60e-3, "diameter_std": 0.44e-3,
          "min_gap": 0.1e-3, "face_gap": 0.4e-3, "shell": 1.00e-3, "seed": 16},
}


#: Reduced samples with microstructure C's parameters in a smaller box, for drainage runs that
#: fit a working session: "C30", 30 fibres in 12 x 8.7 mm (C's fibre density), seed 28 of 40,
#: the closest to C: m_N 0.411 mm, v_N 0.17 mm, m_F 1.50 mm, v_F 0.51 mm, porosity 44.3 %
#: (with 30 fibres and about 70 throats the fitted widths scatter by 20 % from seed to seed).
DRAINAGE_REDUCED = {
    "C30": {"count": 30, "porosity": 0.443, "diameter": 1.60e-3, "diameter_std": 0.44e-3,
            "min_gap": 0.1e-3, "face_gap": 0.4e-3, "shell": 1.00e-3, "seed": 28,
            "box": (12e-3, 8.7e-3)},
    # half C30's length: half the viscous drop across the sample (which sets the sound
    # speed at M = 0.1) and half the pore volume to displace; seed 12 of 30 has the widest
    # narrowest cross-section (17 % open; seed 0's column of near-touching fibres, 7 % open,
    # cost four times the regular-array estimate of the drop: docs/drainage.md)
    "C15": {"count": 15, "porosity": 0.443, "diameter": 1.60e-3, "diameter_std": 0.44e-3,
            "min_gap": 0.1e-3, "face_gap": 0.4e-3, "shell": 1.00e-3, "seed": 12,
            "box": (6e-3, 8.7e-3)},
}


def drainage_sample(name: str, seed: int | None = None) -> FibrePacking:
    """Microstructure A, B or C of the thesis' drainage study (Table 6.1, DRAINAGE), in
    DRAINAGE_BOX, or a reduced sample of DRAINAGE_REDUCED in its own box; periodic along e2;
    `seed` replaces the preset's."""
    presets = {**DRAINAGE, **DRAINAGE_REDUCED}
    if name not in presets:
        raise GeometryError(f"unknown drainage sample {name!r}; choose one of "
                            f"{', '.join(presets)}")
    p = dict(presets[name])
    if seed is not None:
        p["seed"] = seed
    box = p.pop("box", DRAINAGE_BOX)
    return random_packing(box, p.pop("diameter"), periodic=(False, True), **p)
