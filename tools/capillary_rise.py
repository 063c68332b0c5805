"""Lowest point of the equilibrium gap meniscus against H_min^eq over the contact angle (thesis
§4.6, Figs. 4.16-4.18): runs runs/capillary_rise.toml for each angle.

    .venv/bin/python tools/capillary_rise.py [--angles 15 30 45 60 75] [--resolution 40]
        [--start flat|jurin] [--t-end 3] [--jobs 2] [--out DIR] [--set KEY=VALUE ...]
    .venv/bin/python tools/capillary_rise.py --status [--out DIR]

`--start flat` is the thesis' start (the reservoir level everywhere, the rise from rest);
`--start jurin` fills the gap to Jurin's mean height H^eq above the reservoir
(`[capillary_rise] gap_fill`) and gives the plates' outer faces their static menisci
(`outer_menisci`), so the run only forms the gap meniscus and settles the small mismatch
instead of rising 3-4 D and swinging about the equilibrium for seconds. Each point is one
`dsph run` in OUT/theta<angle>; completed points are not run again. Results:
OUT/capillary_rise.csv, .md (means over the last quarter of each run; relative and absolute
errors of H_min above the mean far reservoir level, the thesis' measure, and above H_0, the
flat level under the outer menisci, Jurin's reference; theta_outer, the contact angle fitted
to the outer menisci; the thesis reads the absolute error against k h) and
OUT/capillary_rise.png. `--status` runs nothing and tabulates every OUT/theta<angle> as it
stands, finished or not, from its diagnostics.csv (the same last-quarter means, over the time
run so far): how long runs (D/dx = 40: about 12 h of one core per angle) are getting on.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from dsph import study
from dsph.cases.capillary_rise import jurin_height, lowest_meniscus_point
from dsph.config import load
from dsph.io.diagnostics import read_diagnostics
from dsph.physics.kernels import kernel_spec

ROOT = Path(__file__).resolve().parents[1]

CASE = ROOT / "runs/capillary_rise.toml"


def point_sets(theta: float, args) -> list[str]:
    """The --set items of one angle: resolution, contact angle, end time and, for
    --start jurin, the gap column at Jurin's height and the outer menisci."""
    sets = [f"capillary_rise.resolution={args.resolution}", f"tension.contact_angle={theta!r}",
            f"time.t_end={args.t_end!r}", *args.set]
    if args.start == "jurin":
        cfg = load(CASE, sets)
        d = cfg["capillary_rise"]["gap"]
        h = jurin_height(cfg["tension"]["wn"], theta, cfg["fluid"]["density"],
                         cfg["non_wetting"]["density"], -cfg["body_force"]["acceleration"][1], d)
        sets += [f"capillary_rise.gap_fill={h / d!r}", "capillary_rise.outer_menisci=true"]
    return sets


def run_point(theta: float, args) -> dict:
    where = study.run_point(CASE, point_sets(theta, args), args.out / f"theta{theta:g}")
    v = json.loads((where / "validation.json").read_text())
    exact = v["h_min_exact"]
    h_min = v["lowest_gap_meniscus_late_mean"]
    h_free = v["lowest_gap_meniscus_above_free_level_late_mean"]
    return {"theta": theta, "resolution": v["resolution"], "h_min": h_min,
            "h_min_std": v["lowest_gap_meniscus_late_std"], "h_min_exact": exact,
            "h_min_error": h_min / exact - 1, "h_min_abs_error": h_min - exact,
            "jurin_height": v["jurin_height"], "h_min_free": h_free,
            "h_min_free_std": v["lowest_gap_meniscus_above_free_level_late_std"],
            "h_min_error_free": h_free / exact - 1,
            "outer_contact_angle": v["outer_contact_angle_late_mean"],
            "time": v["time"]}


