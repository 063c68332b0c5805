"""Saturation-controlled primary drainage of a porous sample (thesis §6.2, Fig. 6.1).

Along e1, in this order (periodic along e2):

    upstream piston | n reservoir | sample Omega_cuc (L_W x L_H) | barrier | w reservoir | piston
         -> U_P                                                               -> U_P

(2D as the thesis; in 3D the same along e1, periodic along e2 and e3.)

- the sample: grains (fibres in 2D, spheres in 3D) inside [0, L_W] x [0, L_H) (x [0, L_D),
  periodic along e3 as well), initially saturated with the wetting phase w but for its first
  k h, where the non-wetting reservoir's fluid reaches in, so that the w/n interface's band
  lies in the sample (a_wn = L_H / (L_W L_H) = 1 / L_W at t = 0, §6.3.1);
- the reservoirs of the non-wetting phase n (upstream) and of w (downstream), each closed by a
  piston, a wall k h thick that moves at U_P e1; both move together, so volume enters the
  sample at U_P L_H and the same volume leaves it: the drainage is saturation-controlled;
- the microporous barrier between the sample and the w reservoir: a solid plate with a regular
  row of channels narrower than the pore throats (8 dx in the thesis; square holes on a
  regular grid in 3D), whose entry pressure
  2 sigma_wn cos(theta) / w_c holds the non-wetting phase back. The run ends at breakthrough,
  when non-wetting fluid has passed the barrier (`stopped_by: breakthrough`), or at t_end.

The case is given in the terms of §6.2.2: the mixed capillary number Ca = mu_n U_P / sigma_wn
(6.1), the viscosity ratio M = mu_n / mu_w, the largest mixed Reynolds number
max(Re) = max(rho) U_P m_N / min(mu) and the resolution m_N / dx, m_N the mean pore-throat
size; from them

    mu_n = sqrt(max(rho) Ca sigma_wn m_N / (max(Re) min(1, 1/M))),  mu_w = mu_n / M,
    U_P = Ca sigma_wn / mu_n.

Every diagnostics row carries the measures of §6.2.3 over the sample, with the phase averages
of (6.2) (P_C^cuc) and of the reservoirs (6.3) (P_C^res), P_C^ref = 2 cos(theta) sigma_wn /
m_N, the specific areas a_wn, a_ns (per sample volume), the viscous forces along e1 in the
sample, F^V_fs (on the fluids from the solid) and F^V_wn (on w from n), the share
|F^V_wn| / (|F^V_wn| + |F^V_fs|) of the fluid-fluid coupling in the resistance (Fig. 6.9), and
the pistons' positions and the non-wetting front (the largest x1 of a non-wetting particle).
"""

from __future__ import annotations

import functools
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from dsph.analysis import measures, two_phase
from dsph.analysis.distributed_clusters import analyse_simulation
from dsph.analysis.references import sc_spheres_k_over_d2, square_cylinders_k_over_d2
from dsph.analysis.throats import packing_statistics
from dsph.cases.base import Case, InitialParticles
from dsph.domain import Domain
from dsph.geometry.fibres import DRAINAGE, DRAINAGE_REDUCED, drainage_sample
from dsph.geometry.lattice import lattice_in_slab
from dsph.geometry.microstructure import GeometryError
from dsph.geometry.packing import GrainPacking, load_packing
from dsph.io.clusters import write_cluster_csv, write_cluster_json
from dsph.numerics import SimulationError
from dsph.parallel import reductions
from dsph.particles import FLUID, WALL
from dsph.schema import ConfigError, Derived, Key, at_least, positive

log = logging.getLogger("dsph")
W, N, S = 0, 1, 2


def _viscosities(data: dict[str, dict[str, Any]]) -> tuple[float, float]:
    """(mu_n, mu_w) from Ca, M, max(Re), sigma_wn, the densities and m_N (module docstring)."""
    p = data["drainage"]
    rho = max(data["fluid"]["density"], data["non_wetting"]["density"] or 0.0)
    sigma = data["tension"]["wn"]
    ca, m, re = p["capillary_number"], p["viscosity_ratio"], p["reynolds"]
    mu_n = math.sqrt(rho * ca * sigma * mean_throat_size(data) / (re * min(1.0, 1.0 / m)))
    return mu_n, mu_n / m


def piston_velocity(data: dict[str, dict[str, Any]]) -> float:
    """U_P = Ca sigma_wn / mu_n (6.1)."""
    return data["drainage"]["capillary_number"] * data["tension"]["wn"] / _viscosities(data)[0]


@functools.lru_cache(maxsize=8)
def _preset_or_file(name: str) -> GrainPacking:
    """Microstructure A, B or C of Table 6.1, or a packing file (.npz, save_packing)."""
    if name in DRAINAGE or name in DRAINAGE_REDUCED:
        return drainage_sample(name)
    return load_packing(Path(name))


