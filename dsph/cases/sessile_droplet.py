"""A sessile droplet: a drop of one fluid phase resting on a flat horizontal wall (the
substrate, normal +y) inside the other fluid, 2D or 3D; its static contact angle against
Young's (2.86), cos theta = (sigma_ns - sigma_ws) / sigma_wn.

The box is periodic along the wall (x, and z in 3D) and walled below (the substrate) and above.
Lattice sites sit at (i + 1/2) dx from the box's corner, so the wall ghost rows lie at
y = -dx/2, -3 dx/2, ... and the fluid rows at y = dx/2, 3 dx/2, ...: the wall surface is y = 0,
half a dx below the first fluid row (the cell of every particle, dx^dim, fills the fluid box
0 <= y < height exactly; the other builders place their walls the same way). The top wall is at
y = height.

The drop starts as a half-disc (half-sphere) of radius R0 centred on the wall surface in the
middle of the box, or as a square (cube) of the same area (volume) standing on the wall; at
rest, no gravity by default. Young's angle theta is measured through w: a w drop has the angle
alpha = theta inside it, an n drop alpha = 180 - theta. With gravity off the equilibrium drop is
a circular segment (spherical cap) of the initial area (volume) meeting the wall at alpha:
    2D: R^2 (alpha - sin alpha cos alpha) = pi R0^2 / 2,
    3D: R^3 (2 - 3 cos alpha + cos^3 alpha) = 2 R0^3,
base half-width R sin alpha, height R (1 - cos alpha). At alpha = 30 degrees the 2D drop is
4.16 R0 wide (3D: 3.39 R0) and 0.56 R0 high; at 180 degrees it is a disc of height 1.41 R0
(3D: a sphere, 1.59 R0): the default box, 7 R0 wide and 3 R0 high, holds both with room to
spare. The builder refuses a box in which the equilibrium or initial drop would come within
2 k h (two diffuse interfaces) of its periodic image or the top wall.

Diagnostics (reduced over ranks): the drop's height (its highest particle's centre plus dx/2,
the top of that particle's cell, above the wall surface), its base width (2D: the drop's
particles less than dx above the wall, times dx; 3D: the diameter of the disc of their area)
and the contact angle of the circular segment (spherical cap) of the drop's height and
area (volume): a cheap running estimate; tools/contact_angle.py fits the interface of a
snapshot (dsph/analysis/contact_angle.py).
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

WALL_SURFACE = 0.0  # y of the substrate's surface (module docstring)
PHASES = {"w": 0, "n": 1}
EQUILIBRIUM_DROP = 1e-4  # equilibrium: the kinetic energy down to this fraction of its peak


def half_volume(r0: float, dim: int) -> float:
    """Area of the half-disc (2D) or volume of the half-sphere (3D) of radius r0."""
    return 0.5 * math.pi * r0**2 if dim == 2 else 2.0 * math.pi * r0**3 / 3.0


def cap_shape(alpha: float, dim: int) -> float:
    """Area (2D) / volume (3D) of the circular segment / spherical cap of unit radius that
    meets its chord plane at the angle alpha [rad] inside it."""
    c = math.cos(alpha)
    if dim == 2:
        return alpha - math.sin(alpha) * c
    return math.pi * (2.0 - 3.0 * c + c**3) / 3.0


def cap_radius(alpha: float, volume: float, dim: int) -> float:
    """Radius R of the segment / cap of the given area / volume and inside angle alpha."""
    return (volume / cap_shape(alpha, dim)) ** (1.0 / dim)


def cap_height(alpha: float, volume: float, dim: int) -> float:
    return cap_radius(alpha, volume, dim) * (1.0 - math.cos(alpha))


def cap_base_half_width(alpha: float, volume: float, dim: int) -> float:
    return cap_radius(alpha, volume, dim) * math.sin(alpha)


def cap_angle(height: float, volume: float, dim: int) -> float:
    """Inside angle alpha [rad] of the segment / cap of the given height and area / volume:
    H^dim / V = (1 - cos a)^dim / cap_shape(a) grows monotonically from 0 (a -> 0) to
    4 / pi (2D) or 3 / (2 pi) (3D) at a = pi; NaN outside that range. 3D in closed form,
    H^3 / V = 3 (1 - c) / (pi (2 + c)); 2D by bisection."""
    if not (height > 0 and volume > 0):
        return math.nan
    q = height**dim / volume
    if dim == 3:
        c = (3.0 - 2.0 * math.pi * q) / (3.0 + math.pi * q)
        return math.acos(c) if -1.0 <= c <= 1.0 else math.nan
    if q >= 4.0 / math.pi:
        return math.nan
    lo, hi = 0.0, math.pi
    for _ in range(60):  # to pi / 2^60: far below any height's precision
        mid = 0.5 * (lo + hi)
        if (1.0 - math.cos(mid)) ** 2 / cap_shape(mid, 2) < q:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def inside_angle(theta_deg: float, drop: str) -> float:
    """The angle inside the drop [degrees] for Young's angle theta through w."""
    return theta_deg if drop == "w" else 180.0 - theta_deg


