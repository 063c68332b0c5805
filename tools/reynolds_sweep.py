"""Low-to-high Reynolds number sweep (thesis chapter 5) over the body force of a porous-flow
case, restartable per point, with the filtration-law fits and the plots of §5.3.

    .venv/bin/python tools/reynolds_sweep.py runs/fibres_reynolds.toml --out out/sweep \
        [--re 0.01 0.03 0.1 0.3 1 3 10 30 100 300 1000] [--set fibres.resolution=320]
        [--mpi 2]

Points run in increasing Re. The body force for a target Re = rho |q| r / mu (r: half the
geometry's length scale, the fibre radius) comes from the apparent permeability of the
previous point (Carman-Kozeny for the first): g = Re mu^2 / (rho^2 r k_A). Inertia makes the
reached Re smaller than the target; the table reports the reached one. Each point stops at
steady state (window: the longest of ten viscous times r^2 / nu (or ten passages through the
sample, if shorter), two acoustic crossings of the sample and the Darcy pressure-relaxation
time of the sample; t_end: --windows windows, default 12) in
OUT/point_<i>; a point that stopped at steady state or t_end is not run again, one stopped by
a signal continues from its newest checkpoint (--restart). Each point after the first starts
from the particles of the previous one (dsph run --initial-state), its velocities scaled by
the ratio of the target Re to the reached one, so that it starts close to its own steady
flow; --from-rest starts every point from rest instead.

Writes OUT/sweep.csv (Re, q_1, J_1, k_A, drag form/skin/total, F^D / J_1, T, T_M, Ma, density
deviation; flow quantities are means over the last window, with the spread of k_A there),
OUT/fits.json (Darcy, Forchheimer, cubic (Re <= 10), logistic with 95 % intervals and RMS
residuals over the sweep) and OUT/{permeability,filtration,tortuosity,
exponent}.png.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from dsph import study
from dsph.analysis import filtration
from dsph.analysis.tortuosity import streamline_tortuosity, velocity_grid
from dsph.cases import make_case
from dsph.config import load
from dsph.io.diagnostics import read_diagnostics
from dsph.io.jsonfile import write_json
from dsph.io.snapshots import read_snapshot
from dsph.kinds import FLUID
from dsph.run import derived_numbers

ROOT = Path(__file__).resolve().parents[1]


def point_settings(args, case, g: float, k: float) -> dict[str, float]:
    rho, mu = case.rho, case.mu
    nu = mu / rho
    geo = case.geometry
    r = 0.5 * geo.length_scale
    acc = [0.0] * case.dim
    acc[case.drive] = g
    cfg = load(args.case, overrides=[*args.set, f"body_force.acceleration={acc!r}"])
    c = derived_numbers(cfg, make_case(cfg))["sound_speed"]
    span = float(np.max(np.subtract(geo.hi, geo.lo)))
    # ten viscous times over a fibre or, if shorter (inertial flow), ten passages through the
    # sample at the pore speed q / phi; at least two acoustic crossings of the sample; and the
    # time in which the weakly compressible pressure field relaxes over the sample by Darcy
    # diffusion, D_p = k rho c^2 / (mu phi)
    phi = geo.porosity
    q = k * g / nu
    diffusion = k * rho * c * c / (mu * phi)
    window = max(min(args.viscous_times * r * r / nu, 10.0 * span * phi / q), 2.0 * span / c,
                 span * span / (4 * np.pi**2 * diffusion))
    return {"window": window, "t_end": args.windows * window, "diag": window / 20.0}


def run_point(args, case, index: int, g: float, k: float,
              start: tuple[Path, float] | None = None) -> Path:
    """Run (or continue) one point; `start`: the previous point's output directory and the
    factor by which to scale its velocities, to start from its developed flow."""
    where = args.out / f"point_{index:02d}"
    if study.completed(where):
        return where
    s = point_settings(args, case, g, k)
    acc = [0.0] * case.dim
    acc[case.drive] = g
    sets = [f"body_force.acceleration=[{', '.join(repr(a) for a in acc)}]",
            f"steady.window={s['window']!r}", f"time.t_end={s['t_end']!r}",
            f"output.diagnostics_interval={s['diag']!r}", *args.set]
    return study.run_point(args.case, sets, where, log=where / "sweep.log", ranks=args.mpi,
                           start=start, header=f"point {index}: g = {g:.4g} m/s^2")


def streamline_t(case, where: Path) -> tuple[float, int, int]:
    snaps = sorted((where / "snapshots").glob("snap_*.h5"))
    snap = read_snapshot(snaps[-1])
    x, u, kind = snap["position"], snap["velocity"], snap["kind"]
    geo = case.geometry
    fluid = kind == FLUID
    lo, hi = np.asarray(geo.lo), np.asarray(geo.hi)
    cells = np.rint((hi - lo) / case.dx).astype(int)
    centres = np.stack(np.meshgrid(*[lo[a] + (np.arange(cells[a]) + 0.5) * case.dx
                                     for a in range(len(cells))], indexing="ij"), axis=-1)
    solid = geo.signed_distance(centres.reshape(-1, len(cells))).reshape(cells) <= 0
    grid = velocity_grid(x[fluid], u[fluid], lo, hi, case.dx, solid=solid)
    t = streamline_tortuosity(grid, lo, case.dx, axis=case.drive)
    return t.value, t.streamlines, t.excluded


def last_window(where: Path) -> dict[str, float]:
    """Means over the last steady-state window of diagnostics.csv, and the relative spread
    (max - min) / mean of the permeability there: a flow that has settled only to within its
    fluctuations is reported by its average, with the size of the fluctuations."""
    cfg = load(where / "case.toml")
    tail = read_diagnostics(where).last_window(cfg["steady"]["window"])
    mean = tail.means(("q_1", "permeability", "drag_form", "drag_skin", "drag_total",
                       "tortuosity_bound", "mach", "max_density_error"))
    k = tail["permeability"]
    mean["k_spread"] = float((k.max() - k.min()) / abs(k.mean()))
    mean["rows"] = len(tail)
    return mean


def collect(case, where: Path) -> dict[str, float]:
    v = json.loads((where / "validation.json").read_text())
    s = json.loads((where / "summary.json").read_text())
    m = last_window(where)
    r = 0.5 * case.geometry.length_scale
    T, used, excluded = streamline_t(case, where)
    return {"Re": case.rho * abs(m["q_1"]) * r / case.mu, "q_1": m["q_1"], "J_1": v["J_1"],
            "k_A": m["permeability"], "k_A_spread": m["k_spread"], "k_A_final":
            v["permeability"], "drag_form": m["drag_form"], "drag_skin": m["drag_skin"],
            "drag_total": m["drag_total"], "J_over_drag": v["J_1"] / m["drag_total"],
            "T": T, "T_M": m["tortuosity_bound"], "streamlines": used,
            "recirculating": excluded, "mach": m["mach"],
            "density_deviation": m["max_density_error"], "time": v["time"],
            "stopped_by": s.get("stopped_by"), "final": s.get("final"),
            "steps": s.get("steps")}


def plots(rows: list[dict], fits: dict, case, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Re = np.array([r["Re"] for r in rows])
    q = np.array([r["q_1"] for r in rows])
    J = np.array([r["J_1"] for r in rows])
    mu, rho = case.mu, case.rho
    fig, ax = plt.subplots(figsize=(5, 3.6))
    k0 = fits["darcy"].parameters["k"]
    ax.semilogx(Re, [r["k_A"] / k0 for r in rows], "o-")
    ax.set_xlabel("Re = rho q r / mu")
    ax.set_ylabel("k_A / k_I")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "permeability.png", dpi=150)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.loglog(q, J, "ko", label="J_1 (SPH)")
    ax.loglog(q, [r["drag_total"] * J[0] / rows[0]["drag_total"] for r in rows], "s",
              mfc="none", label="F^D scaled to J_1 at the first point")
    qq = np.logspace(np.log10(q.min()), np.log10(q.max()), 200)
    for law, f in fits.items():
        ax.loglog(qq, f.predict(qq, mu, rho), label=f"{law} (rms {f.rms_on(q, J, mu, rho):.3f})")
    ax.set_xlabel("q_1 [m/s]")
    ax.set_ylabel("J_1 [N/m^3]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "filtration.png", dpi=150)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.semilogx(Re, [r["T"] for r in rows], "o-", label="T (streamlines)")
    ax.semilogx(Re, [r["T_M"] for r in rows], "s--", label="T_M = <|u|>/<u_1>")
    ax.set_xlabel("Re")
    ax.set_ylabel("tortuosity")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "tortuosity.png", dpi=150)
    plt.close(fig)

    if len(rows) > 2:
        qm, slope = filtration.apparent_exponent(q, J)
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.semilogx(qm, slope, "ko", label="SPH (midpoints)")
        for law, f in fits.items():
            ax.semilogx(qq, filtration.law_exponent(f, qq, mu, rho), label=law)
        ax.set_xlabel("q_1 [m/s]")
        ax.set_ylabel("d log J_1 / d log q_1")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "exponent.png", dpi=150)
        plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("case", type=Path)
    ap.add_argument("--out", type=Path, default=ROOT / "out/sweep")
    ap.add_argument("--re", type=float, nargs="+",
                    default=[0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30, 100, 300, 1000])
    ap.add_argument("--set", action="append", default=[], help="section.key=value for every "
                    "point")
    ap.add_argument("--mpi", type=int, default=1, help="ranks per point (mpiexec -n)")
    ap.add_argument("--viscous-times", type=float, default=10.0, help="steady-state window "
                    "in viscous times r^2 / nu (or ten passages through the sample, if "
                    "shorter), unless the acoustic or Darcy-relaxation time is longer")
    ap.add_argument("--from-rest", action="store_true", help="start every point from rest "
                    "(default: from the previous point's flow, velocities scaled by the "
                    "ratio of target to reached Re)")
    ap.add_argument("--windows", type=float, default=12.0, help="t_end of a point that does "
                    "not reach steady state, in steady-state windows (a point interrupted "
                    "earlier continues from its checkpoint with the new t_end)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    case = make_case(load(args.case, overrides=args.set))
    rho, mu = case.rho, case.mu
    r = 0.5 * case.geometry.length_scale
    k = case.geometry.permeability_estimate()
    rows = []
    previous = None  # output directory and reached Re of the last point
    for i, re in enumerate(sorted(args.re)):
        g = re * mu**2 / (rho**2 * r * k)
        start = None if args.from_rest or previous is None else (previous[0],
                                                                  re / previous[1])
        try:
            where = run_point(args, case, i, g, k, start)
        except subprocess.CalledProcessError:
            print(f"point {i} (target Re {re:g}) failed; see {args.out}/point_{i:02d}/"
                  f"sweep.log. Stopping the sweep here (higher Re may not be steady).")
            break
        except study.NotFinal as err:
            print(f"point {i} (target Re {re:g}): {err}. Stopping the sweep here.")
            break
        row = collect(case, where)
        rows.append(row)
        k = row["k_A"]
        previous = (where, row["Re"])
        print(f"point {i}: target Re {re:g} reached {row['Re']:.4g}, k_A {row['k_A']:.5g} m^2, "
              f"T {row['T']:.4f}, T_M {row['T_M']:.4f}, F^D/J {1 / row['J_over_drag']:.4g}, "
              f"Ma {row['mach']:.3g}, {row['stopped_by']}", flush=True)
    if not rows:
        return 1
    study.write_csv(rows, args.out / "sweep.csv")
    if len(rows) >= 4:
        q = np.array([r_["q_1"] for r_ in rows])
        J = np.array([r_["J_1"] for r_ in rows])
        Re = np.array([r_["Re"] for r_ in rows])
        weak = q[Re <= 10.0].max() if np.any(Re <= 10.0) else None
        fits = filtration.fit_all(q, J, mu, rho, cubic_q_max=weak)
        report = {law: {"parameters": f.parameters, "confidence_95": f.confidence,
                        "rms_log10_residual_sweep": f.rms_on(q, J, mu, rho),
                        "points_fitted": f.points} for law, f in fits.items()}
        write_json(args.out / "fits.json", report)
        print(json.dumps(report, indent=2))
        plots(rows, fits, case, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
