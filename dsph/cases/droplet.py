"""A droplet of the non-wetting phase n immersed in the wetting phase w inside a walled box:
the relaxing square droplet of §4.4 and the oscillating droplet of §4.7, in 2D or 3D.

- Static (velocity = "rest"): a square (cube) droplet of side L relaxes to the disc (sphere)
  of the same volume, R = L / sqrt(pi) in 2D, R = L (3 / (4 pi))^(1/3) in 3D; at equilibrium
  the Young-Laplace jump p_n - p_w = sigma / R (2D) or 2 sigma / R (3D) is compared with
  P_C^va (4.6) and P_C^sa (§4.4); R is taken from the droplet's particle count (its volume is
  conserved). The kinetic energy left at the end measures the spurious currents.
- Oscillating (velocity = "rayleigh", 2D): a circular droplet set moving by the divergence-free
  field (4.10); the period of the centre of mass of the droplet's quarter x > 0, y > 0 is
  compared with Rayleigh's tau = 2 pi sqrt(R^3 rho_n / (6 sigma)) (4.11).
The droplet's centre is the box centre, the origin.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dsph.cases.base import Case, InitialParticles
from dsph.domain import Domain
from dsph.geometry.lattice import lattice_in_slab
from dsph.parallel.reductions import sums_over_ranks
from dsph.particles import FLUID, WALL
from dsph.schema import ConfigError, Key, at_least, positive


def rayleigh_velocity(x: np.ndarray, u0: float, r0: float) -> np.ndarray:
    """(4.10): U_1 = U_0 X_1/R_0 [1 - X_2^2/(R_0 r)] e^(-r/R_0), U_2 likewise with - sign."""
    r = np.hypot(x[:, 0], x[:, 1])
    safe = np.where(r > 0, r, 1.0)
    e = np.exp(-r / r0)
    u = np.zeros_like(x)
    u[:, 0] = u0 * x[:, 0] / r0 * (1.0 - x[:, 1] ** 2 / (r0 * safe)) * e
    u[:, 1] = -u0 * x[:, 1] / r0 * (1.0 - x[:, 0] ** 2 / (r0 * safe)) * e
    return u


def rayleigh_period(radius: float, rho: float, sigma: float) -> float:
    """(4.11) tau = 2 pi sqrt(R^3 rho / (6 sigma))."""
    return 2.0 * math.pi * math.sqrt(radius**3 * rho / (6.0 * sigma))


def fit_period(t: np.ndarray, y: np.ndarray, guess: float) -> tuple[float, float]:
    """Period (and its standard error) of a damped oscillation y(t) = a + b exp(-l t)
    sin(2 pi t / tau + phi), least squares (scipy.optimize.curve_fit)."""
    from scipy.optimize import curve_fit

    def model(t, a, b, lam, tau, phi):
        return a + b * np.exp(-lam * t) * np.sin(2 * np.pi * t / tau + phi)

    amp = 0.5 * float(np.ptp(y)) or 1.0
    best = None
    for phi in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
        try:
            p, cov = curve_fit(model, t, y, p0=[float(np.mean(y)), amp, 1.0 / t[-1], guess,
                                                phi], maxfev=20000)
        except RuntimeError:
            continue
        res = float(np.sum((model(t, *p) - y) ** 2))
        if best is None or res < best[0]:
            best = (res, p, cov)
    if best is None:
        return float("nan"), float("nan")
    _, p, cov = best
    return abs(float(p[3])), float(np.sqrt(cov[3, 3])) if np.isfinite(cov[3, 3]) else math.inf


class Droplet(Case):
    SCHEMA = {
        "radius": Key("float", 1e-3 / math.sqrt(math.pi), "equilibrium radius R [m] (the disc or "
                      "sphere of the droplet's volume); default: the disc of a 1 mm square",
                      check=positive),
        "shape": Key("str", "square", "initial shape: square (cube) of the same volume, or circle "
                     "(sphere)", choices=("square", "circle")),
        "resolution": Key("int", 16, "R / dx", check=at_least(3)),
        "box": Key("float", 4.0, "side of the fluid box inside the walls, in units of R",
                   check=lambda v: None if v > 0 else "must be > 0"),
        "velocity": Key("str", "rest", "initial velocity: rest (§4.4) or rayleigh, the field "
                        "(4.10) of the oscillating droplet (§4.7, 2D)",
                        choices=("rest", "rayleigh")),
        "u0": Key("float", 10.0, "U_0 of (4.10) [m/s]; also U_ref of (3.68) for rayleigh",
                  check=positive),
        "r0": Key("float", 0.05, "R_0 of (4.10) [m]; also L_ref of (3.68) for rayleigh",
                  check=positive),
    }
    SECTIONS = frozenset({"non_wetting", "tension"})

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        p = self.params
        if cfg["non_wetting"]["density"] is None:
            raise ConfigError(f"{cfg.source}: [non_wetting] density: the droplet builder needs "
                              f"two fluids; set [non_wetting] density and viscosity")
        self.R = p["radius"]
        self.n = p["resolution"]
        self.velocity = p["velocity"]
        if self.velocity == "rayleigh" and self.dim != 2:
            raise ConfigError(f"{cfg.source}: [droplet] velocity: the field (4.10) is 2D; use "
                              f"velocity = \"rest\" in 3D")
        self.cells = int(round(p["box"] * self.n))  # particles along the box side
        side = 2 * self.R * (math.sqrt(math.pi) / 2 if self.dim == 2
                             else (math.pi / 6) ** (1 / 3))  # cube / square of the volume
        if p["shape"] == "square":
            self.half = 0.5 * side
        else:
            self.half = self.R
        if 2 * self.half >= self.cells * self.dx - 2 * self.dx:
            raise ConfigError(f"{cfg.source}: [droplet] box: {p['box']:g} R does not hold the "
                              f"droplet with fluid around it; use a box of at least "
                              f"{2 * self.half / self.R + 4 / self.n:.3g}")
        self.nw = self.wall_layers()
        self.sigma = cfg["tension"]["wn"]

    @property
    def dx(self) -> float:
        return self.R / self.n

    def domain(self) -> Domain:
        e = (0.5 * self.cells + self.nw) * self.dx
        return Domain(lo=(-e,) * self.dim, hi=(e,) * self.dim, periodic=(False,) * self.dim)

    def reference_scales(self) -> tuple[float, float]:
        if self.velocity == "rayleigh":
            return self.params["u0"], self.params["r0"]
        return 0.0, self.R

    def in_droplet(self, x: np.ndarray) -> np.ndarray:
        if self.params["shape"] == "square":
            return np.all(np.abs(x) < self.half, axis=1)
        return np.linalg.norm(x, axis=1) < self.R

    def build(self, rank: int, slab: tuple[float, float], axis: int) -> InitialParticles:
        m = self.cells + 2 * self.nw
        ids, x = lattice_in_slab((m,) * self.dim, self.domain().lo, self.dx, axis, slab)
        inside = np.all(np.abs(x) < 0.5 * self.cells * self.dx, axis=1)
        kind = np.where(inside, FLUID, WALL)
        phase = np.where(inside & self.in_droplet(x), 1, 0)
        u = np.zeros_like(x)
        if self.velocity == "rayleigh":
            u = np.where(inside[:, None], rayleigh_velocity(x, self.params["u0"],
                                                            self.params["r0"]), 0.0)
        return InitialParticles(ids=ids, x=x, kind=kind, u=u, wall_u=np.zeros_like(x),
                                phase=phase)

    # ------------------------------------------------------------------ diagnostics
    def equilibrium_radius(self, sim) -> float:
        P = sim.particles
        count = sums_over_ranks(sim.comm, np.array(
            [np.sum((P.kind == FLUID) & (P.phase == 1))], dtype=float))[0]
        volume = count * self.dx**self.dim
        if self.dim == 2:
            return math.sqrt(volume / math.pi)
        return (3.0 * volume / (4.0 * math.pi)) ** (1.0 / 3.0)

    def exact_pc(self, radius: float) -> float:
        return (self.dim - 1) * self.sigma / radius

    def diagnostics(self, sim) -> dict[str, float]:
        if self.velocity != "rayleigh":
            return {}
        P = sim.particles
        q = (P.kind == FLUID) & (P.phase == 1) & (P.x[:, 0] > 0) & (P.x[:, 1] > 0)
        s = sums_over_ranks(sim.comm, np.array([np.sum(q), *np.sum(P.x[q, :2], axis=0)]))
        return {"quarter_x": s[1] / s[0], "quarter_y": s[2] / s[0]}

    def finish(self, sim, outdir: Path) -> dict[str, Any]:
        from dsph.io.validation import write_validation

        rows = self._rows(outdir)
        radius = self.equilibrium_radius(sim)
        summary: dict[str, Any] = {"case": "droplet", "dim": self.dim,
                                   "kernel": self.cfg["sph"]["kernel"],
                                   "resolution": self.n, "radius": radius,
                                   "time": sim.time, "sigma": self.sigma}
        if self.velocity == "rest":
            last = rows[-1] if rows else {}
            exact = self.exact_pc(radius)
            summary.update({
                "pc_exact": exact, "pc_va": last.get("pc_va"), "pc_sa": last.get("pc_sa"),
                "pc_va_error": last["pc_va"] / exact - 1 if rows else None,
                "pc_va_bulk": last.get("pc_va_bulk"),
                "pc_va_bulk_error": last["pc_va_bulk"] / exact - 1 if rows else None,
                "pc_sa_error": last["pc_sa"] / exact - 1 if rows else None,
                "kinetic_energy": last.get("kinetic_energy"),
                "max_speed": last.get("max_speed"),
                "capillary_number_spurious": (last["max_speed"] * self.cfg["fluid"]["viscosity"]
                                              / self.sigma if rows else None)})
        else:
            rho_n = self.cfg["non_wetting"]["density"]
            exact = rayleigh_period(radius, rho_n, self.sigma)
            t = np.array([r["time"] for r in rows])
            y = np.array([r["quarter_x"] for r in rows])
            tau, err = fit_period(t, y, exact) if len(rows) > 8 else (float("nan"),) * 2
            summary.update({"period_exact": exact, "period": tau, "period_std": err,
                            "period_error": tau / exact - 1})
        return write_validation(outdir, sim.comm, summary,
                                (lambda path: self._plot(path, rows, summary)) if rows else None)

    def _rows(self, outdir: Path) -> list[dict[str, float]]:
        from dsph.io.diagnostics import read_diagnostics

        return read_diagnostics(outdir).rows()

    def _plot(self, path: Path, rows: list[dict[str, float]], summary: dict[str, Any]) -> None:
        from dsph.io.validation import pyplot

        plt = pyplot()
        t = np.array([r["time"] for r in rows])
        fig, ax = plt.subplots(figsize=(5, 3.6))
        if self.velocity == "rest":
            exact = summary["pc_exact"]
            ax.plot(t, [r["pc_va"] / exact for r in rows], label="P_C^va (4.6)")
            ax.plot(t, [r["pc_va_bulk"] / exact for r in rows], label="P_C^va, bulk particles")
            ax.plot(t, [r["pc_sa"] / exact for r in rows], label="P_C^sa")
            ax.axhline(1.0, color="k", lw=0.8, label="Young-Laplace")
            ax.set_ylabel("P_C / P_C^eq")
            ax.set_ylim(0.5, 1.5)
        else:
            ax.plot(t, [r["quarter_x"] for r in rows], label="X_C,1 of the quarter droplet")
            ax.plot(t, [r["quarter_y"] for r in rows], label="X_C,2")
            ax.axvline(summary["period_exact"], color="k", ls="--", lw=0.8,
                       label="Rayleigh period (4.11)")
            ax.set_ylabel("centre of mass [m]")
        ax.set_xlabel("t [s]")
        ax.set_title(f"droplet, {self.cfg['sph']['kernel']}, R/dx = {self.n}", fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(path, dpi=150)
        plt.close(fig)