class SessileDroplet(Case):
    SCHEMA = {
        "drop": Key("str", "n", "which fluid phase forms the drop: n or w; Young's angle theta "
                    "is measured through w, so a w drop shows theta inside it and an n drop "
                    "180 - theta", choices=("n", "w")),
        "shape": Key("str", "half_disc", "initial shape: half_disc (half-sphere in 3D) of "
                     "radius R0 centred on the wall, or square (cube) of the same area (volume) "
                     "standing on the wall, or cap: the circular segment (spherical cap) of "
                     "that area (volume) at Young's angle, the equilibrium the run should "
                     "keep", choices=("half_disc", "square", "cap")),
        "radius": Key("float", 1e-3, "radius R0 [m] of the initial half-disc (half-sphere); "
                      "also L_ref of (3.68)", check=positive),
        "resolution": Key("int", 20, "R0 / dx", check=at_least(4)),
        "width": Key("float", 7.0, "period of the box along the wall (x, and z in 3D), in units "
                     "of R0: the 2D drop spreads to 4.16 R0 at 30 degrees inside it",
                     check=positive),
        "height": Key("float", 3.0, "height of the fluid box between the substrate and the top "
                      "wall, in units of R0: a 2D drop at 180 degrees stands 1.41 R0 high "
                      "(3D: 1.59 R0)", check=positive),
    }
    SECTIONS = frozenset({"non_wetting", "tension"})

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        if cfg["non_wetting"]["density"] is None:
            raise ConfigError(f"{cfg.source}: [non_wetting] density: a sessile droplet needs "
                              f"two fluids; set [non_wetting] density and viscosity")
        p = self.params
        self.R0 = p["radius"]
        self.n = p["resolution"]
        self.drop = p["drop"]
        self.drop_phase = PHASES[self.drop]
        self.nw = self.wall_layers()
        self.cols = int(round(p["width"] * self.n))
        self.rows = int(round(p["height"] * self.n))
        t = cfg["tension"]
        self.sigma = t["wn"]
        if self.sigma <= 0:
            raise ConfigError(f"{cfg.source}: [tension] wn: a sessile droplet needs sigma_wn > 0")
        cos_theta = (t["ns"] - t["ws"]) / self.sigma
        if not -1 <= cos_theta <= 1:
            raise ConfigError(f"{cfg.source}: [tension]: (ns - ws) / wn = {cos_theta:g} is no "
                              f"cosine; Young's equation has no contact angle for it")
        self.theta = math.degrees(math.acos(cos_theta))
        self.alpha = inside_angle(self.theta, self.drop)
        self.side = self.R0 * (0.5 * math.pi if self.dim == 2 else 2.0 * math.pi / 3.0) ** (
            1.0 / self.dim)  # the square's (cube's) side
        self._check_box(cfg)

    def _check_box(self, cfg) -> None:
        """Room for the initial and the equilibrium (Young's) drop: 2 k h from its periodic
        image and from the top wall."""
        p = self.params
        vol = half_volume(self.R0, self.dim)
        a = math.radians(self.alpha)
        square = p["shape"] == "square"
        base = max(2 * cap_base_half_width(a, vol, self.dim) if a > 0 else math.inf,
                   self.side if square else 2 * self.R0)
        top = max(cap_height(a, vol, self.dim) if a > 0 else 0.0,
                  self.side if square else self.R0)
        gap = 2 * self.support * cfg["sph"]["h_over_dx"] * self.dx
        need_w = (base + gap) / self.R0
        if self.cols * self.dx < base + gap:
            raise ConfigError(f"{cfg.source}: [sessile_droplet] width: {p['width']:g} R0 brings "
                              f"the drop (base up to {base / self.R0:.3g} R0 wide at "
                              f"{self.alpha:.3g} degrees inside it) within 2 k h of its "
                              f"periodic image; set width >= {math.ceil(need_w * 100) / 100:g}")
        need_h = (top + gap) / self.R0
        if self.rows * self.dx < top + gap:
            raise ConfigError(f"{cfg.source}: [sessile_droplet] height: {p['height']:g} R0 "
                              f"brings the drop (up to {top / self.R0:.3g} R0 high) within "
                              f"2 k h of the top wall; set height >= "
                              f"{math.ceil(need_h * 100) / 100:g}")

    @property
    def dx(self) -> float:
        return self.R0 / self.n

    def domain(self) -> Domain:
        e = self.nw * self.dx
        length = self.cols * self.dx
        top = self.rows * self.dx + e
        if self.dim == 2:
            return Domain(lo=(0.0, -e), hi=(length, top), periodic=(True, False))
        return Domain(lo=(0.0, -e, 0.0), hi=(length, top, length), periodic=(True, False, True))

    def reference_scales(self) -> tuple[float, float]:
        return 0.0, self.R0  # at rest: (3.68) keeps its capillary term sigma / (rho R0 drho)

    def centre(self) -> float:
        """x (and z) of the drop's axis: the middle of the periodic box."""
        return 0.5 * self.cols * self.dx

    def horizontal(self) -> list[int]:
        """The axes along the wall."""
        return [0] if self.dim == 2 else [0, 2]

    def in_drop(self, x: np.ndarray) -> np.ndarray:
        h = x[:, self.horizontal()] - self.centre()
        y = x[:, 1] - WALL_SURFACE
        if self.params["shape"] == "square":
            return np.all(np.abs(h) < 0.5 * self.side, axis=1) & (y < self.side)
        if self.params["shape"] == "cap":
            a = math.radians(self.alpha)
            r = cap_radius(a, half_volume(self.R0, self.dim), self.dim)
            return np.sum(h**2, axis=1) + (y + r * math.cos(a)) ** 2 < r**2
        return np.sum(h**2, axis=1) + y**2 < self.R0**2

    def build(self, rank: int, slab: tuple[float, float], axis: int) -> InitialParticles:
        counts = (self.cols, self.rows + 2 * self.nw) + ((self.cols,) if self.dim == 3 else ())
        ids, x = lattice_in_slab(counts, self.domain().lo, self.dx, axis, slab)
        y = x[:, 1]
        fluid = (y > WALL_SURFACE) & (y < self.rows * self.dx)
        kind = np.where(fluid, FLUID, WALL)
        drop = fluid & self.in_drop(x)
        other = 1 - self.drop_phase
        phase = np.where(drop, self.drop_phase, other)
        zeros = np.zeros_like(x)
        return InitialParticles(ids=ids, x=x, kind=kind, u=zeros, wall_u=zeros.copy(),
                                phase=phase)

    # ------------------------------------------------------------------ diagnostics
    def equilibrium(self) -> dict[str, float]:
        """Height and base width of the equilibrium drop at Young's angle (its initial
        area / volume as a circular segment / spherical cap)."""
        vol = half_volume(self.R0, self.dim)
        a = math.radians(self.alpha)
        if a <= 0.0:
            return {"height": 0.0, "base_width": math.inf}
        return {"height": cap_height(a, vol, self.dim),
                "base_width": 2 * cap_base_half_width(a, vol, self.dim)}

    def drop_measures(self, sim) -> dict[str, float]:
        """drop_height, drop_base_width, contact_angle_cap (through w): one sum and one
        maximum over ranks."""
        P = sim.particles
        drop = (P.kind == FLUID) & (P.phase == self.drop_phase)
        y = P.x[drop, 1] - WALL_SURFACE
        s = sums_over_ranks(sim.comm, np.array([np.sum(drop), np.sum(y < self.dx)], float))
        top = max_over_ranks(sim.comm, np.array([np.max(y, initial=-math.inf)]))[0]
        height = float(top + 0.5 * self.dx)
        cell = self.dx**self.dim
        if self.dim == 2:
            base = float(s[1] * self.dx)
        else:
            base = 2.0 * math.sqrt(float(s[1]) * self.dx**2 / math.pi)  # the layer's area
        alpha = math.degrees(cap_angle(height, float(s[0]) * cell, self.dim))
        theta = alpha if self.drop == "w" else 180.0 - alpha
        return {"drop_height": height, "drop_base_width": base, "contact_angle_cap": theta}

    def diagnostics(self, sim) -> dict[str, float]:
        return self.drop_measures(sim)

    def finish(self, sim, outdir: Path) -> dict[str, Any]:
        from dsph.io.diagnostics import read_diagnostics
        from dsph.io.validation import write_validation

        m = self.drop_measures(sim)
        eq = self.equilibrium()
        summary: dict[str, Any] = {
            "case": "sessile_droplet", "dim": self.dim, "kernel": self.cfg["sph"]["kernel"],
            "resolution": self.n, "drop": self.drop, "shape": self.params["shape"],
            "radius": self.R0, "sigma": self.sigma, "contact_angle": self.theta,
            "inside_angle": self.alpha, "time": sim.time, **m,
            "drop_height_exact": eq["height"], "drop_base_width_exact": eq["base_width"]}
        ke = None
        if sim.rank == 0:
            ke = kinetic_energy_drop(read_diagnostics(outdir))
        summary.update(sim.comm.bcast(ke, root=0) or {})
        has_rows = (outdir / "diagnostics.csv").exists()
        return write_validation(outdir, sim.comm, summary, (lambda path: self._plot(
            path, read_diagnostics(outdir), summary)) if has_rows else None)

    def _plot(self, path: Path, rows, summary: dict[str, Any]) -> None:
        from dsph.io.validation import pyplot

        if not len(rows):
            return
        plt = pyplot()
        fig, (ax, bx) = plt.subplots(1, 2, figsize=(8, 3.4))
        t = rows["time"]
        ke = rows["kinetic_energy"]
        ax.semilogy(t[ke > 0], ke[ke > 0])
        ax.axhline(EQUILIBRIUM_DROP * float(np.max(ke)), color="k", ls="--", lw=0.8,
                   label="peak / 1e4")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("kinetic energy [J]")
        ax.legend(fontsize=7)
        bx.plot(t, rows["contact_angle_cap"], label="cap of the drop's height and volume")
        bx.axhline(self.theta, color="k", lw=0.8, label="Young")
        bx.set_xlabel("t [s]")
        bx.set_ylabel("contact angle through w [deg]")
        bx.legend(fontsize=7)
        fig.suptitle(f"sessile droplet ({self.drop}), theta = {self.theta:g} deg, "
                     f"R0/dx = {self.n}", fontsize=9)
        fig.tight_layout()
        fig.savefig(path, dpi=150)
        plt.close(fig)


def kinetic_energy_drop(rows) -> dict[str, Any]:
    """Peak and last kinetic energy of a run's diagnostics, last / peak, and whether that is
    down to EQUILIBRIUM_DROP (the sessile droplet's equilibrium)."""
    if not len(rows) or "kinetic_energy" not in rows:
        return {}
    ke = rows["kinetic_energy"]
    peak = float(np.max(ke))
    last = float(ke[-1])
    ratio = last / peak if peak > 0 else math.nan
    return {"kinetic_energy_peak": peak,
            "kinetic_energy_peak_time": float(rows["time"][int(np.argmax(ke))]),
            "kinetic_energy": last, "kinetic_energy_ratio": ratio,
            "equilibrium": bool(ratio <= EQUILIBRIUM_DROP)}
