"""Capillary pressure of the relaxed droplet against resolution (thesis §4.4, Fig. 4.9) and the
spurious currents left at equilibrium: runs runs/droplet.toml for each kernel and R/dx.

    .venv/bin/python tools/droplet_study.py [--resolutions 8 16 32] [--kernels wendland_c4
        quintic] [--dim 2] [--t-end 1.0] [--jobs 2] [--out DIR] [--set KEY=VALUE ...]

Each point is one `dsph run` in OUT/<kernel>_<R/dx>; completed points are not run again.
Results: OUT/droplet_study.csv, .md and OUT/droplet_study.png (|P_C / P_C^eq - 1| and the
kinetic energy at the end against R/dx).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from dsph import study

ROOT = Path(__file__).resolve().parents[1]


def run_point(kernel: str, n: int, args) -> dict:
    where = study.run_point(ROOT / "runs/droplet.toml", [
        f"sph.kernel={kernel}", f"droplet.resolution={n}", f"case.dim={args.dim}",
        f"time.t_end={args.t_end!r}", *args.set], args.out / f"{kernel}_{n}")
    v = json.loads((where / "validation.json").read_text())
    return {"kernel": kernel, "resolution": n, "dim": args.dim, "pc_exact": v["pc_exact"],
            "pc_va_error": v["pc_va_error"],
            "pc_va_bulk_error": v["pc_va_bulk_error"], "pc_sa_error": v["pc_sa_error"],
            "kinetic_energy": v["kinetic_energy"], "max_speed": v["max_speed"],
            "capillary_number_spurious": v["capillary_number_spurious"], "time": v["time"]}


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(8, 3.4))
    for k, kernel in enumerate(sorted({r["kernel"] for r in rows})):
        pts = sorted((r for r in rows if r["kernel"] == kernel), key=lambda r: r["resolution"])
        n = [r["resolution"] for r in pts]
        a.loglog(n, [abs(r["pc_va_error"]) for r in pts], "o-", color=f"C{k}",
                 label=f"P_C^va, {kernel}")
        a.loglog(n, [abs(r["pc_va_bulk_error"]) for r in pts], "^:", color=f"C{k}",
                 label=f"P_C^va bulk, {kernel}")
        a.loglog(n, [abs(r["pc_sa_error"]) for r in pts], "s--", color=f"C{k}",
                 label=f"P_C^sa, {kernel}")
        b.loglog(n, [r["capillary_number_spurious"] for r in pts], "o-", color=f"C{k}",
                 label=kernel)
    resolutions = sorted({r["resolution"] for r in rows})
    for ax in (a, b):
        ax.set_xticks(resolutions, [str(n) for n in resolutions])
        ax.minorticks_off()
    a.set_xlabel("R / dx")
    a.set_ylabel("|P_C / P_C^eq - 1|")
    a.legend(fontsize=7)
    b.set_xlabel("R / dx")
    b.set_ylabel("mu max|u| / sigma at the end")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--resolutions", type=int, nargs="+", default=[8, 16, 32])
    ap.add_argument("--kernels", nargs="+", default=["wendland_c4", "quintic"])
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--t-end", type=float, default=1.0)  # see runs/droplet.toml
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", type=Path, default=ROOT / "out/droplet_study")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    matrix = [(k, n) for k in args.kernels for n in args.resolutions]
    with study.points_pool(args.jobs) as pool:
        rows = list(pool.map(lambda p: run_point(p[0], p[1], args), matrix))
    study.write_csv(rows, args.out / "droplet_study.csv")
    lines = ["| kernel | R/dx | P_C^va error | P_C^va bulk error | P_C^sa error | kinetic energy"
             " | Ca spurious |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['kernel']} | {r['resolution']} | {100 * r['pc_va_error']:+.2f} % | "
                     f"{100 * r['pc_va_bulk_error']:+.2f} % | "
                     f"{100 * r['pc_sa_error']:+.2f} % | {r['kinetic_energy']:.3g} | "
                     f"{r['capillary_number_spurious']:.3g} |")
    (args.out / "droplet_study.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    plot(rows, args.out / "droplet_study.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
