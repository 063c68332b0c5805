"""Transverse flow through 2D fibre arrays (thesis chapter 5): square arrays, random packings
and the Narvaez et al. (2013) domain, geometry from `dsph.geometry.fibres`, flow and
permeability from `dsph.cases.porous_flow`."""

from __future__ import annotations

import math

from dsph.cases.porous_flow import PorousFlow
from dsph.geometry.fibres import (
    NARVAEZ,
    FibrePacking,
    drainage_sample,
    random_packing,
    square_array,
)
from dsph.geometry.microstructure import GeometryError
from dsph.schema import ConfigError, Key, at_least, fraction, non_negative, positive


class FibreFlow(PorousFlow):
    SCHEMA = {
        "arrangement": Key("str", "random", "square (one fibre per periodic cell), random, "
                           "narvaez (the preset of §5.2: S2 = 0.4 S1, 266 fibres, porosity "
                           "0.6373, minimum gap r/2) or drainage (the sample of a drainage "
                           "`packing`, made periodic along e1 too: its k_I)",
                           choices=("square", "random", "narvaez", "drainage")),
        "packing": Key("str", None, "arrangement drainage: the drainage preset A, B, C, C30 or "
                       "C15; S1 and S2 are its box (S1 rounded to whole dx, which its face "
                       "gaps absorb) and resolution counts the particles along S1",
                       optional=True),
        "length": Key("float", 1e-3, "box side S1 along x [m] (square: the cell side)",
                      check=positive),
        "aspect": Key("float", None, "S2 / S1 (random; default 1, narvaez 0.4)", optional=True,
                      check=positive),
        "porosity": Key("float", None, "target porosity (square and random; narvaez 0.6373)",
                        optional=True, check=fraction),
        "count": Key("int", None, "number of fibres (random; with porosity and a fixed diameter "
                     "the diameter follows)", optional=True, check=positive),
        "diameter": Key("float", None, "(mean) fibre diameter D [m] (random, unless count and "
                        "porosity fix it)", optional=True, check=positive),
        "diameter_std": Key("float", 0.0, "standard deviation of the fibre diameter [m] "
                            "(random; 0: all equal)", check=non_negative),
        "min_gap": Key("float", None, "smallest surface-to-surface distance between fibres in "
                       "units of the mean diameter (random; default 0, narvaez 0.25)",
                       optional=True, check=non_negative),
        "seed": Key("int", 0, "random seed of the packing (random, narvaez)"),
        "resolution": Key("int", 200, "particles along S1, S1 / dx (thesis: 1280 for narvaez)",
                          check=at_least(8)),
    }

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        if self.dim != 2:
            raise ConfigError(f"{cfg.source}: [case] dim: fibre arrays are 2D (flow across "
                              f"parallel fibres); set dim = 2")
        p = dict(self.params)
        where = f"{cfg.source}: [fibres]"
        if (p["arrangement"] == "drainage") != (p["packing"] is not None):
            raise ConfigError(f"{where} packing: give it with arrangement = \"drainage\" "
                              f"and only then")
        try:
            if p["arrangement"] == "drainage":
                geometry, dx = drainage_sample_periodic(p, where)
            else:
                geometry, dx = self._geometry(p, where), p["length"] / p["resolution"]
        except GeometryError as err:
            raise ConfigError(f"{where} {err}") from None
        self._set_geometry(geometry, dx)

    @staticmethod
    def _geometry(p: dict, where: str):
        kind = p["arrangement"]
        if kind == "square":
            for key in ("aspect", "count", "diameter", "min_gap"):
                if p[key] is not None:
                    raise ConfigError(f"{where} {key}: a square array has one fibre per "
                                      f"cell, set by porosity alone; remove {key}")
            if p["porosity"] is None:
                raise ConfigError(f"{where} porosity: a square array needs its porosity")
            return square_array(1.0 - p["porosity"], p["length"])
        if kind == "narvaez":
            preset = {"aspect": NARVAEZ["aspect"], "count": NARVAEZ["count"],
                      "porosity": NARVAEZ["porosity"], "min_gap": NARVAEZ["min_gap"]}
            for key, value in preset.items():
                if p[key] is not None and not math.isclose(p[key], value):
                    raise ConfigError(f"{where} {key}: the narvaez preset fixes it to "
                                      f"{value}; remove the key or use arrangement = random")
                p[key] = value
            if p["diameter"] is not None or p["diameter_std"] != 0.0:
                raise ConfigError(f"{where} diameter: the narvaez preset derives the diameter "
                                  f"from count and porosity; remove diameter/diameter_std")
        if p["porosity"] is None and p["count"] is None:
            raise ConfigError(f"{where} porosity: a random packing needs a porosity, a count, "
                              f"or both")
        fixed = p["count"] is not None and p["porosity"] is not None and p["diameter_std"] == 0
        if p["diameter"] is None and not fixed:
            raise ConfigError(f"{where} diameter: give the (mean) fibre diameter, or both "
                              f"count and porosity with diameter_std = 0")
        if fixed and p["diameter"] is not None:
            raise ConfigError(f"{where} diameter: count and porosity already fix the diameter; "
                              f"remove one of the three")
        box = (p["length"], p["length"] * (p["aspect"] or 1.0))
        return random_packing(box, p["diameter"] or 0.0, porosity=p["porosity"],
                              count=p["count"], diameter_std=p["diameter_std"],
                              min_gap=(p["min_gap"] or 0.0) * (p["diameter"] or _mean_d(p, box)),
                              seed=p["seed"])


def drainage_sample_periodic(p: dict, where: str) -> tuple[FibrePacking, float]:
    """A drainage preset's fibres in its box made periodic along e1 as well, and dx: S2 a
    whole number of dx with about `resolution` spacings along S1, S1 rounded to whole dx."""
    for key in ("aspect", "porosity", "count", "diameter", "min_gap"):
        if p[key] is not None:
            raise ConfigError(f"{where} {key}: the drainage preset fixes the fibres; remove "
                              f"{key}")
    sample = drainage_sample(p["packing"])
    s1, s2 = sample.box
    dx = s2 / max(1, round(s2 * p["resolution"] / s1))
    box = (round(s1 / dx) * dx, s2)
    return FibrePacking(sample.centres, sample.diameters, box, (True, True)), dx


def _mean_d(p: dict, box: tuple[float, float]) -> float:
    """Diameter fixed by count and porosity."""
    return math.sqrt(4.0 * (1.0 - p["porosity"]) * box[0] * box[1] / (math.pi * p["count"]))
