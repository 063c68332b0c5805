"""Period of the oscillating droplet against Rayleigh's tau = 2 pi sqrt(R^3 rho_n / (6 sigma))
over the interfacial tension (thesis §4.7, Fig. 4.19): runs runs/oscillating_droplet.toml for
each sigma.

    .venv/bin/python tools/oscillating_droplet.py [--tensions 0.5 1 1.5] [--periods 1.3]
        [--box 3] [--u0 5] [--jobs 2] [--out DIR] [--set KEY=VALUE ...]

Each point runs `--periods` Rayleigh periods (the fit of a damped sine to the quarter's centre
of mass needs little more than one) in OUT/sigma<sigma>; completed points are not run again.
`--box` is the side of the fluid box in units of R: with the density ratio 1000 the light
phase carries no inertia to speak of, so the thesis' 6 R can be narrowed to 3 R (a gap of
0.5 R = 10 dx to the walls at R/dx = 20), which is 4x fewer particles. The field (4.10) starts
each droplet with U_0 = u0 sqrt(sigma / 1 N/m), so that the amplitude (~ U_0 tau) is the same
for every sigma: (4.11) is the small-amplitude period, and at U_0 = 10 m/s, sigma = 1 N/m the
fitted period at R/dx = 10 is 30 % longer, against 2.8 % at 5 m/s. U_ref of (3.68) stays at
the case file's 10 m/s, so c and p_0 do not change with U_0.
Results: OUT/oscillating_droplet.csv, .md and OUT/period.png.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from dsph import study
from dsph.cases.droplet import rayleigh_period
from dsph.config import load

ROOT = Path(__file__).resolve().parents[1]

CASE = ROOT / "runs/oscillating_droplet.toml"


def run_point(sigma: float, args) -> dict:
    cfg = load(CASE, args.set)
    t_end = args.periods * rayleigh_period(cfg["droplet"]["radius"],
                                           cfg["non_wetting"]["density"], sigma)
    u0 = args.u0 * math.sqrt(sigma)
    where = study.run_point(CASE, [
        f"tension.wn={sigma!r}", f"droplet.box={args.box!r}", f"time.t_end={t_end!r}",
        f"droplet.u0={u0!r}", *args.set], args.out / f"sigma{sigma:g}")
    v = json.loads((where / "validation.json").read_text())
    return {"sigma": sigma, "period": v["period"], "period_std": v["period_std"],
            "period_exact": v["period_exact"], "period_error": v["period_error"],
            "radius": v["radius"], "time": v["time"]}


def plot(rows: list[dict], path: Path, rho_n: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    s = np.geomspace(min(r["sigma"] for r in rows) / 1.5, max(r["sigma"] for r in rows) * 1.5)
    radius = rows[0]["radius"]
    ax.loglog(s, [rayleigh_period(radius, rho_n, x) for x in s], "k-", lw=0.8,
              label="Rayleigh (4.11)")
    ax.errorbar([r["sigma"] for r in rows], [r["period"] for r in rows],
                yerr=[2 * r["period_std"] for r in rows], fmt="o", mfc="none", label="SPH")
    ax.set_xlabel("sigma_wn [N/m]")
    ax.set_ylabel("period [s]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tensions", type=float, nargs="+", default=[0.5, 1.0, 1.5])
    ap.add_argument("--periods", type=float, default=1.3)
    ap.add_argument("--u0", type=float, default=5.0, help="U_0 [m/s] at sigma = 1 N/m")
    ap.add_argument("--box", type=float, default=3.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", type=Path, default=ROOT / "out/oscillating_droplet_study")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with study.points_pool(args.jobs) as pool:
        rows = list(pool.map(lambda s: run_point(s, args), args.tensions))
    study.write_csv(rows, args.out / "oscillating_droplet.csv")
    lines = ["| sigma [N/m] | period [s] | +- (1 s.e.) | Rayleigh [s] | error |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['sigma']:g} | {r['period']:.4f} | {r['period_std']:.1e} | "
                     f"{r['period_exact']:.4f} | {100 * r['period_error']:+.2f} % |")
    (args.out / "oscillating_droplet.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    plot(rows, args.out / "period.png", load(CASE, args.set)["non_wetting"]["density"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
