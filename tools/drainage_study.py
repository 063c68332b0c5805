"""The Ca x M matrix of primary drainage on one microstructure (thesis §6.3) and its plots.

    .venv/bin/python tools/drainage_study.py [--case runs/drainage.toml] [--ca 1e-2 1e-3]
        [--m 0.1 1 10] [--jobs 1] [--ranks 2] [--out DIR] [--set KEY=VALUE ...]
    .venv/bin/python tools/drainage_study.py --report-only [--out DIR] ...

Each point (Ca, M) is one `dsph run` of the case in OUT/Ca<Ca>_M<M>, to breakthrough or
t_end; a finished point is not run again and a stopped one continues from its checkpoint.
Then, from the points' outputs (diagnostics.csv, profiles/, pictures/):

- OUT/drainage_study.csv, .md: per point S_w^B (S_w at breakthrough), what stopped it, a_wn
  and the F^V_wn share at the end, the mean width of the capillary dispersion zone L_C over
  0.3 < S_w < 0.7 (dsph.analysis.drainage; tolerance 0.05 on the asymptotes), steps and the
  run's wall time;
- OUT/phases.png: the phases at breakthrough on the log Ca - log M plane (Fig. 6.3);
- OUT/capillary_pressure.png: P_C^cuc (6.2) and P_C^res (6.3) over S_w, with a_wn (Figs. 6.5,
  6.10);
- OUT/saturation_profiles.png and pressure_profiles.png: S_w(X1) over slices L_W / 20 and
  the mean pressure +- 1.5 standard deviations over slices L_W / 50 at every snapshot
  (Figs. 6.11, 6.12, 6.14);
- OUT/coupling_share.png: the share of F^V_wn in the resistance over S_w (Fig. 6.9);
- OUT/clusters.png: the reservoir-disconnected wetting phase S_w,D at the last snapshot and
  the shares of films, caps and pendular clusters in it (Fig. 6.17).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from dsph import study
from dsph.analysis.drainage import (
    COMPOSITION_CLASSES,
    disconnected_composition,
    last_cluster_totals,
    mean_dispersion_width,
    read_profiles,
)
from dsph.io.diagnostics import read_diagnostics

ROOT = Path(__file__).resolve().parents[1]


def point_dir(out: Path, ca: float, m: float) -> Path:
    return out / f"Ca{ca:g}_M{m:g}"


def summarise(where: Path, ca: float, m: float) -> dict:
    """One row of the table from a point's outputs."""
    d = read_diagnostics(where / "diagnostics.csv")
    summary = json.loads((where / "summary.json").read_text())
    profiles = read_profiles(where)
    s_at = np.interp(profiles.time, np.asarray(d["time"]), np.asarray(d["S_w"]))
    return {"Ca": ca, "M": m, "stopped_by": summary["stopped_by"],
            "S_w_end": float(d["S_w"][-1]), "a_wn_end": float(d["a_wn"][-1]),
            "F_V_wn_share_end": float(d["F_V_wn_share"][-1]),
            "pc_cuc_end": float(d["pc_cuc"][-1]), "pc_res_end": float(d["pc_res"][-1]),
            "L_C_mean": mean_dispersion_width(profiles, s_at),
            **disconnected_composition(last_cluster_totals(where)), "steps": summary["steps"],
            "time": summary["time"], "wall_seconds": summary.get("wall_seconds", math.nan)}


def table(rows: list[dict]) -> str:
    lines = ["| Ca | M | stopped by | S_w at the end | a_wn [1/m] | F^V_wn share | "
             "P_C^cuc / P_C^res [Pa] | L_C [mm] | S_w,D (films / caps / pendular) | steps | "
             "wall time [h] |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['Ca']:g} | {r['M']:g} | {r['stopped_by']} | {r['S_w_end']:.3f} | "
                     f"{r['a_wn_end']:.4g} | {r['F_V_wn_share_end']:.3f} | "
                     f"{r['pc_cuc_end']:.4g} / {r['pc_res_end']:.4g} | "
                     f"{1e3 * r['L_C_mean']:.3g} | {r['S_w_D']:.3f} ({r['share_film']:.2f} / "
                     f"{r['share_cap']:.2f} / {r['share_pendular']:.2f}) | {r['steps']} | "
                     f"{r['wall_seconds'] / 3600:.2f} |")
    return "\n".join(lines) + "\n"


def _grid(plt, cas: list[float], ms: list[float], size: float = 3.0):
    return plt.subplots(len(cas), len(ms), figsize=(size * len(ms), 0.8 * size * len(cas)),
                        squeeze=False)


