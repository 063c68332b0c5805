"""Two-phase measures of a run (§4.4, §4.5, §6.2.3), global over ranks.

- saturations S_a = N_a / (N_w + N_n) (particle counts, as §4.5);
- phase means <f>^a = arithmetic mean over the particles of phase a (4.5): pressure, velocity;
- capillary pressure from volume averages P_C^va = <p>^n - <p>^w (4.6), and from the
  interfacial average P_C^sa = (1/A_wn) ∫ σ κ da ≈ Σ_i |F~_i^{S,wn}| / A_wn (§4.4, `pc_sa`);
  `pc_sa_normal` integrates the normal component F~_i^{S,wn} · n_i^wn instead, which is blind
  to tangential noise in the force but reads low where the force leans off the normal on a
  lattice-like interface (docs/validation/droplet.md);
  `pc_va_bulk` is (4.6) over the bulk particles only (no particle of the other fluid within
  k h), the remedy §4.4 names for the diffuse interface: across it the particle pressures pass
  smoothly from p^n to p^w (Fig. 4.8; the force of (3.61)-(3.62) is spread over k h), so its
  particles pull <p>^n down and <p>^w up, and they are a larger share of a small droplet than
  of its surroundings;
- interfacial areas A_ab = Σ_i delta_i^ab / n_i (4.7) for wn, ws, ns, and specific areas
  a_ab = A_ab / V (V: the sample volume);
- viscous interaction forces (§6.2.3): F^V_wn on the wetting phase from the non-wetting one,
  F^V_ws and F^V_ns on each fluid from the solid, and F^V_fs = F^V_ws + F^V_ns.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from mpi4py import MPI

from dsph.parallel.reductions import sums_over_ranks
from dsph.physics.surface_stress import interfacial_area

W, N, S = 0, 1, 2
AXES = "xyz"


def local_vector(sums: dict[str, Any]) -> np.ndarray:
    """This rank's additive parts, in the order `measures` unpacks them."""
    nf = sums["fluid_rows"]
    phase, nd = sums["phase"], sums["number_density"]
    grad = sums["grad"]
    fluid_phase = phase[:nf]
    parts: list[float] = []
    for a in (W, N):
        on = fluid_phase == a
        parts += [float(np.sum(on)), float(np.sum(sums["pressure"][:nf][on]))]
        parts += list(np.sum(sums["velocity"][:nf][on], axis=0))
        bulk = on & ~sums["interfacial"]
        parts += [float(np.sum(bulk)), float(np.sum(sums["pressure"][:nf][bulk]))]
    parts += [interfacial_area(grad, nd, phase, a, b) for a, b in ((W, N), (W, S), (N, S))]
    force = sums["force_wn"]
    parts.append(float(np.sum(np.linalg.norm(force, axis=1))))
    # the normal component F . n^wn, n^wn = grad C^wn / |grad C^wn| (pointing from w to n)
    g = np.where((fluid_phase == W)[:, None], grad[:nf, N], np.where(
        (fluid_phase == N)[:, None], grad[:nf, W], 0.0))
    norm = np.linalg.norm(g, axis=1)
    has = norm > 0
    parts.append(float(np.sum(np.sum(force[has] * g[has], axis=1) / norm[has])))
    v = sums["viscous"]
    parts += list(v[W, N]) + list(v[W, S]) + list(v[N, S])
    return np.array(parts, dtype=float)


def measures(comm: MPI.Comm, sums: dict[str, Any], sample_volume: float, dim: int
             ) -> dict[str, float]:
    """Columns for diagnostics.csv (one reduction). Means of a phase without particles are
    NaN, and so is P_C^sa without an interface."""
    return from_totals(sums_over_ranks(comm, local_vector(sums)), sample_volume, dim)


def restricted(sums: dict[str, Any], keep: np.ndarray) -> dict[str, Any]:
    """The sums of the rows `keep` marks (over fluid rows, then wall rows, as in sums); the
    viscous forces, summed over all fluid by phase pair, stay whole."""
    nf = sums["fluid_rows"]
    out = {k: v[keep] for k, v in sums.items()
           if k not in ("viscous", "viscous_region", "fluid_rows", "force_wn", "interfacial")}
    out["force_wn"] = sums["force_wn"][keep[:nf]]
    out["interfacial"] = sums["interfacial"][keep[:nf]]
    out["viscous"] = sums["viscous"]
    out["fluid_rows"] = int(np.sum(keep[:nf]))
    return out


def regional_measures(comm: MPI.Comm, sums: dict[str, Any], regions: dict[str, np.ndarray],
                      sample_volume: float, dim: int) -> dict[str, dict[str, float]]:
    """`measures` of each region (a mask over the rows of sums), with one reduction; the
    viscous forces are those of the whole domain in every region."""
    parts = [local_vector(restricted(sums, keep)) for keep in regions.values()]
    g = sums_over_ranks(comm, np.concatenate(parts))
    size = parts[0].size
    return {name: from_totals(g[k * size:(k + 1) * size], sample_volume, dim)
            for k, name in enumerate(regions)}


def from_totals(g: np.ndarray, sample_volume: float, dim: int) -> dict[str, float]:
    """The columns of `measures` from the reduced local_vector."""
    out: dict[str, float] = {}
    k = 0
    count, p_sum, u_sum, bulk_count, bulk_p_sum = {}, {}, {}, {}, {}
    for a in ("w", "n"):
        count[a], p_sum[a] = g[k], g[k + 1]
        u_sum[a] = g[k + 2:k + 2 + dim]
        bulk_count[a], bulk_p_sum[a] = g[k + 2 + dim], g[k + 3 + dim]
        k += 4 + dim
    total = count["w"] + count["n"]
    area = dict(zip(("wn", "ws", "ns"), g[k:k + 3], strict=True))
    k += 3
    force_wn, force_wn_normal = g[k], g[k + 1]
    k += 2
    viscous = {pair: g[k + i * dim:k + (i + 1) * dim] for i, pair in
               enumerate(("wn", "ws", "ns"))}
    mean_p = {a: p_sum[a] / count[a] if count[a] else float("nan") for a in count}
    for a in ("w", "n"):
        out[f"saturation_{a}"] = count[a] / total if total else float("nan")
    out["pc_va"] = mean_p["n"] - mean_p["w"]
    bulk_p = {a: bulk_p_sum[a] / bulk_count[a] if bulk_count[a] else float("nan")
              for a in bulk_count}
    out["pc_va_bulk"] = bulk_p["n"] - bulk_p["w"]
    interface = area["wn"] > 0
    out["pc_sa"] = force_wn / area["wn"] if interface else float("nan")
    out["pc_sa_normal"] = force_wn_normal / area["wn"] if interface else float("nan")
    for pair, value in area.items():
        out[f"area_{pair}"] = value
        out[f"specific_area_{pair}"] = value / sample_volume
    for a in ("w", "n"):
        out[f"pressure_{a}"] = mean_p[a]
        for i in range(dim):
            out[f"velocity_{a}_{AXES[i]}"] = (u_sum[a][i] / count[a] if count[a]
                                              else float("nan"))
    for pair in ("wn", "ws", "ns"):
        for i in range(dim):
            out[f"viscous_{pair}_{AXES[i]}"] = float(viscous[pair][i])
    for i in range(dim):
        out[f"viscous_fs_{AXES[i]}"] = float(viscous["ws"][i] + viscous["ns"][i])
    return out
