"""Transient plane Poiseuille flow between static plates (§4.1).

Plates at y = 0 and y = L, periodic along x, body acceleration g e_x, start from rest.
Series solution (Morris & Fox), truncated after n = 100 as in the thesis:
U(y, t) = g rho/(2 mu) y (L - y)
          - Σ_n 4 g rho L^2 / (mu pi^3 (2n+1)^3) sin((2n+1) pi y / L)
                * exp(-(2n+1)^2 pi^2 mu t / (rho L^2))
(written with the sign that makes U >= 0 for g > 0; the thesis prints the mirror image).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dsph.cases.base import Case, InitialParticles
from dsph.domain import Domain
from dsph.geometry.lattice import lattice_in_slab
from dsph.particles import FLUID, WALL
from dsph.schema import ConfigError, Key, at_least, non_negative_entries, positive


def series_velocity(y: np.ndarray, t: float, g: float, rho: float, mu: float, L: float,
                    terms: int = 101) -> np.ndarray:
    """Transient velocity U_1(y, t) of plane Poiseuille flow started from rest."""
    y = np.asarray(y, dtype=float)
    u = g * rho / (2.0 * mu) * y * (L - y)
    n = np.arange(terms)[:, None]
    k = 2 * n + 1
    u -= np.sum(4.0 * g * rho * L**2 / (mu * np.pi**3 * k**3)
                * np.sin(k * np.pi * y[None, :] / L)
                * np.exp(-(k**2) * np.pi**2 * mu * t / (rho * L**2)), axis=0)
    return u


class Poiseuille(Case):
    SCHEMA = {
        "width": Key("float", 1.0, "plate separation L [m]", check=positive),
        "resolution": Key("int", 20, "particles across the gap, L / dx", check=lambda v: None
                          if v >= 4 else "must be >= 4"),
        "columns": Key("int", 12, "particle columns along the periodic flow direction",
                       check=at_least(1)),
        "check_times": Key("floats", [2.0, 10.0, 30.0], "times [s] at which the profile is "
                           "compared with the series solution", check=non_negative_entries),
    }

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        p = self.params
        self.L = p["width"]
        self.nx = p["columns"]
        self.ny = p["resolution"]
        self.nw = self.wall_layers()
        self.g = cfg["body_force"]["acceleration"][0]
        self.rho = cfg["fluid"]["density"]
        self.mu = cfg["fluid"]["viscosity"]
        self.checks: list[dict[str, Any]] = []
        self._pending = sorted(p["check_times"])

    @property
    def dx(self) -> float:
        return self.L / self.ny

    @property
    def peak(self) -> float:
        """Steady centreline speed g rho L^2 / (8 mu)."""
        return self.g * self.rho * self.L**2 / (8.0 * self.mu)

    def domain(self) -> Domain:
        lo = (0.0, -self.nw * self.dx) + ((0.0,) if self.dim == 3 else ())
        hi = (self.nx * self.dx, self.L + self.nw * self.dx) + (
            (self.nx * self.dx,) if self.dim == 3 else ())
        return Domain(lo=lo, hi=hi, periodic=(True, False) + ((True,) if self.dim == 3 else ()))

    def reference_scales(self) -> tuple[float, float]:
        if self.g <= 0:
            raise ConfigError(f"{self.cfg.source}: [body_force] acceleration: Poiseuille flow "
                              f"needs a positive x component, got {self.g!r}")
        return self.peak, self.L

    def build(self, rank: int, slab: tuple[float, float], axis: int) -> InitialParticles:
        counts = (self.nx, self.ny + 2 * self.nw) + ((self.nx,) if self.dim == 3 else ())
        origin = self.domain().lo
        ids, x = lattice_in_slab(counts, origin, self.dx, axis, slab)
        y = x[:, 1]
        kind = np.where((y > 0.0) & (y < self.L), FLUID, WALL)
        zeros = np.zeros_like(x)
        return InitialParticles(ids=ids, x=x, kind=kind, u=zeros, wall_u=zeros.copy())

    # ------------------------------------------------------------------ validation
    def _fluid(self, sim):
        P = sim.particles
        f = P.kind == FLUID
        return P.x[f, 1], P.u[f, 0]

    def _errors(self, sim) -> dict[str, float]:
        from mpi4py import MPI

        y, ux = self._fluid(sim)
        exact = series_velocity(y, sim.time, self.g, self.rho, self.mu, self.L)
        err = float(np.max(np.abs(ux - exact), initial=0.0)) / self.peak
        shape = 4.0 * y * (self.L - y) / self.L**2
        centre = np.abs(y - 0.5 * self.L) < self.dx
        s = np.array([np.sum(ux[centre] / shape[centre]), float(centre.sum())])
        tot = np.empty_like(s)
        sim.comm.Allreduce(s, tot, op=MPI.SUM)
        return {
            "profile_error": float(sim.comm.allreduce(err, op=MPI.MAX)),
            "centreline_speed": float(tot[0] / tot[1]) if tot[1] else float("nan"),
        }

    def diagnostics(self, sim) -> dict[str, float]:
        d = self._errors(sim)
        d["centreline_error"] = abs(d["centreline_speed"] / self.peak - 1.0)
        return d

    def on_step(self, sim) -> None:
        while self._pending and sim.time >= self._pending[0] - 1e-12:
            wanted = self._pending.pop(0)
            e = self._errors(sim)
            self.checks.append({"time_requested": wanted, "time": sim.time,
                                "profile_error": e["profile_error"],
                                "profile": self._profile(sim)})

    def state(self) -> dict[str, Any]:
        return {"checks": self.checks, "pending": self._pending}

    def restore(self, state: dict[str, Any]) -> None:
        self.checks = state["checks"]
        self._pending = state["pending"]

    def _profile(self, sim) -> list[list[float]]:
        """Row-averaged u_x(y) of the fluid (reduced over ranks)."""
        from mpi4py import MPI

        y, ux = self._fluid(sim)
        rows = np.clip((y / self.dx).astype(int), 0, self.ny - 1)
        s = np.zeros((2, self.ny))
        np.add.at(s[0], rows, ux)
        np.add.at(s[1], rows, 1.0)
        tot = np.empty_like(s)
        sim.comm.Allreduce(s, tot, op=MPI.SUM)
        centres = (np.arange(self.ny) + 0.5) * self.dx
        with np.errstate(invalid="ignore"):
            return [centres.tolist(), (tot[0] / tot[1]).tolist()]

    def finish(self, sim, outdir: Path) -> dict[str, Any]:
        d = self.diagnostics(sim)
        y, ux = self._fluid(sim)
        steady = self.g * self.rho / (2 * self.mu) * y * (self.L - y)
        from mpi4py import MPI

        from dsph.io.validation import write_validation

        steady_err = float(sim.comm.allreduce(
            float(np.max(np.abs(ux - steady), initial=0.0)) / self.peak, op=MPI.MAX))
        final_profile = self._profile(sim)
        summary = {
            "case": "poiseuille", "resolution": self.ny, "time": sim.time,
            "steady_peak_speed": self.peak,
            "centreline_speed": d["centreline_speed"],
            "centreline_error": d["centreline_error"],
            "profile_error_vs_series": d["profile_error"],
            "profile_error_vs_steady": steady_err,
            "checks": [{k: v for k, v in c.items() if k != "profile"} for c in self.checks],
        }
        return write_validation(outdir, sim.comm, summary,
                                lambda path: self._plot(path, final_profile, sim.time))

    def _plot(self, path: Path, final_profile, t_final: float) -> None:
        from dsph.io.validation import pyplot

        plt = pyplot()
        fig, ax = plt.subplots(figsize=(6, 4.5))
        yy = np.linspace(0, self.L, 201)
        series = [(c["time"], c["profile"]) for c in self.checks] + [(t_final, final_profile)]
        for i, (t, prof) in enumerate(series):
            colour = f"C{i}"
            ax.plot(series_velocity(yy, t, self.g, self.rho, self.mu, self.L), yy, "-",
                    color=colour, lw=1, label=f"series, t = {t:.3g} s")
            ax.plot(prof[1], prof[0], "o", ms=3, color=colour, label=f"SPH, t = {t:.3g} s")
        ax.set_xlabel("$U_1$ [m/s]")
        ax.set_ylabel("$X_2$ [m]")
        ax.set_title(f"Poiseuille flow, L/dx = {self.ny} (cf. thesis Fig. 4.2)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(path, dpi=130)
        plt.close(fig)