def plot_all(out: Path, cas: list[float], ms: list[float]) -> None:
    from dsph.io.validation import pyplot

    plt = pyplot()
    cas = sorted(cas, reverse=True)  # large Ca on top, as Fig. 6.3
    figs = {name: _grid(plt, cas, ms) for name in
            ("phases", "capillary_pressure", "saturation_profiles", "pressure_profiles",
             "coupling_share")}
    for a, ca in enumerate(cas):
        for b, m in enumerate(ms):
            where = point_dir(out, ca, m)
            label = f"Ca = {ca:g}, M = {m:g}"
            axes = {name: f[1][a, b] for name, f in figs.items()}
            for ax in axes.values():
                ax.set_title(label, fontsize=8)
            if not (where / "diagnostics.csv").exists():
                continue
            pictures = sorted((where / "pictures").glob("phases_*.png"))
            if pictures:
                axes["phases"].imshow(plt.imread(pictures[-1]))
            axes["phases"].set_axis_off()
            d = read_diagnostics(where / "diagnostics.csv")
            s = np.asarray(d["S_w"])
            ax = axes["capillary_pressure"]
            ax.plot(s, d["pc_cuc"], lw=0.8, label="P_C^cuc")
            ax.plot(s, d["pc_res"], lw=0.8, label="P_C^res")
            ax.axhline(d["pc_ref"][0], color="k", lw=0.6, ls="--", label="P_C^ref")
            ax.set_xlabel("S_w", fontsize=7)
            ax.set_ylabel("P_C [Pa]", fontsize=7)
            twin = ax.twinx()
            twin.plot(s, d["a_wn"], color="0.5", lw=0.6)
            twin.set_ylabel("a_wn [1/m]", fontsize=7, color="0.5")
            ax.invert_xaxis()
            ax.legend(fontsize=6)
            axes["coupling_share"].plot(s, d["F_V_wn_share"], lw=0.8)
            axes["coupling_share"].set_xlabel("S_w", fontsize=7)
            axes["coupling_share"].set_ylabel("|F^V_wn| / (|F^V_wn| + |F^V_fs|)", fontsize=7)
            axes["coupling_share"].invert_xaxis()
            _profiles(axes["saturation_profiles"], axes["pressure_profiles"], where)
    _composition(plt, out, cas, ms)
    for name, (fig, _) in figs.items():
        fig.tight_layout()
        fig.savefig(out / f"{name}.png", dpi=110)
        plt.close(fig)


def _composition(plt, out: Path, cas: list[float], ms: list[float]) -> None:
    """Stacked shares of the disconnected wetting phase per point, S_w,D on top (Fig. 6.17)."""
    points = [(ca, m) for ca in cas for m in ms
              if (point_dir(out, ca, m) / "clusters").is_dir()]
    if not points:
        return
    fig, ax = plt.subplots(figsize=(1.2 * len(points) + 2.0, 3.0))
    shares = [disconnected_composition(last_cluster_totals(point_dir(out, ca, m)))
              for ca, m in points]
    bottom = np.zeros(len(points))
    for name in COMPOSITION_CLASSES:
        height = np.nan_to_num([s[f"share_{name}"] for s in shares])
        ax.bar(range(len(points)), height, bottom=bottom, label=name)
        bottom += height
    for k, s in enumerate(shares):
        ax.text(k, 1.02, f"S_w,D {s['S_w_D']:.3f}", ha="center", fontsize=7)
    ax.set_xticks(range(len(points)), [f"Ca {ca:g}\nM {m:g}" for ca, m in points], fontsize=7)
    ax.set_ylabel("share of S_w,D", fontsize=7)
    ax.set_ylim(0.0, 1.12)
    ax.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "clusters.png", dpi=110)
    plt.close(fig)


def _profiles(ax_s, ax_p, where: Path) -> None:
    files = sorted((where / "profiles").glob("profiles_*.csv"))
    colours = np.linspace(0.15, 0.9, max(1, len(files)))
    for f, c in zip(files, colours, strict=True):
        data = np.genfromtxt(f, delimiter=",", skip_header=1, names=True, dtype=None,
                             encoding="utf-8")
        sat = data[data["profile"] == "saturation"]
        pre = data[data["profile"] == "pressure"]
        colour = (c, 0.2, 1.0 - c)
        ax_s.plot(1e3 * 0.5 * (sat["x1_lo"] + sat["x1_hi"]), sat["S_w"], "-o", ms=2, lw=0.7,
                  color=colour)
        x = 1e3 * 0.5 * (pre["x1_lo"] + pre["x1_hi"])
        mean, std = pre["p_mean"].astype(float), pre["p_std"].astype(float)
        ax_p.plot(x, mean, lw=0.7, color=colour)
        ax_p.fill_between(x, mean - 1.5 * std, mean + 1.5 * std, color=colour, alpha=0.1)
    ax_s.set_xlabel("X1 [mm]", fontsize=7)
    ax_s.set_ylabel("S_w (slices L_W / 20)", fontsize=7)
    ax_p.set_xlabel("X1 [mm]", fontsize=7)
    ax_p.set_ylabel("p [Pa] (+- 1.5 std, slices L_W / 50)", fontsize=7)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", type=Path, default=ROOT / "runs/drainage.toml")
    ap.add_argument("--ca", type=float, nargs="+", default=[1e-2, 1e-3, 1e-4, 1e-5])
    ap.add_argument("--m", type=float, nargs="+", default=[0.1, 1.0, 10.0])
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--ranks", type=int, default=1, help="MPI ranks per point")
    ap.add_argument("--out", type=Path, default=ROOT / "out/drainage_study")
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE for every point")
    ap.add_argument("--report-only", action="store_true",
                    help="run nothing; tabulate and plot the points that have outputs")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    points = [(ca, m) for ca in args.ca for m in args.m]

    def one(point: tuple[float, float]) -> Path:
        ca, m = point
        sets = [f"drainage.capillary_number={ca!r}", f"drainage.viscosity_ratio={m!r}",
                *args.set]
        return study.run_point(args.case, sets, point_dir(args.out, ca, m), ranks=args.ranks)

    if not args.report_only:
        with study.points_pool(args.jobs) as pool:
            list(pool.map(one, points))
    rows = [summarise(point_dir(args.out, ca, m), ca, m) for ca, m in points
            if (point_dir(args.out, ca, m) / "summary.json").exists()]
    if not rows:
        print(f"no point in {args.out} has finished yet", file=sys.stderr)
        return 1
    study.write_csv(rows, args.out / "drainage_study.csv")
    text = table(rows)
    (args.out / "drainage_study.md").write_text(text)
    print(text)
    plot_all(args.out, args.ca, args.m)
    return 0


if __name__ == "__main__":
    sys.exit(main())