def status(out: Path) -> str:
    """One line per OUT/theta<angle>: time reached, last-quarter means of H_min above H_0 and
    above the far level against H_min^eq, and of the outer contact angle. The error above H_0
    is also given in units of the kernel support k h, the thesis' measure (Fig. 4.18: about
    one k h for D/dx > 25, whatever the angle)."""
    lines = ["| theta | D/dx | t [s] | done | H_min above H_0 [mm] | error | error [k h] | "
             "H_min above far level [mm] | error | theta_outer |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    found = sorted(out.glob("theta*/diagnostics.csv"), key=lambda f: float(f.parent.name[5:]))
    for diag in found:
        where = diag.parent
        cfg = load(where / "case.toml")
        theta = cfg["tension"]["contact_angle"]
        exact = lowest_meniscus_point(cfg["tension"]["wn"], theta, cfg["fluid"]["density"],
                                      cfg["non_wetting"]["density"],
                                      -cfg["body_force"]["acceleration"][1],
                                      cfg["capillary_rise"]["gap"])
        rows = read_diagnostics(diag)
        if not len(rows):
            continue
        late = rows.late_means(("lowest_gap_meniscus_above_free_level",
                                "lowest_gap_meniscus", "outer_contact_angle"))
        h0 = late["lowest_gap_meniscus_above_free_level_late_mean"]
        far = late["lowest_gap_meniscus_late_mean"]
        support = (kernel_spec(cfg["sph"]["kernel"]).support * cfg["sph"]["h_over_dx"]
                   * cfg["capillary_rise"]["gap"] / cfg["capillary_rise"]["resolution"])
        lines.append(
            f"| {theta:g} | {cfg['capillary_rise']['resolution']} | {rows['time'][-1]:.3f} | "
            f"{'yes' if study.completed(where) else 'no'} | {1e3 * h0:.2f} +- "
            f"{1e3 * late['lowest_gap_meniscus_above_free_level_late_std']:.2f} | "
            f"{100 * (h0 / exact - 1):+.1f} % | {(h0 - exact) / support:+.2f} | "
            f"{1e3 * far:.2f} | "
            f"{100 * (far / exact - 1):+.1f} % | "
            f"{late['outer_contact_angle_late_mean']:.1f} |")
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], path: Path, gap: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = load(CASE)
    theta = np.linspace(5.0, 85.0, 100)
    exact = [lowest_meniscus_point(cfg["tension"]["wn"], t, cfg["fluid"]["density"],
                                   cfg["non_wetting"]["density"],
                                   -cfg["body_force"]["acceleration"][1], gap) for t in theta]
    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    ax.plot(theta, np.array(exact) / gap, "k-", lw=0.8, label="H_min^eq")
    ax.plot([r["theta"] for r in rows], [r["h_min"] / gap for r in rows], "o", mfc="none",
            label=f"SPH, D/dx = {rows[0]['resolution']}, above the far reservoir level")
    ax.plot([r["theta"] for r in rows], [r["h_min_free"] / gap for r in rows], "s",
            mfc="none", label="SPH, above H_0 (flat level under the outer menisci)")
    ax.set_xlabel("contact angle [deg]")
    ax.set_ylabel("H_min / D")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--angles", type=float, nargs="+", default=[15.0, 30.0, 45.0, 60.0, 75.0])
    ap.add_argument("--resolution", type=int, default=40)
    ap.add_argument("--start", choices=("flat", "jurin"), default="flat")
    ap.add_argument("--t-end", type=float, default=3.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", type=Path, default=ROOT / "out/capillary_rise_study")
    ap.add_argument("--status", action="store_true",
                    help="run nothing; tabulate every OUT/theta<angle> as it stands")
    args = ap.parse_args()
    if args.status:
        if not list(args.out.glob("theta*/diagnostics.csv")):
            ap.error(f"no OUT/theta<angle>/diagnostics.csv in {args.out}")
        print(status(args.out))
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    with study.points_pool(args.jobs) as pool:
        rows = list(pool.map(lambda t: run_point(t, args), args.angles))
    study.write_csv(rows, args.out / "capillary_rise.csv")
    gap = load(CASE, args.set)["capillary_rise"]["gap"]
    lines = ["| theta | H_min^eq / D | H_min / D (far level) | error | error / D | "
             "H_min / D (H_0) | error | theta_outer |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['theta']:g} | {r['h_min_exact'] / gap:.3f} | {r['h_min'] / gap:.3f}"
                     f" | {100 * r['h_min_error']:+.1f} % | {r['h_min_abs_error'] / gap:+.3f} |"
                     f" {r['h_min_free'] / gap:.3f} | {100 * r['h_min_error_free']:+.1f} % |"
                     f" {r['outer_contact_angle']:.1f} |")
    (args.out / "capillary_rise.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    plot(rows, args.out / "capillary_rise.png", gap)
    return 0


if __name__ == "__main__":
    sys.exit(main())
