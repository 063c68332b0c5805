"""Body-force driven flow through a porous microstructure (thesis §4.3 and chapter 5): the
common case behind the sphere_packing, fibres, image and plane_channel builders.

The geometry (a `dsph.geometry.microstructure.Microstructure`) says where the solid is; lattice
sites in the pores become fluid, sites in the solid within the kernel support k h of the
surface become wall ghosts, deeper solid holds no particle. Macroscopic quantities over the
sample volume V (the periodic box, or the gap of a channel):
    filter velocity (nodal average (4.5))   q = (dx^d / V) Σ_fluid u
    intrinsic / apparent permeability (4.4) k = mu q_1 / (rho g)   (q_1 along the drive)
    the other components of q give the column of the permeability tensor for this drive;
    Reynolds number Re = rho |q| D / mu, Mach number max|u| / c, driving force J_1 = rho g;
    hydraulic tortuosity upper bound T_M = <|u|> / <u_1> (§5.3);
    drag on the solid F^D split into form drag and skin friction (5.4), per unit volume,
    and its ratio to the body force on the fluid (1 at steady state).
The discretised porosity N_f dx^d / V is reported next to the geometry's exact one.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dsph.analysis import measures
from dsph.cases.base import Case, InitialParticles
from dsph.domain import Domain
from dsph.geometry.lattice import lattice_in_slab
from dsph.geometry.microstructure import GeometryError, Microstructure
from dsph.parallel import reductions
from dsph.particles import FLUID, WALL
from dsph.schema import ConfigError


class PorousFlow(Case):
    """Subclasses build their Microstructure and hand it, with dx, to _set_geometry."""

    geometry: Microstructure

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        self.rho = cfg["fluid"]["density"]
        self.mu = cfg["fluid"]["viscosity"]
        g = np.asarray(cfg["body_force"]["acceleration"] or [0.0] * self.dim, dtype=float)
        self.g_vec = g
        self.g = float(np.linalg.norm(g))
        self.drive = int(np.argmax(np.abs(g)))
        if self.g == 0.0:
            raise ConfigError(f"{cfg.source}: [body_force] acceleration: the flow needs a "
                              f"body force; give a non-zero vector, e.g. [0.01, 0, 0]")

    # geometry ----------------------------------------------------------------
    def _set_geometry(self, geometry: Microstructure, dx: float) -> None:
        self.geometry = geometry
        self._dx = dx
        extent = np.subtract(geometry.hi, geometry.lo) / dx
        counts = np.rint(extent).astype(int)
        if np.any(np.abs(extent - counts) > 1e-6) or np.any(counts < 1):
            raise ConfigError(f"{self.cfg.source}: [{self.cfg.builder}] the box "
                              f"{np.subtract(geometry.hi, geometry.lo)} m is not a whole "
                              f"number of particle spacings dx = {dx:g} m; adjust the "
                              f"resolution")
        self.counts = tuple(int(c) for c in counts)
        if geometry.dim != self.dim:
            raise ConfigError(f"{self.cfg.source}: [case] dim: this geometry is "
                              f"{geometry.dim}D; set dim = {geometry.dim}")

    @property
    def dx(self) -> float:
        return self._dx

    @property
    def shell(self) -> float:
        return self.support * self.cfg["sph"]["h_over_dx"] * self.dx

    def domain(self) -> Domain:
        g = self.geometry
        return Domain(lo=tuple(g.lo), hi=tuple(g.hi), periodic=tuple(g.periodic))

    def reference_scales(self) -> tuple[float, float]:
        # three times the mean pore speed of the geometry's estimated permeability
        g = self.geometry
        k = g.permeability_estimate()
        return 3.0 * k * self.rho * self.g / (self.mu * g.porosity), g.length_scale

    def build(self, rank: int, slab: tuple[float, float], axis: int) -> InitialParticles:
        ids, x = lattice_in_slab(self.counts, tuple(self.geometry.lo), self.dx, axis, slab)
        try:
            dist = self.geometry.signed_distance(x, depth=self.shell + self.dx)
        except GeometryError as err:
            raise ConfigError(f"{self.cfg.source}: [{self.cfg.builder}] {err}") from None
        keep = dist >= -self.shell
        ids, x, dist = ids[keep], x[keep], dist[keep]
        kind = np.where(dist > 0.0, FLUID, WALL)
        zeros = np.zeros_like(x)
        return InitialParticles(ids=ids, x=x, kind=kind, u=zeros, wall_u=zeros.copy())

    # macroscopic quantities ----------------------------------------------------
    def macroscopic(self, sim) -> dict[str, float]:
        """Filter velocity, permeability, Re, Ma, T_M over all ranks (collective)."""
        P = sim.particles
        f = P.kind == FLUID
        u = P.u[f]
        speed = np.sqrt(np.einsum("ij,ij->i", u, u))
        on_fluid_p, on_fluid_v = measures.wall_forces(sim)
        sums = np.concatenate([u.sum(axis=0), [speed.sum(), float(f.sum())],
                               on_fluid_p, on_fluid_v])
        tot = reductions.sums_over_ranks(sim.comm, sums)
        top = reductions.max_over_ranks(sim.comm, np.array([speed.max(initial=0.0),
                                                            P.c2.max(initial=0.0)]))
        d = self.dim
        V = self.geometry.sample_volume
        n_fluid = tot[d + 1]
        # drag on the solid per unit sample volume (5.4): reaction to the walls' forces
        form = -tot[d + 2:2 * d + 2][self.drive] / V
        skin = -tot[2 * d + 2:3 * d + 2][self.drive] / V
        q = tot[:d] * self.dx**d / V
        drive = self.drive
        # k . g_hat (the tensor's column j when g is along +-e_j)
        k = self.mu * q / (self.rho * self.g) * np.sign(self.g_vec[drive])
        D = self.geometry.length_scale
        out = {"q_1": float(q[drive]), "permeability": float(k[drive]),
               "k_over_D2": float(k[drive] / D**2),
               "reynolds": float(self.rho * np.linalg.norm(q) * D / self.mu),
               "mach": float(top[0] / math.sqrt(top[1])), "J_1": self.rho * self.g,
               "tortuosity_bound": float(tot[d] / tot[drive]) if tot[drive] else math.nan,
               "porosity_discretised": float(n_fluid * self.dx**d / V),
               "drag_form": float(form), "drag_skin": float(skin),
               "drag_total": float(form + skin),
               # steady state: the drag balances the body force on the fluid, rho g V_f / V
               "drag_over_body_force": float((form + skin)
                                             / (self.rho * self.g * n_fluid * self.dx**d / V))}
        for a in range(d):
            if a != drive:
                out[f"k_{'xyz'[a]}{'xyz'[drive]}"] = float(k[a])
        return out

    def diagnostics(self, sim) -> dict[str, float]:
        return self.macroscopic(sim)

    def finish(self, sim, outdir: Path) -> dict[str, Any]:
        summary = {"case": self.cfg.builder, "geometry": self.geometry.describe(),
                   "resolution_dx": self.dx, "time": sim.time,
                   "drive_axis": "xyz"[self.drive], **self.macroscopic(sim),
                   "carman_kozeny_k_over_D2": self.carman_kozeny_k_over_D2(),
                   "length_scale": self.geometry.length_scale_name, **self.extra_summary()}
        from dsph.io.validation import write_validation

        return write_validation(outdir, sim.comm, summary)

    def extra_summary(self) -> dict[str, Any]:
        """Builder-specific entries of validation.json (e.g. a closed-form permeability)."""
        return {}

    def carman_kozeny_k_over_D2(self) -> float:
        phi = self.geometry.porosity
        return phi**3 / (180.0 * (1.0 - phi) ** 2) if phi < 1.0 else math.inf
