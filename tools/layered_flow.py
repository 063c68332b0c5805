"""Relative permeabilities of co-current layered flow (thesis §4.5, Fig. 4.13): runs
runs/layered_flow.toml for every viscosity ratio M = mu_n / mu_w and non-wetting saturation
S_n, and plots k_r,n and k_r,w against the closed forms of Yiotis et al.

    .venv/bin/python tools/layered_flow.py [--ratios 0.01 0.1 10 100]
        [--saturations 0.1 0.2 ... 0.9] [--resolution 45] [--jobs 2] [--out DIR]
        [--t-end 50]
    .venv/bin/python tools/layered_flow.py --collect [--out DIR]

The smaller of the two viscosities is 1e-3 Pa s and the larger M or 1/M times that (inside the
thesis' range 1e-4 ... 1e-1 Pa s): Re_max = rho U_ref 2L / min mu stays below 10. With
1e-4 Pa s for the low-viscosity phase instead, Re_max is ~800 and the fast layer's particles
disorder (measured, M = 0.1, 2L/dx = 45: k_r,n -28 %, profile error 18 % of the peak). Each point
is one `dsph run` stopping at steady state (or at --t-end: at M = 0.01 the kinetic energy
keeps a +-1 % ripple, the sliding rows' rub at p_0 = 0.01, above the 1e-4 steady
tolerance; 1.2 s is five viscous times L^2 / nu of the core) in OUT/M<M>_S<S>; a completed
point is not run again, an interrupted one continues from its checkpoint. Results:
OUT/layered_flow.csv, OUT/layered_flow.md (errors; the thesis' acceptance band is
0.2 <= S_n <= 0.8, taken on the requested S_n since the films take whole lattice rows) and
OUT/relative_permeability.png. --collect runs nothing and tabulates every completed point in OUT,
so that matrices built by several calls (different S_n per M) come out as one table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from dsph import study
from dsph.cases.layered_flow import yiotis
from dsph.run import completed

ROOT = Path(__file__).resolve().parents[1]

MU_MIN = 1e-3


def viscosities(m: float) -> tuple[float, float]:
    """(mu_w, mu_n) with ratio m = mu_n / mu_w and the smaller one MU_MIN."""
    mu_w = MU_MIN * max(1.0, 1.0 / m)
    return mu_w, m * mu_w


def point_dir(out: Path, m: float, s_n: float) -> Path:
    return out / f"M{m:g}_S{s_n:g}"


def run_point(m: float, s_n: float, n: int, out: Path, t_end: float = 50.0) -> dict:
    mu_w, mu_n = viscosities(m)
    where = study.run_point(ROOT / "runs/layered_flow.toml", [
        f"fluid.viscosity={mu_w!r}", f"non_wetting.viscosity={mu_n!r}",
        f"layered_flow.saturation_n={s_n!r}", f"layered_flow.resolution={n}",
        f"time.t_end={t_end!r}"], point_dir(out, m, s_n))
    return result_row(m, s_n, where)


def collect(out: Path) -> list[dict]:
    """Rows of every completed point in `out`, ordered by M and S_n."""
    found = []
    for where in out.glob("M*_S*"):
        if not completed(where):
            continue
        m_text, s_text = where.name[1:].split("_S")
        found.append((float(m_text), float(s_text), where))
    return [result_row(m, s, where) for m, s, where in sorted(found)]


def result_row(m: float, s_n: float, where: Path) -> dict:
    v = json.loads((where / "validation.json").read_text())
    return {"M": m, "S_n_target": s_n, "S_n": v["saturation_n"], "kr_n": v["kr_n"],
            "kr_n_exact": v["kr_n_exact"], "kr_n_error": v["kr_n_error"], "kr_w": v["kr_w"],
            "kr_w_exact": v["kr_w_exact"], "kr_w_error": v["kr_w_error"],
            "profile_rms_error": v["profile_rms_error"], "time": v["time"],
            "resolution": v["resolution"]}


def plot(rows: list[dict], path: Path) -> None:
    from dsph.io.validation import pyplot

    fig = figure(rows)
    fig.savefig(path, dpi=150)
    pyplot().close(fig)


def figure(rows: list[dict]):
    """k_r against S_n: closed forms (lines) and the SPH points (markers)."""
    from dsph.io.validation import pyplot

    fig, ax = pyplot().subplots(figsize=(5, 4))
    s = np.linspace(0.0, 1.0, 200)
    for k, m in enumerate(sorted({r["M"] for r in rows})):
        colour = f"C{k}"
        kn = [yiotis(x, m)[0] for x in s]
        ax.semilogy(s, kn, "-", color=colour, lw=0.8, label=f"k_r,n closed form, M = {m:g}")
        pts = [r for r in rows if r["M"] == m]
        ax.semilogy([r["S_n"] for r in pts], [r["kr_n"] for r in pts], "o", color=colour,
                    mfc="none")
    ax.semilogy(s, [yiotis(x, 1.0)[1] for x in s], "k-", lw=0.8, label="k_r,w closed form")
    ax.semilogy([r["S_n"] for r in rows], [r["kr_w"] for r in rows], "k^", mfc="none",
                label="SPH (markers)")
    ax.set_xlabel("S_n")
    ax.set_ylabel("k_r")
    ax.set_ylim(1e-3, 1e2)
    ax.legend(fontsize=6)
    fig.tight_layout()
    return fig


def tabulate(rows: list[dict], out: Path) -> str:
    """Write OUT/layered_flow.csv, .md and relative_permeability.png; returns the table."""
    study.write_csv(rows, out / "layered_flow.csv")
    lines = ["| M | S_n (requested) | S_n | k_r,n | exact | error | k_r,w | exact | error |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['M']:g} | {r['S_n_target']:g} | {r['S_n']:.3f} | {r['kr_n']:.4g}"
                     f" | {r['kr_n_exact']:.4g} | {100 * r['kr_n_error']:+.2f} % | "
                     f"{r['kr_w']:.4g} | {r['kr_w_exact']:.4g} | "
                     f"{100 * r['kr_w_error']:+.2f} % |")
    band = [r for r in rows if 0.2 - 1e-9 <= r["S_n_target"] <= 0.8 + 1e-9]
    if band:
        worst = max(band, key=largest_error)
        lines.append(f"\nLargest error for requested 0.2 <= S_n <= 0.8: "
                     f"{100 * largest_error(worst):.2f} % (M = {worst['M']:g}, "
                     f"S_n = {worst['S_n']:.3f})")
    table = "\n".join(lines) + "\n"
    (out / "layered_flow.md").write_text(table)
    plot(rows, out / "relative_permeability.png")
    return table


def largest_error(row: dict) -> float:
    return max(abs(row["kr_n_error"]), abs(row["kr_w_error"]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ratios", type=float, nargs="+", default=[0.01, 0.1, 10.0, 100.0])
    ap.add_argument("--saturations", type=float, nargs="+",
                    default=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9])
    ap.add_argument("--resolution", type=int, default=45)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "out/layered_flow_matrix")
    ap.add_argument("--t-end", type=float, default=50.0,
                    help="end time of a point that does not reach the steady state first")
    ap.add_argument("--collect", action="store_true",
                    help="run nothing; tabulate and plot every completed point in OUT")
    args = ap.parse_args()
    if args.collect:
        rows = collect(args.out)
        if not rows:
            ap.error(f"no completed point in {args.out}: run the matrix first")
        if len({r["resolution"] for r in rows}) > 1:
            ap.error(f"{args.out} holds points at 2L/dx = "
                     f"{sorted({r['resolution'] for r in rows})}: one table per resolution, "
                     "so give each resolution its own --out")
    else:
        args.out.mkdir(parents=True, exist_ok=True)
        matrix = [(m, s) for m in args.ratios for s in args.saturations]
        with study.points_pool(args.jobs) as pool:
            rows = list(pool.map(
                lambda p: run_point(p[0], p[1], args.resolution, args.out, args.t_end), matrix))
    print(tabulate(rows, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
