"""Lid-driven square cavity (§4.2), compared with Ghia, Ghia & Shin (1982).

Fluid in [0, L]^2 surrounded by wall ghosts k h thick; the top wall (y > L, between the side
walls; the corner blocks rest with the side walls) slides with U_lid along x. The viscosity
follows from the Reynolds number, mu = rho U_lid L / Re.
Velocity profiles on the vertical (x = L/2) and horizontal (y = L/2) centrelines are sampled with
Shepard interpolation (3.36) and compared with Ghia's tabulated values at their interior points
(the tabulated end points are the boundary conditions themselves and are left out).
"""

from __future__ import annotations

import csv
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from dsph.analysis.sampling import shepard_sample
from dsph.cases.base import Case, InitialParticles
from dsph.domain import Domain
from dsph.geometry.lattice import lattice_in_slab
from dsph.particles import FLUID, WALL
from dsph.schema import Derived, Key, at_least, positive


def _viscosity_from_reynolds(data: dict[str, dict[str, Any]]) -> float:
    p = data["cavity"]
    return data["fluid"]["density"] * p["lid_velocity"] * p["length"] / p["reynolds"]


def ghia_data(re: float) -> dict[str, np.ndarray] | None:
    """Ghia et al. (1982) centreline data for Re, or None if Re is not tabulated."""
    text = resources.files("dsph.data").joinpath("ghia1982.csv").read_text()
    out: dict[str, list[tuple[float, float]]] = {}
    for row in csv.DictReader(text.splitlines()):
        if float(row["re"]) == re:
            out.setdefault(row["line"], []).append((float(row["coord"]), float(row["value"])))
    if not out:
        return None
    return {k: np.array(sorted(v)) for k, v in out.items()}


