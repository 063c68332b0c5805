"""Co-current layered flow of two fluids between parallel plates (§4.5), compared with the
closed forms of Yiotis et al. (2007).

Plates at y = -L and y = L, periodic along x, body acceleration g e_x, start from rest. The
non-wetting phase n fills the core |y| < A, the wetting phase w the films A <= |y| <= L, so
S_n = A / L. Steady profile:
    U(y) = g rho_n / (2 mu_n) (A^2 - y^2) + g rho_w / (2 mu_w) (L^2 - A^2)   for |y| <= A,
    U(y) = g rho_w / (2 mu_w) (L^2 - y^2)                                     for |y| >= A.
Relative permeabilities (4.8) k_r,a = S_a <u_1>^a / U_M^a with U_M^a = L^2 rho_a g / (3 mu_a)
(the mean speed were phase a alone), and for equal densities, M = mu_n / mu_w:
    k_r,n = S_n [3/2 M + S_n^2 (1 - 3/2 M)],   k_r,w = (1 - S_n)^2 (2 + S_n) / 2.
S_n is taken from the particle counts (the layers are whole lattice rows).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dsph.cases.base import Case, InitialParticles
from dsph.domain import Domain
from dsph.geometry.lattice import lattice_in_slab
from dsph.parallel.reductions import sums_over_ranks
from dsph.particles import FLUID, WALL
from dsph.schema import ConfigError, Key, at_least, positive


def profile(y: np.ndarray, a: float, L: float, g: float, rho_w: float, mu_w: float,
            rho_n: float, mu_n: float) -> np.ndarray:
    """Steady U_1(y) of the layered flow."""
    y = np.abs(np.asarray(y, dtype=float))
    film = g * rho_w / (2 * mu_w) * (L**2 - y**2)
    core = g * rho_n / (2 * mu_n) * (a**2 - y**2) + g * rho_w / (2 * mu_w) * (L**2 - a**2)
    return np.where(y <= a, core, film)


def yiotis(s_n: float, m: float) -> tuple[float, float]:
    """(k_r,n, k_r,w) of Yiotis et al. for equal densities, M = mu_n / mu_w."""
    return (s_n * (1.5 * m + s_n**2 * (1 - 1.5 * m)), 0.5 * (1 - s_n) ** 2 * (2 + s_n))


class LayeredFlow(Case):
    SCHEMA = {
        "width": Key("float", 1e-3, "plate separation 2L [m]", check=positive),
        "resolution": Key("int", 45, "particles across the gap, 2L / dx",
                          check=at_least(6)),
        "columns": Key("int", 6, "particle columns along the periodic flow direction x",
                       check=at_least(1)),
        "saturation_n": Key("float", 0.5, "non-wetting saturation S_n = A / L of the core layer "
                            "|y| < A (rounded to whole lattice rows)",
                            check=lambda v: None if 0 < v < 1 else "must lie strictly between 0 "
                            "and 1"),
    }
    SECTIONS = frozenset({"non_wetting", "tension"})

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        if cfg["non_wetting"]["density"] is None:
            raise ConfigError(f"{cfg.source}: [non_wetting] density: layered flow needs two "
                              f"fluids; set [non_wetting] density and viscosity")
        p = self.params
        self.L = 0.5 * p["width"]
        self.ny = p["resolution"]
        self.nx = p["columns"]
        self.nw = self.wall_layers()
        self.g = cfg["body_force"]["acceleration"][0]
        if self.g <= 0:
            raise ConfigError(f"{cfg.source}: [body_force] acceleration: layered flow needs a "
                              f"positive x component, got {self.g!r}")
        # the core: whole rows about the centre line, as close to S_n as the lattice allows
        rows_n = int(round(p["saturation_n"] * self.ny))
        if rows_n < 1 or rows_n > self.ny - 2:
            raise ConfigError(f"{cfg.source}: [layered_flow] saturation_n: "
                              f"{p['saturation_n']:g} leaves {rows_n} of {self.ny} rows to the "
                              f"non-wetting core; it needs at least one, and two for the films")
        if (self.ny - rows_n) % 2:
            rows_n += 1 if rows_n < self.ny - 2 else -1  # equal films on both plates
        self.rows_n = rows_n
        self.A = 0.5 * rows_n * self.dx
        self.rho = (cfg["fluid"]["density"], cfg["non_wetting"]["density"])
        self.mu = (cfg["fluid"]["viscosity"], cfg["non_wetting"]["viscosity"])

    @property
    def dx(self) -> float:
        return 2 * self.L / self.ny

    @property
    def saturation_n(self) -> float:
        return self.rows_n / self.ny

    def mean_alone(self, phase: int) -> float:
        """U_M^a = L^2 rho_a g / (3 mu_a)."""
        return self.L**2 * self.rho[phase] * self.g / (3 * self.mu[phase])

    def domain(self) -> Domain:
        e = self.nw * self.dx
        lo = (0.0, -self.L - e) + ((0.0,) if self.dim == 3 else ())
        hi = (self.nx * self.dx, self.L + e) + ((self.nx * self.dx,) if self.dim == 3 else ())
        return Domain(lo=lo, hi=hi, periodic=(True, False) + ((True,) if self.dim == 3 else ()))

    def reference_scales(self) -> tuple[float, float]:
        return max(self.mean_alone(0), self.mean_alone(1)), 2 * self.L

    def build(self, rank: int, slab: tuple[float, float], axis: int) -> InitialParticles:
        counts = (self.nx, self.ny + 2 * self.nw) + ((self.nx,) if self.dim == 3 else ())
        ids, x = lattice_in_slab(counts, self.domain().lo, self.dx, axis, slab)
        y = x[:, 1]
        kind = np.where(np.abs(y) < self.L, FLUID, WALL)
        phase = np.where(np.abs(y) < self.A, 1, 0)
        zeros = np.zeros_like(x)
        return InitialParticles(ids=ids, x=x, kind=kind, u=zeros, wall_u=zeros.copy(),
                                phase=phase)

    # ------------------------------------------------------------------ validation
    def exact(self, y: np.ndarray) -> np.ndarray:
        return profile(y, self.A, self.L, self.g, self.rho[0], self.mu[0], self.rho[1],
                       self.mu[1])

    def relative_permeabilities(self, sim) -> dict[str, float]:
        P = sim.particles
        f = P.kind == FLUID
        s = []
        for a in (0, 1):
            on = f & (P.phase == a)
            s += [float(np.sum(on)), float(np.sum(P.u[on, 0]))]
        peak = float(np.max(self.exact(np.zeros(1))))
        err = self.exact(P.x[f, 1]) - P.u[f, 0]
        s += [float(np.sum(err**2)), float(np.sum(f))]
        g = sums_over_ranks(sim.comm, np.array(s))
        n_w, sum_w, n_n, sum_n, sq, n = g
        s_n = n_n / (n_n + n_w)
        out = {"kr_w": (1 - s_n) * (sum_w / n_w) / self.mean_alone(0),
               "kr_n": s_n * (sum_n / n_n) / self.mean_alone(1),
               "profile_rms_error": float(np.sqrt(sq / n)) / peak}
        return out

    def diagnostics(self, sim) -> dict[str, float]:
        return self.relative_permeabilities(sim)

    def finish(self, sim, outdir: Path) -> dict[str, Any]:
        m = self.mu[1] / self.mu[0]
        kr = self.relative_permeabilities(sim)
        s_n = self.saturation_n
        summary: dict[str, Any] = {"case": "layered_flow", "saturation_n": s_n,
                                   "viscosity_ratio": m, "resolution": self.ny,
                                   "time": sim.time, **kr}
        if self.rho[0] == self.rho[1]:
            kn, kw = yiotis(s_n, m)
            summary.update({"kr_n_exact": kn, "kr_w_exact": kw, "kr_n_error": kr["kr_n"] / kn
                            - 1, "kr_w_error": kr["kr_w"] / kw - 1})
        y, u = self.row_means(sim)
        from dsph.io.validation import write_validation

        return write_validation(outdir, sim.comm, summary,
                                lambda path: self._plot(path, y, u, m))

    def row_means(self, sim) -> tuple[np.ndarray, np.ndarray]:
        """Mean u_1 of each lattice row across the gap (reduced over ranks, not gathered)."""
        P = sim.particles
        f = P.kind == FLUID
        row = np.clip(((P.x[f, 1] + self.L) / self.dx).astype(int), 0, self.ny - 1)
        counts = np.bincount(row, minlength=self.ny).astype(float)
        sums = np.bincount(row, weights=P.u[f, 0], minlength=self.ny)
        g = sums_over_ranks(sim.comm, np.concatenate([counts, sums]))
        y = -self.L + (np.arange(self.ny) + 0.5) * self.dx
        with np.errstate(invalid="ignore"):
            return y, g[self.ny:] / g[:self.ny]

    def _plot(self, path: Path, y: np.ndarray, u: np.ndarray, m: float) -> None:
        from dsph.io.validation import pyplot

        plt = pyplot()
        fig, ax = plt.subplots(figsize=(4.5, 3.6))
        yy = np.linspace(-self.L, self.L, 400)
        ax.plot(self.exact(yy) / self.mean_alone(0), yy / self.L, "k-", label="closed form")
        ax.plot(u / self.mean_alone(0), y / self.L, "o", ms=3, mfc="none",
                label="SPH (row means)")
        ax.axhline(self.A / self.L, color="grey", lw=0.6)
        ax.axhline(-self.A / self.L, color="grey", lw=0.6)
        ax.set_xlabel("u_1 / U_M^w")
        ax.set_ylabel("y / L")
        ax.set_title(f"layered flow, M = {m:g}, S_n = {self.saturation_n:.3f}", fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(path, dpi=150)
        plt.close(fig)
