"""Capillary rise of the wetting phase between two parallel plates (§4.6), compared with the
lowest point of the equilibrium gap meniscus H_min^eq.

A box periodic along x and walled at the bottom and top; a reservoir of the wetting phase w
(height H_res) below the non-wetting phase n; gravity -g e_y. Two vertical plates of
thickness 2 k h (so the fluid on their two sides does not interact), inner faces D apart and
centred in x, reach from `plate_bottom` above the floor to the top wall. With the static
contact angle theta (σ_ns - σ_ws = σ_wn cos theta, Young (2.86)):
    Jurin's height      H^eq = 2 σ_wn cos theta / ((rho_w - rho_n) g D),
    meniscus radius     R = D / (2 cos theta),
    lowest point        H_min^eq = H^eq - (R - sqrt(R^2 - D^2 / 4)) / 2,
heights above the reservoir level H_ref. Measured as in the thesis: H_min = the lowest y of
the non-wetting particles inside the gap, minus H_ref = the mean height of the reservoir's
meniscus (from the wetting volume outside the plates' footprint).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from dsph.cases.base import Case, InitialParticles
from dsph.config import ConfigError, Key, positive, register_builder_schema
from dsph.domain import Domain
from dsph.geometry.lattice import lattice_in_slab
from dsph.parallel.reductions import max_over_ranks, sums_over_ranks
from dsph.particles import FLUID, WALL

SCHEMA = {
    "gap": Key("float", 10e-3, "gap width D between the plates' inner faces [m]",
               check=positive),
    "resolution": Key("int", 40, "D / dx", check=lambda v: None if v >= 4 else "must be >= 4"),
    "width": Key("float", 8.0, "width of the periodic box along x, in units of D",
                 check=positive),
    "height": Key("float", 9.0, "height of the box (inside the floor and top walls), in "
                  "units of D", check=positive),
    "reservoir": Key("float", 2.5, "initial height H_res of the wetting reservoir, in units "
                     "of D", check=positive),
    "gap_fill": Key("float", 0.0, "initial height of the wetting column inside the gap above "
                    "the reservoir, in units of D: 0 = the thesis' flat start; near Jurin's "
                    "height the run skips most of the rise and its slowly damped swings",
                    check=lambda v: None if v >= 0 else "must be >= 0"),
    "plate_bottom": Key("float", 1.0, "height of the plates' lower ends above the floor, in "
                        "units of D", check=positive),
}
register_builder_schema("capillary_rise", SCHEMA)


def jurin_height(sigma: float, theta_deg: float, rho_w: float, rho_n: float, g: float,
                 gap: float) -> float:
    return 2 * sigma * math.cos(math.radians(theta_deg)) / ((rho_w - rho_n) * g * gap)


def lowest_meniscus_point(sigma: float, theta_deg: float, rho_w: float, rho_n: float,
                          g: float, gap: float) -> float:
    """H_min^eq = H^eq - (R - sqrt(R^2 - D^2/4)) / 2, R = D / (2 cos theta)."""
    h = jurin_height(sigma, theta_deg, rho_w, rho_n, g, gap)
    r = gap / (2 * math.cos(math.radians(theta_deg)))
    return h - 0.5 * (r - math.sqrt(r * r - gap * gap / 4))


class CapillaryRise(Case):
    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        if cfg["non_wetting"]["density"] is None:
            raise ConfigError(f"{cfg.source}: [non_wetting] density: capillary rise needs two "
                              f"fluids; set [non_wetting] density and viscosity")
        if self.dim != 2:
            raise ConfigError(f"{cfg.source}: [case] dim: the capillary-rise case is 2D")
        p = self.params
        self.D = p["gap"]
        self.n = p["resolution"]
        self.nw = self.wall_layers()
        self.thick = 2 * math.ceil(self.support * cfg["sph"]["h_over_dx"] - 1e-9)  # rows
        self.cols = int(round(p["width"] * self.n))
        self.rows = int(round(p["height"] * self.n))
        self.res_rows = int(round(p["reservoir"] * self.n))
        self.plate_rows = int(round(p["plate_bottom"] * self.n))
        self.fill_rows = int(round(p["gap_fill"] * self.n))
        if self.cols < self.n + 2 * self.thick + 2 * self.nw:
            raise ConfigError(f"{cfg.source}: [capillary_rise] width: the box must hold the "
                              f"gap and both plates with fluid outside; use at least "
                              f"{(self.n + 2 * self.thick + 2 * self.nw) / self.n:.3g}")
        if not 0 < self.plate_rows < self.res_rows < self.rows:
            raise ConfigError(f"{cfg.source}: [capillary_rise] plate_bottom, reservoir, "
                              f"height: need 0 < plate_bottom < reservoir < height so that "
                              f"the plates dip into the reservoir")
        if self.res_rows + self.fill_rows >= self.rows:
            raise ConfigError(f"{cfg.source}: [capillary_rise] gap_fill: the column in the "
                              f"gap would reach the top; need reservoir + gap_fill < height "
                              f"({p['reservoir']:g} + {p['gap_fill']:g} >= {p['height']:g})")
        g = cfg["body_force"]["acceleration"]
        if not (g[0] == 0.0 and g[1] < 0.0):
            raise ConfigError(f"{cfg.source}: [body_force] acceleration: capillary rise "
                              f"needs gravity along -y, like [0.0, -0.5]; got {g!r}")
        self.g = -g[1]
        t = cfg["tension"]
        self.sigma = t["wn"]
        if self.sigma <= 0:
            raise ConfigError(f"{cfg.source}: [tension] wn: capillary rise needs sigma_wn > 0")
        cos_theta = (t["ns"] - t["ws"]) / self.sigma
        if not -1 <= cos_theta <= 1:
            raise ConfigError(f"{cfg.source}: [tension]: (ns - ws) / wn = {cos_theta:g} is no "
                              f"cosine; Young's equation has no contact angle for it")
        self.theta = math.degrees(math.acos(cos_theta))
        self.rho_w, self.rho_n = cfg["fluid"]["density"], cfg["non_wetting"]["density"]

    @property
    def dx(self) -> float:
        return self.D / self.n

    def domain(self) -> Domain:
        e = self.nw * self.dx
        return Domain(lo=(0.0, -e), hi=(self.cols * self.dx, self.rows * self.dx + e),
                      periodic=(True, False))

    def reference_scales(self) -> tuple[float, float]:
        return 0.0, self.D

    def gap_x(self) -> tuple[float, float]:
        """x of the plates' inner faces (lattice-aligned, the gap centred in the box)."""
        left = ((self.cols - self.n) // 2) * self.dx
        return left, left + self.n * self.dx

    def build(self, rank: int, slab: tuple[float, float], axis: int) -> InitialParticles:
        counts = (self.cols, self.rows + 2 * self.nw)
        ids, x = lattice_in_slab(counts, self.domain().lo, self.dx, axis, slab)
        lo, hi = self.gap_x()
        t = self.thick * self.dx
        y = x[:, 1]
        plate = (((x[:, 0] > lo - t) & (x[:, 0] < lo)) | ((x[:, 0] > hi) & (x[:, 0] < hi + t))
                 ) & (y > self.plate_rows * self.dx)
        outside = (y < 0) | (y > self.rows * self.dx)
        kind = np.where(plate | outside, WALL, FLUID)
        in_gap = (x[:, 0] > lo) & (x[:, 0] < hi)
        column = in_gap & (y < (self.res_rows + self.fill_rows) * self.dx)
        phase = np.where((y < self.res_rows * self.dx) | column, 0, 1)
        zeros = np.zeros_like(x)
        return InitialParticles(ids=ids, x=x, kind=kind, u=zeros, wall_u=zeros.copy(),
                                phase=phase)

    # ------------------------------------------------------------------ validation
    def exact(self) -> float:
        return lowest_meniscus_point(self.sigma, self.theta, self.rho_w, self.rho_n, self.g,
                                     self.D)

    def heights(self, sim) -> dict[str, float]:
        """H_ref (reservoir level from the wetting volume away from the plates) and the lowest
        non-wetting particle inside the gap, relative to it."""
        P = sim.particles
        f = P.kind == FLUID
        lo, hi = self.gap_x()
        t = self.thick * self.dx
        x = P.x[:, 0]
        away = f & ((x < lo - t - 2 * self.D) | (x > hi + t + 2 * self.D))
        wet_away = away & (P.phase == 0)
        width_away = (self.cols * self.dx) - (hi - lo + 2 * t + 4 * self.D)
        in_gap = f & (P.phase == 1) & (x > lo) & (x < hi) & (P.x[:, 1] > self.plate_rows
                                                              * self.dx)
        lowest = float(np.min(P.x[in_gap, 1], initial=math.inf))
        s = sums_over_ranks(sim.comm, np.array([float(np.sum(wet_away))]))
        low = -max_over_ranks(sim.comm, np.array([-lowest]))[0]
        h_ref = s[0] * self.dx**2 / width_away if width_away > 0 else math.nan
        return {"reservoir_level": h_ref, "lowest_gap_meniscus": low - h_ref}

    def diagnostics(self, sim) -> dict[str, float]:
        return self.heights(sim)

    def finish(self, sim, outdir: Path) -> dict[str, Any]:
        h = self.heights(sim)
        exact = self.exact()
        summary: dict[str, Any] = {
            "case": "capillary_rise", "contact_angle": self.theta, "resolution": self.n,
            "kernel": self.cfg["sph"]["kernel"], "time": sim.time, **h,
            "h_min_exact": exact, "h_min_error": h["lowest_gap_meniscus"] / exact - 1,
            "h_min_abs_error": h["lowest_gap_meniscus"] - exact,
            "jurin_height": jurin_height(self.sigma, self.theta, self.rho_w, self.rho_n,
                                         self.g, self.D)}
        if sim.rank == 0:
            (outdir / "validation.json").write_text(json.dumps(summary, indent=2) + "\n")
            self._plot(outdir, summary)
        return summary

    def _plot(self, outdir: Path, summary: dict[str, Any]) -> None:
        path = outdir / "diagnostics.csv"
        if not path.exists():
            return
        with open(path) as f:
            rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.plot([r["time"] for r in rows], [r["lowest_gap_meniscus"] * 1e3 for r in rows],
                label="H_min (SPH)")
        ax.axhline(summary["h_min_exact"] * 1e3, color="k", ls="--", lw=0.8,
                   label="H_min^eq")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("H_min [mm]")
        ax.set_title(f"capillary rise, theta = {self.theta:.0f} deg, D/dx = {self.n}",
                     fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(outdir / "validation.png", dpi=150)
        plt.close(fig)
