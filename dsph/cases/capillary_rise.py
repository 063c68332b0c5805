"""Capillary rise of the wetting phase between two parallel plates (§4.6), compared with the
lowest point of the equilibrium gap meniscus H_min^eq.

A box periodic along x and walled at the bottom and top; a reservoir of the wetting phase w
(height H_res) below the non-wetting phase n; gravity -g e_y. Two vertical plates of
thickness 2 k h (so the fluid on their two sides does not interact), inner faces D apart and
centred in x, reach from `plate_bottom` above the floor to `plate_top` below the top wall: the
non-wetting phase must pass over them, since a quasi-incompressible fluid sealed in the gap
above the meniscus would hold the column where it started. With the static
contact angle theta (σ_ns - σ_ws = σ_wn cos theta, Young (2.86)):
    Jurin's height      H^eq = 2 σ_wn cos theta / ((rho_w - rho_n) g D),
    meniscus radius     R = D / (2 cos theta),
    lowest point        H_min^eq = H^eq - (R - sqrt(R^2 - D^2 / 4)) / 2,
heights above the reservoir level H_ref. Measured as in the thesis: H_min = the lowest y of
the non-wetting particles inside the gap, minus H_ref = the mean height of the reservoir's
meniscus (over the region more than 2 D from the plates' outer faces).

That mean is Jurin's reference only where the reservoir surface is flat, but the plates' outer
faces wet too, and their menisci, a few capillary lengths l_c = sqrt(σ_wn / ((rho_w - rho_n) g))
(1.5 D here) long, lift the surface even 2 D away from the plates (by 2.4 mm at 30 degrees in
the 8 D box). So H_min is also given above H_0, the level of the flat surface the outer
menisci stand on: the reservoir surface between the plates' outer faces (its height per
column from the wetting volume) is fitted with H_0 plus the two static single-plate menisci
(`plate_meniscus`, superposed) of one contact angle theta_outer, which is reported too (the
contact angle the model gives on a single wall). The pressures cannot give H_0 in practice:
the weakly compressible fluids keep sloshing acoustically (a pressure swing of 1 Pa is 20 mm
of hydrostatic level), far longer than the meniscus takes to settle.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dsph.cases.base import Case, InitialParticles
from dsph.domain import Domain
from dsph.geometry.lattice import lattice_in_slab
from dsph.parallel.reductions import max_over_ranks, sums_over_ranks
from dsph.particles import FLUID, WALL
from dsph.schema import ConfigError, Key, at_least, positive


def capillary_length(sigma: float, rho_w: float, rho_n: float, g: float) -> float:
    return math.sqrt(sigma / ((rho_w - rho_n) * g))


def plate_meniscus(distance: np.ndarray, theta_deg: float, length: float) -> np.ndarray:
    """Height above the far level of the static meniscus beside one vertical plate at the
    given distances from its face: the 2D Young-Laplace solution with a flat far field,
        d(y) = l_c [arccosh(2 l_c / y) - sqrt(4 - y^2 / l_c^2)] - d(y_0),
    rising to y_0 = l_c sqrt(2 (1 - sin theta)) at the face (l_c the capillary length),
    inverted by bisection (d falls monotonically with y)."""
    def d_of(y):
        return length * (np.arccosh(2 * length / y) - np.sqrt(4 - (y / length) ** 2))

    y0 = length * math.sqrt(2 * (1 - math.sin(math.radians(theta_deg))))
    target = np.asarray(distance, dtype=float) + d_of(y0)
    lo = np.full(target.shape, 1e-300)
    hi = np.full(target.shape, y0)
    for _ in range(64):  # brackets y to y_0 / 2^64, far below round-off of the heights
        mid = 0.5 * (lo + hi)
        far = d_of(mid) > target  # mid is too low: the profile is higher there
        lo = np.where(far, mid, lo)
        hi = np.where(far, hi, mid)
    return np.where(target <= d_of(y0), y0, 0.5 * (lo + hi))


def late_means(rows: list[dict[str, float]], keys: tuple[str, ...], fraction: float = 0.25
               ) -> dict[str, float]:
    """Mean and standard deviation of each key over the rows of the last `fraction` of the
    run's time (the meniscus keeps swinging a little about its equilibrium)."""
    from dsph.io.diagnostics import Diagnostics

    if not rows:
        return {}
    columns = {k: np.array([r[k] for r in rows]) for k in ("time", *keys)}
    return Diagnostics(columns).late_means(keys, fraction)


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
    SCHEMA = {
        "gap": Key("float", 10e-3, "gap width D between the plates' inner faces [m]",
                   check=positive),
        "resolution": Key("int", 40, "D / dx", check=at_least(4)),
        "width": Key("float", 8.0, "width of the periodic box along x, in units of D",
                     check=positive),
        "height": Key("float", 9.0, "height of the box (inside the floor and top walls), in "
                      "units of D", check=positive),
        "reservoir": Key("float", 2.5, "initial height H_res of the wetting reservoir, in units "
                         "of D", check=positive),
        "gap_fill": Key("float", 0.0, "initial height of the wetting column inside the gap above "
                        "the reservoir, in units of D: 0 = the thesis' flat start; near Jurin's "
                        "height the run skips most of the rise and its slowly damped swings",
                        check=at_least(0)),
        "plate_bottom": Key("float", 1.0, "height of the plates' lower ends above the floor, in "
                            "units of D", check=positive),
        "plate_top": Key("float", 8.0, "height of the plates' upper ends above the floor, in "
                         "units of D: below the top wall, so that the non-wetting phase above the "
                         "gap meniscus can flow out over the plates as the column rises",
                         check=positive),
        "outer_menisci": Key("bool", False, "start with the static meniscus of a single plate "
                             "(2D Young-Laplace, contact angle theta) on each outer plate face "
                             "instead of a flat reservoir there: false = the thesis' start; true "
                             "with gap_fill near Jurin's height starts close to equilibrium"),
    }
    SECTIONS = frozenset({"non_wetting", "tension"})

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
        self.top_rows = int(round(p["plate_top"] * self.n))
        self.fill_rows = int(round(p["gap_fill"] * self.n))
        if self.cols < self.n + 2 * self.thick + 2 * self.nw:
            raise ConfigError(f"{cfg.source}: [capillary_rise] width: the box must hold the "
                              f"gap and both plates with fluid outside; use at least "
                              f"{(self.n + 2 * self.thick + 2 * self.nw) / self.n:.3g}")
        if not 0 < self.plate_rows < self.res_rows < self.rows:
            raise ConfigError(f"{cfg.source}: [capillary_rise] plate_bottom, reservoir, "
                              f"height: need 0 < plate_bottom < reservoir < height so that "
                              f"the plates dip into the reservoir")
        passage = self.thick // 2  # rows: k h, a passage over the plates for the n phase
        if not self.res_rows < self.top_rows <= self.rows - passage:
            raise ConfigError(f"{cfg.source}: [capillary_rise] plate_top: need reservoir < "
                              f"plate_top <= height - {passage / self.n:.3g} (k h, a passage "
                              f"over the plates for the non-wetting phase); got "
                              f"plate_top = {p['plate_top']:g} with height = "
                              f"{p['height']:g}")
        if self.res_rows + self.fill_rows >= self.top_rows:
            raise ConfigError(f"{cfg.source}: [capillary_rise] gap_fill: the column in the "
                              f"gap would reach the plates' tops; need reservoir + gap_fill < "
                              f"plate_top ({p['reservoir']:g} + {p['gap_fill']:g} >= "
                              f"{p['plate_top']:g})")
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
        if self.rho_w <= self.rho_n:
            raise ConfigError(f"{cfg.source}: [fluid] density: the wetting reservoir must be "
                              f"the heavier phase for a capillary rise (rho_w = {self.rho_w:g} "
                              f"<= rho_n = {self.rho_n:g})")
        # the contact lines of the equilibrium gap meniscus: H^eq + (R - sqrt(R^2 - D^2/4)) / 2
        top = (self.res_rows / self.n
               + (2 * self.jurin() - lowest_meniscus_point(self.sigma, self.theta, self.rho_w,
                                                           self.rho_n, self.g, self.D)) / self.D)
        if top * self.n >= self.top_rows:
            raise ConfigError(f"{cfg.source}: [capillary_rise] plate_top: the equilibrium gap "
                              f"meniscus (its contact lines at reservoir + H_max = {top:.3g} D) "
                              f"would stand above the plates' tops ({p['plate_top']:g} D); raise "
                              f"plate_top (and height) or the contact angle")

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
                 ) & (y > self.plate_rows * self.dx) & (y < self.top_rows * self.dx)
        outside = (y < 0) | (y > self.rows * self.dx)
        kind = np.where(plate | outside, WALL, FLUID)
        in_gap = (x[:, 0] > lo) & (x[:, 0] < hi)
        column = in_gap & (y < (self.res_rows + self.fill_rows) * self.dx)
        surface = np.full(len(y), self.res_rows * self.dx)
        if self.params["outer_menisci"]:
            surface += self.outer_menisci(x[:, 0])
        phase = np.where((y < surface) | column, 0, 1)
        zeros = np.zeros_like(x)
        return InitialParticles(ids=ids, x=x, kind=kind, u=zeros, wall_u=zeros.copy(),
                                phase=phase)

    def outer_width(self) -> float:
        """Width of the reservoir between the right plate's outer face and the left one's
        (across the periodic boundary)."""
        lo, hi = self.gap_x()
        return self.cols * self.dx - (hi - lo + 2 * self.thick * self.dx)

    def outer_distance(self, x: np.ndarray) -> np.ndarray:
        """Distance from the right plate's outer face, going right across the periodic
        boundary to the left plate's outer face (meaningful outside the plates only)."""
        return np.mod(x - self.gap_x()[1] - self.thick * self.dx, self.cols * self.dx)

    def menisci_rise(self, s: np.ndarray, theta: float) -> np.ndarray:
        """Rise above the flat level at outer distance s: the two outer faces' static
        menisci superposed (their tails overlap where both are small and nearly linear)."""
        length = capillary_length(self.sigma, self.rho_w, self.rho_n, self.g)
        return (plate_meniscus(s, theta, length)
                + plate_meniscus(self.outer_width() - s, theta, length))

    def outer_menisci(self, x: np.ndarray) -> np.ndarray:
        """Rise of the reservoir surface above its far level at x: the static outer menisci
        outside the plates, 0 in the gap and in the plates."""
        s = self.outer_distance(x)
        outside = s < self.outer_width()
        return np.where(outside, self.menisci_rise(np.where(outside, s, 0.0), self.theta), 0.0)

    def jurin(self) -> float:
        return jurin_height(self.sigma, self.theta, self.rho_w, self.rho_n, self.g, self.D)

    # ------------------------------------------------------------------ validation
    def exact(self) -> float:
        return lowest_meniscus_point(self.sigma, self.theta, self.rho_w, self.rho_n, self.g,
                                     self.D)

    def heights(self, sim) -> dict[str, float]:
        """H_ref (the mean surface height more than 2 D from the plates' outer faces), H_0 and
        theta_outer (the fit of the whole outer surface), and the lowest non-wetting particle
        inside the gap above H_ref and above H_0."""
        P = sim.particles
        lo, hi = self.gap_x()
        x = P.x[:, 0]
        in_gap = ((P.kind == FLUID) & (P.phase == 1) & (x > lo) & (x < hi)
                  & (P.x[:, 1] > self.plate_rows * self.dx))
        lowest = float(np.min(P.x[in_gap, 1], initial=math.inf))
        low = -max_over_ranks(sim.comm, np.array([-lowest]))[0]
        surface = self.outer_surface(sim)
        s = self.bin_centres(surface.size)
        far = (s > 2 * self.D) & (s < self.outer_width() - 2 * self.D)
        h_ref = float(np.mean(surface[far])) if far.any() else math.nan
        h_0, theta_outer = self.fit_outer_surface(surface)
        return {"reservoir_level": h_ref, "lowest_gap_meniscus": low - h_ref,
                "free_level": h_0, "lowest_gap_meniscus_above_free_level": low - h_0,
                "outer_contact_angle": theta_outer}

    def bin_centres(self, bins: int) -> np.ndarray:
        """Outer distances of the centres of the outer surface's bins."""
        return (np.arange(bins) + 0.5) * self.outer_width() / bins

    def outer_bins(self) -> int:
        return int(self.outer_width() // (2 * self.dx))

    def outer_surface(self, sim) -> np.ndarray:
        """Height of the reservoir surface in bins about 2 dx wide between the outer faces:
        the wetting fraction of a bin's fluid particles times the height of the fluid (so
        that it does not matter how many particle columns a bin happens to hold; global, one
        reduction)."""
        P = sim.particles
        bins = self.outer_bins()
        width = self.outer_width() / bins
        s = self.outer_distance(P.x[:, 0])
        fluid = (P.kind == FLUID) & (s < self.outer_width())
        b = np.minimum((s / width).astype(np.int64), bins - 1)
        counts = np.concatenate([np.bincount(b[fluid & (P.phase == 0)], minlength=bins),
                                 np.bincount(b[fluid], minlength=bins)]).astype(float)
        counts = sums_over_ranks(sim.comm, counts)
        wet, total = counts[:bins], np.maximum(counts[bins:], 1.0)
        return wet / total * self.rows * self.dx

    def fit_outer_surface(self, heights: np.ndarray) -> tuple[float, float]:
        """(H_0, theta_outer): least squares of heights = H_0 + menisci_rise(s, theta) over
        the bins more than k h from either face (the diffuse interface and the wall there
        blur the surface), H_0 linear, theta by a bounded scalar search."""
        from scipy.optimize import minimize_scalar  # only here: the case's import stays light

        bins = heights.size
        width = self.outer_width() / bins
        s = self.bin_centres(bins)
        reach = self.support * self.cfg["sph"]["h_over_dx"] * self.dx
        use = (s > reach) & (s < self.outer_width() - reach)
        # the model averaged over each bin, as the heights are (it is steep near the faces)
        sub = s[use][:, None] + width * ((np.arange(8) + 0.5) / 8 - 0.5)
        h = heights[use]

        def model(theta):
            return self.menisci_rise(sub.ravel(), theta).reshape(sub.shape).mean(axis=1)

        def misfit(theta):
            r = h - model(theta)
            return float(np.sum((r - r.mean()) ** 2))

        best = minimize_scalar(misfit, bounds=(1.0, 89.9), method="bounded",
                               options={"xatol": 1e-3})
        theta = float(best.x)
        return float(np.mean(h - model(theta))), theta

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
            "h_min_error_free_level": h["lowest_gap_meniscus_above_free_level"] / exact - 1,
            "jurin_height": jurin_height(self.sigma, self.theta, self.rho_w, self.rho_n,
                                         self.g, self.D)}
        from dsph.io.diagnostics import read_diagnostics
        from dsph.io.validation import write_validation

        late = None
        if sim.rank == 0:
            late = read_diagnostics(outdir).late_means(("lowest_gap_meniscus",
                                                        "lowest_gap_meniscus_above_free_level",
                                                        "outer_contact_angle"))
        summary.update(sim.comm.bcast(late, root=0) or {})
        for key, name in (("lowest_gap_meniscus", "h_min_late_error"),
                          ("lowest_gap_meniscus_above_free_level",
                           "h_min_late_error_free_level")):
            if f"{key}_late_mean" in summary:
                summary[name] = summary[f"{key}_late_mean"] / exact - 1
        has_rows = (outdir / "diagnostics.csv").exists()
        return write_validation(outdir, sim.comm, summary, (lambda path: self._plot(
            path, read_diagnostics(outdir).rows(), summary)) if has_rows else None)

    def _plot(self, path: Path, rows: list[dict[str, float]], summary: dict[str, Any]) -> None:
        from dsph.io.validation import pyplot

        plt = pyplot()
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.plot([r["time"] for r in rows], [r["lowest_gap_meniscus"] * 1e3 for r in rows],
                label="H_min above the mean far reservoir level (SPH)")
        ax.plot([r["time"] for r in rows],
                [r["lowest_gap_meniscus_above_free_level"] * 1e3 for r in rows],
                label="H_min above H_0, the flat level under the outer menisci (SPH)")
        ax.axhline(summary["h_min_exact"] * 1e3, color="k", ls="--", lw=0.8,
                   label="H_min^eq")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("H_min [mm]")
        ax.set_title(f"capillary rise, theta = {self.theta:.0f} deg, D/dx = {self.n}",
                     fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(path, dpi=150)
        plt.close(fig)