def sample_packing(p: dict[str, Any], dim: int, where: str) -> GrainPacking | None:
    """The sample's grains from the [drainage] keys: the `packing` preset or file, or the
    `grains` rows in `sample`; None for an empty sample. The packing's box is the sample."""
    if p["packing"] is not None and p["grains"]:
        raise ConfigError(f"{where}: [drainage] packing and grains: give one of them")
    if p["packing"] is not None:
        try:
            packing = _preset_or_file(p["packing"])
        except (GeometryError, OSError) as err:
            raise ConfigError(f"{where}: [drainage] packing: {err}; give one of "
                              f"{', '.join([*DRAINAGE, *DRAINAGE_REDUCED])} or a packing file "
                              f"(.npz)") from None
        if len(packing.box) != dim or packing.periodic != (False,) + (True,) * (dim - 1):
            raise ConfigError(f"{where}: [drainage] packing: {p['packing']!r} is a "
                              f"{len(packing.box)}D packing with periodic axes "
                              f"{packing.periodic}; the {dim}D sample needs e1 bounded and "
                              f"the others periodic")
        if p["sample"] is not None and not np.allclose(p["sample"], packing.box, rtol=1e-9):
            raise ConfigError(f"{where}: [drainage] sample: the packing's box is "
                              f"{list(packing.box)}; leave sample out or give that")
        return packing
    if p["sample"] is None:
        raise ConfigError(f"{where}: [drainage] sample: give the sample's size, or a packing")
    if not p["grains"]:
        return None
    rows = np.asarray(p["grains"], dtype=float)
    if rows.shape[1] != dim + 1:
        row = "[x1, x2, D]" if dim == 2 else "[x1, x2, x3, D]"
        raise ConfigError(f"{where}: [drainage] grains: in {dim}D every row is {row}; got rows "
                          f"of {rows.shape[1]} numbers")
    if np.any(rows[:, dim] <= 0):
        raise ConfigError(f"{where}: [drainage] grains: every diameter must be > 0")
    centres = rows[:, :dim].copy()
    for k in range(1, dim):
        centres[:, k] %= p["sample"][k]
    try:
        return GrainPacking(centres, rows[:, dim], p["sample"], (False,) + (True,) * (dim - 1))
    except GeometryError as err:
        raise ConfigError(f"{where}: [drainage] grains: {err}") from None


def mean_throat_size(data: dict[str, dict[str, Any]]) -> float:
    """m_N: [drainage] throat_size, or the Gaussian fit of the packing's throat sizes
    (§6.2.2, dsph.analysis.throats)."""
    p = data["drainage"]
    if p["throat_size"] is not None:
        return p["throat_size"]
    packing = sample_packing(p, data["case"]["dim"], "[drainage]")
    if packing is None or len(packing.diameters) < 3:
        raise ConfigError("[drainage] throat_size: the sample has too few grains for throat "
                          "statistics; give m_N as throat_size")
    try:
        return packing_statistics(packing).m_N
    except ValueError as err:
        raise ConfigError(f"[drainage] throat_size: {err}; give m_N as throat_size") from None


SATURATION_SLICES = 20  # Delta X1 = L_W / 20 (Figs. 6.7, 6.11, 6.12)
PRESSURE_SLICES = 50  # Delta X1 = L_W / 50 (Fig. 6.14)
PICTURE_CODES = {0: "empty", 1: "solid", 2: "w", 3: "n", 4: "piston"}