class Cavity(Case):
    SCHEMA = {
        "length": Key("float", 1.0, "side L of the cavity [m]", check=positive),
        "resolution": Key("int", 100, "particles along a side, L / dx",
                          check=at_least(8)),
        "reynolds": Key("float", 100.0, "Re = rho U_lid L / mu; Ghia's data exist for 100, 400 "
                        "and 1000", check=positive),
        "lid_velocity": Key("float", 1.0, "lid speed U_lid [m/s]", check=positive),
    }
    DERIVED = {("fluid", "viscosity"): Derived("mu = rho U_lid L / Re, from [fluid] density "
                                               "and the [cavity] keys",
                                               _viscosity_from_reynolds)}

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        p = self.params
        self.L = p["length"]
        self.n = p["resolution"]
        self.U = p["lid_velocity"]
        self.re = p["reynolds"]
        self.nw = self.wall_layers()
        self.ghia = ghia_data(self.re)

    @property
    def dx(self) -> float:
        return self.L / self.n

    def domain(self) -> Domain:
        e = self.nw * self.dx
        return Domain(lo=(-e, -e), hi=(self.L + e, self.L + e), periodic=(False, False))

    def reference_scales(self) -> tuple[float, float]:
        return self.U, self.L

    def build(self, rank: int, slab: tuple[float, float], axis: int) -> InitialParticles:
        m = self.n + 2 * self.nw
        ids, x = lattice_in_slab((m, m), self.domain().lo, self.dx, axis, slab)
        inside = (x > 0.0).all(axis=1) & (x < self.L).all(axis=1)
        kind = np.where(inside, FLUID, WALL)
        wall_u = np.zeros_like(x)
        wall_u[self.lid(x, kind), 0] = self.U
        return InitialParticles(ids=ids, x=x, kind=kind, u=np.zeros_like(x), wall_u=wall_u)

    def lid(self, x: np.ndarray, kind: np.ndarray) -> np.ndarray:
        """The moving wall: the ghosts above the fluid between the side walls. The corner
        blocks stay at rest with the side walls: moving with the lid they dragged the fluid
        next to a side wall into it (at L/dx = 300 a particle went through the top-right
        corner within 66 steps)."""
        return ((kind == WALL) & (x[:, 1] > self.L) & (x[:, 0] > 0.0)
                & (x[:, 0] < self.L))

    def wall_penetration(self, sim) -> float:
        """How far the fluid reaches past the cavity's walls [dx]: the largest distance of a
        fluid particle outside [0, L]^2 (0 when none is outside; beyond 0.5 a particle is past
        the first row of wall ghosts). Collective."""
        from dsph.parallel.reductions import max_over_ranks

        P = sim.particles
        x = P.x[P.kind == FLUID]
        past = np.maximum(-x, x - self.L).max() if x.size else -np.inf
        return float(max(max_over_ranks(sim.comm, np.array([past]))[0], 0.0)) / self.dx

    # ------------------------------------------------------------------ validation
    def sample_centrelines(self, sim, coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """u(x = L/2, y = coords) and v(x = coords, y = L/2), normalised by U_lid."""
        fields = sim.state_fields()  # first: it may re-home and reorder the particles
        P = sim.particles
        f = P.kind == FLUID
        num = sim.num
        c = coords * self.L
        half = np.full_like(c, 0.5 * self.L)
        pts = np.concatenate([np.column_stack([half, c]), np.column_stack([c, half])])
        vals = shepard_sample(sim.comm, pts, P.x[f], P.u[f], fields.number_density[f],
                              num.h, num.kernel_id, num.alpha, num.support)
        k = len(coords)
        return vals[:k, 0] / self.U, vals[k:, 1] / self.U

    def ghia_rms(self, sim) -> tuple[float, float]:
        """RMS difference to Ghia's interior points on both centrelines, in units of U_lid."""
        g = self.ghia
        assert g is not None
        ug, vg = g["u_vertical"], g["v_horizontal"]
        ui = (ug[:, 0] > 0) & (ug[:, 0] < 1)
        vi = (vg[:, 0] > 0) & (vg[:, 0] < 1)
        u_sph, _ = self.sample_centrelines(sim, ug[ui, 0])
        _, v_sph = self.sample_centrelines(sim, vg[vi, 0])
        return (float(np.sqrt(np.mean((u_sph - ug[ui, 1]) ** 2))),
                float(np.sqrt(np.mean((v_sph - vg[vi, 1]) ** 2))))

    def diagnostics(self, sim) -> dict[str, float]:
        row: dict[str, float] = {"wall_penetration": self.wall_penetration(sim)}
        if self.ghia is not None:
            row["ghia_rms_u"], row["ghia_rms_v"] = self.ghia_rms(sim)
        return row

    def finish(self, sim, outdir: Path) -> dict[str, Any]:
        coords = np.linspace(0.5 / self.n, 1 - 0.5 / self.n, 4 * self.n)
        u_line, v_line = self.sample_centrelines(sim, coords)
        summary: dict[str, Any] = {"case": "cavity", "reynolds": self.re,
                                   "resolution": self.n, "time": sim.time,
                                   "wall_penetration": self.wall_penetration(sim)}
        if self.ghia is not None:
            summary["ghia_rms_u"], summary["ghia_rms_v"] = self.ghia_rms(sim)
        from dsph.io.validation import write_validation

        return write_validation(outdir, sim.comm, summary, lambda path: self._plot(
            path, coords, u_line, v_line, sim.time))

    def _plot(self, path: Path, coords, u_line, v_line, t: float) -> None:
        from dsph.io.validation import pyplot

        plt = pyplot()
        fig, ax = plt.subplots(figsize=(5.5, 5))
        ax.plot(u_line, coords, "b-", label="SPH $U_1(X_1=L/2)$")
        ax.plot(coords, v_line, "k-", label="SPH $U_2(X_2=L/2)$")
        if self.ghia is not None:
            ug, vg = self.ghia["u_vertical"], self.ghia["v_horizontal"]
            ax.plot(ug[:, 1], ug[:, 0], "rs", ms=4, mfc="none", label="Ghia et al. (1982) u")
            ax.plot(vg[:, 0], vg[:, 1], "gs", ms=4, mfc="none", label="Ghia et al. (1982) v")
        ax.set_xlabel("$U/U_{lid}$  or  $X_1/L$")
        ax.set_ylabel("$X_2/L$  or  $U_2/U_{lid}$")
        ax.set_title(f"Lid-driven cavity, Re = {self.re:g}, L/dx = {self.n}, t = {t:.3g} s")
        ax.legend(fontsize=7, loc="lower right")
        fig.tight_layout()
        fig.savefig(path, dpi=130)
        plt.close(fig)