def saturation_profile(comm, P, length: float, slices: int) -> dict[str, Any]:
    """S_w in `slices` equal slices of the sample [0, length) along e1 (particle counts)."""
    f = (P.kind == FLUID) & (P.x[:, 0] >= 0.0) & (P.x[:, 0] < length)
    k = np.minimum((P.x[f, 0] / length * slices).astype(np.int64), slices - 1)
    w = P.phase[f] == W
    counts = np.concatenate([np.bincount(k[w], minlength=slices),
                             np.bincount(k[~w], minlength=slices)]).astype(float)
    g = reductions.sums_over_ranks(comm, counts)
    n_w, n_n = g[:slices], g[slices:]
    edges = np.linspace(0.0, length, slices + 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {"lo": edges[:-1], "hi": edges[1:], "S_w": n_w / (n_w + n_n),
                "S_w_sample": float(n_w.sum() / (n_w.sum() + n_n.sum()))}


def pressure_profile(comm, P, pressure: np.ndarray, lo: float, hi: float, width: float
                     ) -> dict[str, np.ndarray]:
    """Mean and standard deviation of the fluid pressure in slices `width` wide along e1
    from lo to hi."""
    slices = max(1, int(math.ceil((hi - lo) / width - 1e-9)))
    f = (P.kind == FLUID) & (P.x[:, 0] >= lo) & (P.x[:, 0] < lo + slices * width)
    k = np.minimum(((P.x[f, 0] - lo) / width).astype(np.int64), slices - 1)
    p = pressure[f]
    parts = [np.bincount(k, minlength=slices), np.bincount(k, weights=p, minlength=slices),
             np.bincount(k, weights=p * p, minlength=slices)]
    n, s, s2 = np.split(reductions.sums_over_ranks(comm, np.concatenate(parts)), 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = s / n
        std = np.sqrt(np.maximum(s2 / n - mean * mean, 0.0))
    edges = lo + width * np.arange(slices + 1)
    return {"lo": edges[:-1], "hi": edges[1:], "mean": mean, "std": std, "count": n}


def write_profiles(path: Path, time: float, sat: dict[str, Any], pre: dict[str, np.ndarray]
                   ) -> None:
    """One CSV: rows `saturation` (S_w per slice) and `pressure` (mean and std per slice)."""
    lines = [f"# time = {time!r} s; saturation over L_W / {SATURATION_SLICES} slices of the "
             f"sample, pressure over L_W / {PRESSURE_SLICES} slices from piston to piston "
             f"(at t = 0)", "profile,x1_lo,x1_hi,S_w,p_mean,p_std,particles"]
    for lo, hi, s in zip(sat["lo"], sat["hi"], sat["S_w"], strict=True):
        lines.append(f"saturation,{float(lo)!r},{float(hi)!r},{float(s)!r},,,")
    for lo, hi, m, sd, c in zip(pre["lo"], pre["hi"], pre["mean"], pre["std"], pre["count"],
                                strict=True):
        lines.append(f"pressure,{float(lo)!r},{float(hi)!r},,{float(m)!r},{float(sd)!r},"
                     f"{int(c)}")
    path.write_text("\n".join(lines) + "\n")


def save_phase_picture(path: Path, img: np.ndarray, title: str) -> None:
    """PNG of the phases: solid grey, w light blue, n dark red, pistons black."""
    from matplotlib.colors import ListedColormap

    from dsph.io.validation import pyplot

    plt = pyplot()
    cmap = ListedColormap(["white", "0.45", "#9ecae1", "#a50f15", "black"])
    n1, n2 = img.shape
    fig, ax = plt.subplots(figsize=(min(12.0, 2.0 + 8.0 * n1 / max(n1, n2)),
                                    min(8.0, 1.0 + 6.0 * n2 / max(n1, n2))))
    ax.imshow(img.T, origin="lower", cmap=cmap, vmin=-0.5, vmax=4.5, interpolation="nearest")
    ax.set_title(title, fontsize=9)
    ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


class Drainage(Case):
    SCHEMA = {
        "packing": Key("str", None, "the sample: microstructure A, B or C of Table 6.1 "
                       "(20 x 15 mm, dsph.geometry.fibres.DRAINAGE), the reduced C30 (30 "
                       "fibres, 12 x 8.7 mm) or C15 (15 fibres, 6 x 8.7 mm) of "
                       "DRAINAGE_REDUCED, or a packing file "
                       "(.npz of dsph.geometry.packing.save_packing, e1 bounded, the other "
                       "axes periodic); or leave it out and give sample and grains",
                       optional=True),
        "sample": Key("floats", None, "sample size [L_W, L_H] (2D) or [L_W, L_H, L_D] (3D) "
                      "[m]: L_W along the flow e1, the others across it (periodic); default: "
                      "the packing's box", optional=True),
        "grains": Key("rows", [], "the sample's grains without a packing [m]: fibres "
                      "[x1, x2, D] in 2D, spheres [x1, x2, x3, D] in 3D; x1 in [0, L_W]"),
        "throat_size": Key("float", None, "mean pore-throat size m_N [m]; default: the "
                           "Gaussian fit of the sample's Delaunay throats (§6.2.2)",
                           optional=True, check=positive),
        "permeability": Key("float", None, "intrinsic permeability k_I of the sample [m^2] "
                            "(e.g. from a single-phase run on it), for the sound speed: the "
                            "viscous drop max(mu) U_P L_W / k_I across the sample must fit "
                            "[sph] pressure_density_variation; default: a square (2D) or "
                            "simple cubic (3D) array of the sample's porosity and mean grain "
                            "diameter (Sangani & Acrivos; Zick & Homsy)", optional=True,
                            check=positive),
        "resolution": Key("float", 14.0, "m_N / dx (thesis: 14, and 19 for Ca = 1e-2, "
                          "M = 0.1)", check=at_least(4)),
        "capillary_number": Key("float", 1e-2, "Ca = mu_n U_P / sigma_wn (6.1)",
                                check=positive),
        "viscosity_ratio": Key("float", 10.0, "M = mu_n / mu_w", check=positive),
        "reynolds": Key("float", 0.7, "largest mixed Reynolds number max(rho) U_P m_N / "
                        "min(mu) (§6.2.2: 0.6 ... 0.8); sets the viscosities with Ca and M",
                        check=positive),
        "n_reservoir": Key("float", 0.5, "length of the non-wetting reservoir, in units of "
                           "L_W: the upstream piston travels U_P t_end and must stay out of "
                           "the sample", check=positive),
        "w_reservoir": Key("float", 0.25, "length of the wetting reservoir, in units of L_W",
                           check=positive),
        "barrier_channel": Key("float", 8.0, "width w_c of the barrier's channels, in dx "
                               "(thesis: 8)", check=at_least(2)),
        "barrier_pitch": Key("float", 4.0, "distance between the barrier's channels, in "
                             "channel widths", check=at_least(1.5)),
        "barrier_thickness": Key("float", 8.0, "thickness of the barrier plate along e1, in "
                                 "dx", check=at_least(2)),
    }
    SECTIONS = frozenset({"non_wetting", "tension"})
    DERIVED = {
        ("non_wetting", "viscosity"): Derived(
            "mu_n = sqrt(max(rho) Ca sigma_wn m_N / (max(Re) min(1, 1/M))), from the "
            "[drainage] keys, the densities and [tension] wn", lambda d: _viscosities(d)[0]),
        ("fluid", "viscosity"): Derived("mu_w = mu_n / M", lambda d: _viscosities(d)[1]),
    }

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        src = cfg.source
        if cfg["non_wetting"]["density"] is None:
            raise ConfigError(f"{src}: [non_wetting] density: drainage needs two fluids; set "
                              f"[non_wetting] density")
        t = cfg["tension"]
        self.sigma = t["wn"]
        if self.sigma <= 0.0:
            raise ConfigError(f"{src}: [tension] wn: drainage needs sigma_wn > 0")
        self.theta = math.degrees(math.acos(min(1.0, (t["ns"] - t["ws"]) / self.sigma)))
        p = self.params
        self.packing = sample_packing(p, self.dim, src)
        sample = list(self.packing.box) if self.packing is not None else p["sample"]
        if len(sample) != self.dim or min(sample) <= 0:
            names = "[L_W, L_H]" if self.dim == 2 else "[L_W, L_H, L_D]"
            raise ConfigError(f"{src}: [drainage] sample: give {names} in m, all > 0, for "
                              f"dim = {self.dim}; got {sample!r}")
        self.m_N = mean_throat_size({"drainage": p, "case": cfg["case"]})
        # dx divides L_H exactly (a period); L_W and the other lengths are whole spacings
        self.rows = max(1, round(sample[1] * p["resolution"] / self.m_N))
        self._dx = sample[1] / self.rows
        dx = self._dx
        self.cols = max(1, round(sample[0] / dx))
        self.lateral_counts = tuple(max(1, round(s / dx)) for s in sample[1:])
        self.periods = tuple(c * dx for c in self.lateral_counts)
        self.L_W, self.L_H = self.cols * dx, self.periods[0]
        # a period that is no whole number of dx would break the grains' periodicity
        for k, (period, given) in enumerate(zip(self.periods, sample[1:], strict=True),
                                            start=2):
            if abs(period - given) > 1e-9 * given:
                raise ConfigError(f"{src}: [drainage] sample: L_{k} = {given:g} m is no whole "
                                  f"number of dx = {dx:g} m (dx = L_H / {self.rows}); make "
                                  f"the periodic sides commensurate")
        if abs(self.L_W - sample[0]) > 1e-9 * sample[0]:
            log.info("drainage: L_W = %g m is rounded to %d spacings, %g m", sample[0],
                     self.cols, self.L_W)
        self.shell = self.support * cfg["sph"]["h_over_dx"] * dx
        self._into_solid, self._warned_depth = "", False
        self.piston_cols = self.wall_layers()
        self.n_res_cols = max(1, round(p["n_reservoir"] * self.cols))
        self.w_res_cols = max(1, round(p["w_reservoir"] * self.cols))
        self.barrier_cols = max(2, round(p["barrier_thickness"]))
        self.channel = p["barrier_channel"] * dx
        # channels per lateral axis: slits in 2D, square holes in 3D
        self.channels = tuple(max(1, int(period // (p["barrier_pitch"] * self.channel)))
                              for period in self.periods)
        data = {s: cfg[s] for s in ("case", "drainage", "fluid", "non_wetting", "tension")}
        self.U_P = piston_velocity(data)
        self.mu_n, self.mu_w = _viscosities(data)
        self.t_end = cfg["time"]["t_end"]
        travel = self.U_P * self.t_end
        self.travel_cols = int(math.ceil(travel / dx - 1e-9)) + 1
        room = self.n_res_cols * dx - self.shell
        if travel > room:
            raise ConfigError(f"{src}: [drainage] n_reservoir: the upstream piston travels "
                              f"U_P t_end = {travel:.4g} m by t_end but the reservoir leaves "
                              f"it {room:.4g} m before the sample; raise n_reservoir to "
                              f"{(travel + self.shell) / self.L_W * 1.05:.3g} or lower "
                              f"[time] t_end to {room / self.U_P:.4g} s")
        # x1 of the faces, the sample's inlet at 0; the initial w/n interface stands k h inside
        # the sample, so that its whole band counts in the sample's a_wn (1 / L_W at t = 0)
        self.x_interface = math.ceil(self.shell / dx - 1e-9) * dx
        self.x_piston_up = -self.n_res_cols * dx
        self.x_barrier = self.L_W
        self.x_w_res = self.L_W + self.barrier_cols * dx
        self.x_piston_down = self.x_w_res + self.w_res_cols * dx
        rho = max(cfg["fluid"]["density"], cfg["non_wetting"]["density"])
        self.max_re = rho * self.U_P * self.m_N / min(self.mu_n, self.mu_w)
        if self.max_re > 1.0 + 1e-9:
            log.warning("drainage: max(Re) = %.3g > 1 (§6.2.2 keeps it below 1)", self.max_re)
        self.k_I = p["permeability"] or self._estimated_permeability(src)
        if p["permeability"] is None and self.packing is not None:
            log.warning("drainage: [drainage] permeability not given; the regular-array "
                        "estimate %.3g m^2 can be several times the sample's k_I (C15: 5x), "
                        "and the run then stops on the density check: measure k_I as "
                        "docs/drainage.md shows", self.k_I)
        self.pressure_drops = self._expected_pressure_drops()
        log.info("drainage: expected pressure drop %.4g Pa (viscous across the sample %.4g Pa "
                 "with k_I = %.3g m^2, through the barrier %.4g Pa, its entry pressure %.4g "
                 "Pa); the sound speed keeps it within [sph] pressure_density_variation",
                 sum(self.pressure_drops.values()), self.pressure_drops["sample"], self.k_I,
                 self.pressure_drops["barrier"], self.pressure_drops["barrier_entry"])

    # geometry ------------------------------------------------------------------
    @property
    def dx(self) -> float:
        return self._dx

    def _lo(self) -> float:
        return self.x_piston_up - self.piston_cols * self.dx

    def _counts(self) -> tuple[int, ...]:
        total = (self.piston_cols + self.n_res_cols + self.cols + self.barrier_cols
                 + self.w_res_cols + self.piston_cols + self.travel_cols)
        return (total, *self.lateral_counts)

    def domain(self) -> Domain:
        n1 = self._counts()[0]
        lo = self._lo()
        return Domain(lo=(lo, *([0.0] * len(self.periods))),
                      hi=(lo + n1 * self.dx, *self.periods),
                      periodic=(False, *([True] * len(self.periods))))

    def reference_scales(self) -> tuple[float, float]:
        # the mean pore speed; the capillary term of (3.68) over m_N dominates the sound speed
        # unless the viscous drop across the sample (pressure_scale) does
        return self.U_P / 0.4, self.m_N

    def pressure_scale(self) -> float:
        return sum(self.pressure_drops.values())

    def _estimated_permeability(self, where: str) -> float:
        """k_I of a regular array of the sample's porosity and mean grain diameter: an
        estimate for the sound speed (a random packing is more permeable, so it errs on the
        safe side); inf for a sample without grains."""
        if self.packing is None:
            return math.inf
        porosity = self.packing.porosity
        k_over_d2 = (square_cylinders_k_over_d2(porosity) if self.dim == 2
                     else sc_spheres_k_over_d2(porosity))
        if k_over_d2 is None:
            raise ConfigError(f"{where}: [drainage] permeability: no regular-array estimate "
                              f"at porosity {porosity:.3f}; give the sample's k_I in m^2 "
                              f"(a single-phase run on it: docs/porous_media.md)")
        return k_over_d2 * float(np.mean(self.packing.diameters)) ** 2

    def _expected_pressure_drops(self) -> dict[str, float]:
        """What the pistons must overcome at U_P [Pa]: the viscous drop across the sample
        (the more viscous phase filling it, Darcy's law with k_I), the w flow through the
        barrier's channels (plane Poiseuille in 2D slits, square ducts in 3D) and the
        barrier's entry pressure, 2 sigma cos(theta) / w_c (slits; 4 ... / w_c for holes)."""
        mu = max(self.mu_n, self.mu_w)
        open_fraction = float(np.prod([n * self.channel / period for n, period
                                       in zip(self.channels, self.periods, strict=True)]))
        u_channel = self.U_P / open_fraction
        duct = 12.0 if self.dim == 2 else 28.45  # Poiseuille coefficients: slit, square duct
        thickness = self.barrier_cols * self.dx
        entry = 2.0 * self.sigma * math.cos(math.radians(self.theta)) / self.channel
        return {"sample": mu * self.U_P * self.L_W / self.k_I,
                "barrier": duct * self.mu_w * u_channel * thickness / self.channel**2,
                "barrier_entry": entry * (2.0 if self.dim == 3 else 1.0)}

    def barrier_distance(self, x: np.ndarray) -> np.ndarray:
        """Signed distance to the barrier's solid (> 0 outside it): the plate
        [x_barrier, x_w_res] minus its channels of width w_c, centred at (k + 1/2) L / count
        along each lateral axis (slits in 2D, square holes in 3D). Outside the plate the
        distance to its face (fluid either way)."""
        off = np.empty((len(x), len(self.periods)))  # > 0: beside the channel along axis k
        for k, (period, count) in enumerate(zip(self.periods, self.channels, strict=True)):
            pitch = period / count
            off[:, k] = np.abs((x[:, k + 1] % pitch) - 0.5 * pitch) - 0.5 * self.channel
        to_hole = np.sqrt(np.sum(np.maximum(off, 0.0) ** 2, axis=1))  # 0 inside a channel
        in_channel = -np.max(off, axis=1)  # > 0: the depth inside a channel
        inside_plate = np.maximum(self.x_barrier - x[:, 0], x[:, 0] - self.x_w_res)  # < 0 in
        solid = (inside_plate < 0) & (to_hole > 0)
        return np.where(solid, -np.minimum(-inside_plate, to_hole),
                        np.where(inside_plate < 0, in_channel, inside_plate))

    def build(self, rank: int, slab: tuple[float, float], axis: int) -> InitialParticles:
        origin = (self._lo(), *([0.0] * len(self.periods)))
        ids, x = lattice_in_slab(self._counts(), origin, self.dx, axis, slab)
        x1 = x[:, 0]
        dx = self.dx
        solid = self.solid_distance(x)
        piston = (((x1 < self.x_piston_up) & (x1 > self._lo()))
                  | ((x1 > self.x_piston_down)
                     & (x1 < self.x_piston_down + self.piston_cols * dx)))
        between = (x1 > self.x_piston_up) & (x1 < self.x_piston_down)
        fluid = between & (solid > 0)
        ghost = between & (solid <= 0) & (solid >= -self.shell)
        keep = fluid | ghost | piston
        ids, x, fluid, piston = ids[keep], x[keep], fluid[keep], piston[keep]
        kind = np.where(fluid, FLUID, WALL)
        phase = np.where(x[:, 0] < self.x_interface, N, W)
        wall_u = np.zeros_like(x)
        wall_u[piston, 0] = self.U_P
        return InitialParticles(ids=ids, x=x, kind=kind, u=np.zeros_like(x), wall_u=wall_u,
                                phase=phase, moving=piston)

    def solid_distance(self, x: np.ndarray) -> np.ndarray:
        """Signed distance to the fixed solid, grains and barrier (> 0 in the fluid)."""
        barrier = self.barrier_distance(x)
        if self.packing is None:
            return barrier
        return np.minimum(self.packing.signed_distance(x), barrier)

    # measures ------------------------------------------------------------------
    def sample_volume(self, sim) -> float:
        return self.L_W * float(np.prod(self.periods))

    def pistons(self, time: float) -> tuple[float, float]:
        """x1 of the pistons' faces towards the fluid."""
        return self.x_piston_up + self.U_P * time, self.x_piston_down + self.U_P * time

    def regions(self, x: np.ndarray, time: float) -> dict[str, np.ndarray]:
        up, down = self.pistons(time)
        x1 = x[:, 0]
        return {"sample": (x1 >= 0.0) & (x1 < self.L_W),
                "n_reservoir": (x1 >= up) & (x1 < 0.0),
                "w_reservoir": (x1 >= self.x_w_res) & (x1 < down)}

    def stop_flags(self, sim) -> np.ndarray:
        """1 where non-wetting fluid on this rank has passed the barrier: breakthrough."""
        P = sim.particles
        n = (P.kind == FLUID) & (P.phase == N)
        return np.array([float(np.any(P.x[n, 0] > self.x_w_res))])

    def stop_reason(self, flags: np.ndarray) -> str | None:
        return "breakthrough" if flags[0] else None

    def viscous_region(self, x: np.ndarray) -> np.ndarray:
        """The sample, 0 <= x1 < L_W: where F^V_fs and F^V_wn are summed."""
        return (x[:, 0] >= 0.0) & (x[:, 0] < self.L_W)

    def row(self, sim) -> dict[str, float]:
        """Every drainage column at the current state (collective; the time loop's rows
        come from two_phase_diagnostics and diagnostics with the run's own sums)."""
        sums = measures.phase_sums(sim, self.sigma, self.viscous_region)
        return {**self.two_phase_diagnostics(sim, sums), **self.diagnostics(sim)}

    def diagnostics(self, sim) -> dict[str, float]:
        P = sim.particles
        fluid = P.kind == FLUID
        n = fluid & (P.phase == N)
        inside = -self.solid_distance(P.x[fluid])  # > 0: into the solid
        front, depth = reductions.max_over_ranks(sim.comm, np.array(
            [P.x[n, 0].max(initial=-math.inf), inside.max(initial=0.0)]))
        count = reductions.sum_over_ranks(sim.comm, float(np.sum(inside > 0.0)))
        self._check_solid_depth(sim, float(depth))
        up, down = self.pistons(sim.time)
        return {"piston_upstream": up, "piston_downstream": down, "n_front": float(front),
                "fluid_in_solid": count, "solid_depth": max(float(depth), 0.0) / self.dx}

    def _check_solid_depth(self, sim, depth: float) -> None:
        """Fluid pressed into a solid's ghost shell says the sound speed is too low for the
        run's pressures; past the shell a particle reaches the solid's empty interior, where
        nothing holds it: warn at one dx, stop (at the next step) beyond the shell."""
        if depth > self.shell:
            self._into_solid = (
                f"t = {sim.time:.5g} s: a fluid particle is {depth / self.dx:.3g} dx inside the "
                f"solid, past its ghost shell ({self.shell / self.dx:.3g} dx); the pressures "
                "exceed what the sound speed holds: raise it ([sph] pressure_density_variation "
                "lower, or [drainage] permeability nearer the sample's k_I)")
        elif depth > self.dx and not self._warned_depth and sim.rank == 0:
            self._warned_depth = True
            log.warning("drainage: t = %.5g s: fluid %.3g dx inside the solid (the ghost shell "
                        "is %.3g dx); see the solid_depth column", sim.time, depth / self.dx,
                        self.shell / self.dx)

    def on_step(self, sim) -> None:
        if self._into_solid:
            raise SimulationError(self._into_solid)

    def two_phase_diagnostics(self, sim, sums: dict[str, Any]) -> dict[str, float]:
        m = two_phase.regional_measures(sim.comm, sums, self.regions(sums["position"],
                                                                     sim.time),
                                        self.sample_volume(sim), self.dim)
        s, up_res, down_res = m["sample"], m["n_reservoir"], m["w_reservoir"]
        v = reductions.sums_over_ranks(sim.comm, sums["viscous_region"].ravel())
        v = v.reshape(3, 3, self.dim)
        # along e1, in the sample: on w from n, and on both fluids from the solid
        f_wn, f_fs = float(v[W, N, 0]), float(v[W, S, 0] + v[N, S, 0])
        out = {"S_w": s["saturation_w"], "S_n": s["saturation_n"],
               "pc_cuc": s["pc_va"], "pc_cuc_bulk": s["pc_va_bulk"],
               "pc_res": up_res["pressure_n"] - down_res["pressure_w"],
               "pc_ref": 2 * math.cos(math.radians(self.theta)) * self.sigma / self.m_N,
               "a_wn": s["specific_area_wn"], "a_ns": s["specific_area_ns"],
               "F_V_wn": f_wn, "F_V_fs": f_fs,
               "F_V_wn_share": (abs(f_wn) / (abs(f_wn) + abs(f_fs)) if f_wn or f_fs
                                else math.nan),
               "pressure_n_reservoir": up_res["pressure_n"],
               "pressure_w_reservoir": down_res["pressure_w"]}
        return out

    # per-snapshot outputs -------------------------------------------------------
    def on_snapshot(self, sim, outdir: Path) -> None:
        """profiles/profiles_<step>.csv and pictures/phases_<step>.png (rank 0 writes what
        the reductions bring it; no rank gathers particles)."""
        P = sim.particles
        pressure = sim.state_fields().pressure
        sat = saturation_profile(sim.comm, P, self.L_W, SATURATION_SLICES)
        pre = pressure_profile(sim.comm, P, pressure, self.x_piston_up, self.x_piston_down,
                               self.L_W / PRESSURE_SLICES)
        picture = self.phase_picture(sim)
        clusters, fluid_volume = self.wetting_clusters(sim)
        if sim.rank != 0:
            return
        (outdir / "clusters").mkdir(exist_ok=True)
        write_cluster_csv(outdir / "clusters" / f"clusters_{sim.step:08d}.csv", clusters.table,
                          fluid_volume)
        write_cluster_json(outdir / "clusters" / f"totals_{sim.step:08d}.json", clusters,
                           fluid_volume, {W: "w", N: "n", S: "s"}, time=sim.time,
                           step=sim.step)
        (outdir / "profiles").mkdir(exist_ok=True)
        write_profiles(outdir / "profiles" / f"profiles_{sim.step:08d}.csv", sim.time, sat,
                       pre)
        (outdir / "pictures").mkdir(exist_ok=True)
        save_phase_picture(outdir / "pictures" / f"phases_{sim.step:08d}.png", picture,
                           f"t = {sim.time:.4g} s, S_w = {sat['S_w_sample']:.3f}")

    def wetting_clusters(self, sim):
        """The hydraulically disconnected wetting clusters (§6.4, docs/clusters.md): those of
        the w particles not joined to the wetting reservoir's, classified by (6.7), and the
        sample's fluid volume their saturations refer to (collective)."""
        P = sim.particles
        nd = sim.state_fields().number_density
        in_sample = (P.kind == FLUID) & (P.x[:, 0] >= 0.0) & (P.x[:, 0] < self.L_W)
        fluid_volume = reductions.sum_over_ranks(sim.comm, float(np.sum(1.0 / nd[in_sample])))
        analysis = analyse_simulation(sim, P.x[:, 0] > self.x_w_res, fluid_volume,
                                      sample=in_sample)
        return analysis, fluid_volume

    def phase_picture(self, sim) -> np.ndarray:
        """Pixel codes (one pixel per lattice site of the e1-e2 plane, in 3D of the slice one
        dx thick through the middle of L_D; PICTURE_CODES): each particle adds its bilinear
        weights to the four pixel centres around it, in the channel of what it is; the
        channels are summed over ranks and a pixel shows its heaviest (so that particles off
        their lattice sites leave no holes); the solid's interior, which holds no particles,
        comes from the geometry."""
        n1, n2 = self._counts()[:2]
        lo = self._lo()
        P = sim.particles
        x = P.x.copy()
        sim.domain.wrap(x)
        mid = 0.5 * self.periods[-1]
        on = np.ones(P.n, dtype=bool) if self.dim == 2 else np.abs(x[:, 2] - mid) < 0.5 * self.dx
        code = np.where(P.kind[on] == FLUID, np.where(P.phase[on] == N, 3, 2),
                        np.where(np.any(P.u[on] != 0.0, axis=1), 4, 1))
        # pixel coordinates with pixel centres at whole numbers
        s = (x[on, 0] - lo) / self.dx - 0.5
        t = x[on, 1] / self.dx - 0.5
        i0, j0 = np.floor(s).astype(np.int64), np.floor(t).astype(np.int64)
        fs, ft = s - i0, t - j0
        weight = np.zeros((5, n1 * n2))
        for di, dj, w in ((0, 0, (1 - fs) * (1 - ft)), (1, 0, fs * (1 - ft)),
                          (0, 1, (1 - fs) * ft), (1, 1, fs * ft)):
            i = i0 + di
            j = (j0 + dj) % n2  # periodic along e2
            ok = (i >= 0) & (i < n1)
            np.add.at(weight, (code[ok], i[ok] * n2 + j[ok]), w[ok])
        weight = reductions.sums_over_ranks(sim.comm, weight.ravel()).reshape(5, n1 * n2)
        img = np.where(weight.max(axis=0) > 0, np.argmax(weight, axis=0), 0)
        img = img.reshape(n1, n2).astype(float)
        if sim.rank == 0:
            c1 = lo + (np.arange(n1) + 0.5) * self.dx
            c2 = (np.arange(n2) + 0.5) * self.dx
            g = np.stack(np.meshgrid(c1, c2, indexing="ij"), axis=-1).reshape(-1, 2)
            if self.dim == 3:
                g = np.column_stack([g, np.full(len(g), mid)])
            inner = self.solid_distance(g).reshape(n1, n2) < 0
            img[inner & (img == 0)] = 1
        return img

    def finish(self, sim, outdir: Path) -> dict[str, Any]:
        row = self.row(sim)
        summary = {"case": "drainage", "time": sim.time, "resolution_dx": self.dx,
                   "throat_size": self.m_N, "resolution": self.m_N / self.dx,
                   "sample": [self.L_W, *self.periods],
                   "grains": 0 if self.packing is None else len(self.packing.diameters),
                   "capillary_number": self.params["capillary_number"],
                   "viscosity_ratio": self.mu_n / self.mu_w, "piston_velocity": self.U_P,
                   "viscosity_n": self.mu_n, "viscosity_w": self.mu_w, "max_re": self.max_re,
                   "contact_angle": self.theta,
                   "barrier_entry_pressure": 2 * math.cos(math.radians(self.theta))
                   * self.sigma / self.channel, **row}
        from dsph.io.validation import write_validation

        return write_validation(outdir, sim.comm, summary)
