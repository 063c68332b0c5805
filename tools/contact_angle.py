"""Contact angle of a sessile droplet from a snapshot, and the sweep over Young's angle that
runs runs/sessile_droplet.toml for each (issue 19).

    .venv/bin/python tools/contact_angle.py OUTDIR [--snapshot N|last] [--average K]
        [--cut KH] [--band A B] [--radius KH] [--method colour|pairs]
    .venv/bin/python tools/contact_angle.py --angles 15 30 45 60 90 120 150 [--resolution 20]
        [--dim 2] [--drop n|w] [--jobs 1] [--out DIR] [--set KEY=VALUE ...] [--average K]
    .venv/bin/python tools/contact_angle.py --status [--out DIR] [--average K]

OUTDIR mode measures one run (a `sessile_droplet` output directory) at its snapshot of step N
(default the last), with dsph/analysis/contact_angle.py: theta from the circle (2D) / sphere
(3D) fitted to the interface more than --cut k h above the wall (default 2), theta at the
contact line from the interface between --band A B k h above the wall (default 2 dx ... 2 k
h), the spurious currents within --radius k h of the contact line (default 2), and the
kinetic energy of diagnostics.csv against its peak up to the snapshot: equilibrium when it is
down by 1e4. --average K takes the mean and spread over the last K snapshots up to N (the
lattice-like particle arrangement moves the fitted circle by a fraction of dx from one
snapshot to the next).

The sweep runs one point per angle in OUT/theta<angle>_<drop> (completed points are not run
again). The drop is n below 90 degrees and at 90, w above (unless --drop is given), so that it
shows 90 ... 180 degrees inside and is never a thin film; above 90 degrees sigma_ws = -sigma_wn
cos theta and sigma_ns = 0 (Young's (2.86) needs sigma_ns >= 0; the case file's ws = 0 is
kept below 90). Results: OUT/sessile_droplet.csv and .md (each point's last snapshot, or the
mean of its last K with --average K; the measurement options apply too).
`--status` runs nothing: one line per OUT/theta*/ as it stands, from its newest snapshot.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from dsph import study
from dsph.analysis.contact_angle import measure, through_w
from dsph.cases import make_case
from dsph.cases.sessile_droplet import PHASES, WALL_SURFACE, kinetic_energy_drop
from dsph.config import load
from dsph.io.diagnostics import Diagnostics, read_diagnostics
from dsph.io.snapshots import read_snapshot
from dsph.physics.kernels import kernel_spec

ROOT = Path(__file__).resolve().parents[1]

CASE = ROOT / "runs/sessile_droplet.toml"


# ---------------------------------------------------------------- one run
def snapshots(outdir: Path) -> list[Path]:
    return sorted((Path(outdir) / "snapshots").glob("snap_*.h5"))


def pick_snapshots(outdir: Path, which: str = "last", average: int = 1) -> list[Path]:
    """The snapshot of step `which` (or the last) and the average - 1 before it."""
    found = snapshots(outdir)
    if not found:
        raise SystemExit(f"{outdir}: no snapshots/snap_*.h5")
    if which == "last":
        end = len(found)
    else:
        steps = [int(p.stem.split("_")[1]) for p in found]
        if int(which) not in steps:
            raise SystemExit(f"{outdir}: no snapshot of step {which}; there are steps "
                             f"{', '.join(map(str, steps))}")
        end = steps.index(int(which)) + 1
    return found[max(0, end - average):end]


def measure_snapshot(path: Path, cfg, cut: float | None = None,
                     band: tuple[float, float] | None = None,
                     radius: float | None = None, method: str = "colour") -> dict:
    """The contact-angle measures of one snapshot of a sessile_droplet run (cut, band, radius
    in units of k h; None: the defaults of dsph.analysis.contact_angle.measure)."""
    s = read_snapshot(path)
    a = s["attrs"]
    dx, h = float(a["dx"]), float(a["h"])
    kh = kernel_spec(str(a["kernel"])).support * h
    case = make_case(cfg)
    dom = case.domain()
    lengths = [float(dom.length[i]) if p else None for i, p in enumerate(dom.periodic)]
    if band is not None:
        band = (band[0] * kh, band[1] * kh)
    m = measure(s["position"], s["velocity"], s["phase"], s["kind"], WALL_SURFACE, dx, kh,
                PHASES[cfg["sessile_droplet"]["drop"]], lengths=lengths,
                cut=None if cut is None else cut * kh, band=band,
                radius=None if radius is None else radius * kh, method=method)
    line = m.contact_line
    return {"time": float(a["time"]), "step": int(a["step"]), "particles": int(len(s["id"])),
            "theta_circle": m.theta_circle, "alpha_circle": m.alpha_circle,
            "radius": m.radius, "centre": m.centre, "fit_points": m.fit_points,
            "fit_rms": m.fit_rms, "theta_contact_line": m.theta_contact_line,
            "contact_line_sides": [through_w(x, m.drop_phase) for x in line.sides],
            "contact_line_where": line.where, **m.currents, "dx": dx, "kh": kh}


def measure_run(outdir: Path, which: str = "last", average: int = 1, **options) -> dict:
    """measure_snapshot over the chosen snapshots (means, and spreads when average > 1), with
    Young's angle, the drop, and the kinetic energy up to the (last) snapshot's time."""
    outdir = Path(outdir)
    cfg = load(outdir / "case.toml")
    if cfg.builder != "sessile_droplet":
        raise SystemExit(f"{outdir}: a {cfg.builder} run, not a sessile_droplet one")
    found = [measure_snapshot(p, cfg, **options) for p in pick_snapshots(outdir, which, average)]
    last = dict(found[-1])
    for key in ("theta_circle", "theta_contact_line", "radius", "cl_max_speed",
                "cl_rms_speed", "far_max_speed"):
        values = np.array([f[key] for f in found], dtype=float)
        last[key] = float(np.mean(values))
        last[f"{key}_std"] = float(np.std(values)) if len(found) > 1 else math.nan
    last["snapshots"] = len(found)
    case = make_case(cfg)
    last.update({"contact_angle": case.theta, "drop": case.drop, "inside_angle": case.alpha,
                 "resolution": case.n, "dim": case.dim})
    diag = read_diagnostics(outdir)
    if len(diag):
        keep = diag["time"] <= last["time"] * (1 + 1e-9)
        last.update(kinetic_energy_drop(Diagnostics({k: v[keep] for k, v in
                                                     diag.columns.items()})))
    return last


def report(r: dict) -> str:
    """The measures of measure_run as lines of text."""
    young = r["contact_angle"]

    def spread(key: str) -> str:
        return f" +- {r[f'{key}_std']:.2f}" if r["snapshots"] > 1 else ""

    sides = ", ".join(f"{x:.1f}" for x in r["contact_line_sides"])
    where = ", ".join(f"{1e3 * x:.4f}" for x in r["contact_line_where"])
    lines = [
        f"t = {r['time']:.5g} s (step {r['step']}, {r['snapshots']} snapshot(s)), "
        f"{r['particles']} particles, {r['dim']}D, R0/dx = {r['resolution']}, drop {r['drop']}: "
        f"Young's theta = {young:.4g} deg through w ({r['inside_angle']:.4g} inside the drop)",
        f"circle fit:   theta = {r['theta_circle']:.2f}{spread('theta_circle')} deg "
        f"({r['theta_circle'] - young:+.2f}), R = {1e3 * r['radius']:.4f} mm, centre "
        f"({', '.join(f'{1e3 * c:.4f}' for c in r['centre'])}) mm, {r['fit_points']} points "
        f"more than the cut above the wall, rms {r['fit_rms'] / r['dx']:.3f} dx",
        f"contact line: theta = {r['theta_contact_line']:.2f}{spread('theta_contact_line')} deg "
        f"({r['theta_contact_line'] - young:+.2f}; sides {sides}), at {where} mm",
        f"currents:     within the radius of the contact line max|u| = "
        f"{r['cl_max_speed']:.3e}, rms {r['cl_rms_speed']:.3e} m/s ({r['cl_particles']} "
        f"particles); elsewhere max|u| = {r['far_max_speed']:.3e} m/s"]
    if "kinetic_energy_ratio" in r:
        lines.append(
            f"kinetic energy: peak {r['kinetic_energy_peak']:.3e} J at t = "
            f"{r['kinetic_energy_peak_time']:.4g} s, now {r['kinetic_energy']:.3e} J = "
            f"{r['kinetic_energy_ratio']:.2e} of it: equilibrium (1e-4) "
            f"{'reached' if r['equilibrium'] else 'not reached'}")
    return "\n".join(lines)


# ---------------------------------------------------------------- the sweep
def auto_drop(theta: float) -> str:
    """n up to 90 degrees, w above: the drop then shows 90 ... 180 degrees inside."""
    return "n" if theta <= 90.0 else "w"


def point_sets(theta: float, args) -> tuple[str, list[str]]:
    """(drop, the --set items) of one angle: above 90 degrees sigma_ws = -sigma_wn cos theta
    (at least the case file's), so that sigma_ns = sigma_ws + sigma_wn cos theta >= 0."""
    drop = args.drop or auto_drop(theta)
    sets = [f"sessile_droplet.resolution={args.resolution}", f"case.dim={args.dim}",
            f"sessile_droplet.drop={drop}", f"tension.contact_angle={theta!r}", *args.set]
    t = load(CASE, [s for s in sets if not s.startswith("tension.contact_angle=")])["tension"]
    need = -t["wn"] * math.cos(math.radians(theta))
    if need > t["ws"]:
        sets.insert(4, f"tension.ws={need!r}")
    return drop, sets


def point_dir(out: Path, theta: float, drop: str) -> Path:
    return out / f"theta{theta:g}_{drop}"


def measure_options(args) -> dict:
    """The measurement's command-line options (units of k h) as measure_snapshot takes them."""
    return {"cut": args.cut, "radius": args.radius, "method": args.method,
            "band": None if args.band is None else tuple(args.band)}


def run_point(theta: float, args) -> dict:
    drop, sets = point_sets(theta, args)
    where = study.run_point(CASE, sets, point_dir(args.out, theta, drop))
    r = measure_run(where, "last", args.average, **measure_options(args))
    summary = json.loads((where / "summary.json").read_text())
    return table_row(theta, r, summary)


def table_row(theta: float, r: dict, summary: dict) -> dict:
    return {"theta": theta, "drop": r["drop"], "theta_circle": r["theta_circle"],
            "theta_contact_line": r["theta_contact_line"], "snapshots": r["snapshots"],
            "theta_circle_std": r["theta_circle_std"],
            "theta_contact_line_std": r["theta_contact_line_std"],
            "error_circle": r["theta_circle"] - theta,
            "error_contact_line": r["theta_contact_line"] - theta,
            "cl_max_speed": r["cl_max_speed"], "cl_rms_speed": r["cl_rms_speed"],
            "far_max_speed": r["far_max_speed"],
            "kinetic_energy_ratio": r.get("kinetic_energy_ratio", math.nan),
            "equilibrium": r.get("equilibrium", False), "particles": r["particles"],
            "steps": summary.get("steps"), "wall_seconds": summary.get("wall_seconds"),
            "time": r["time"], "resolution": r["resolution"], "dim": r["dim"]}


def _spread(r: dict, key: str) -> str:
    """ +- the standard deviation over the snapshots averaged, if more than one."""
    return f" +- {r[f'{key}_std']:.2f}" if r.get("snapshots", 1) > 1 else ""


def table(rows: list[dict]) -> str:
    lines = ["| theta | drop | theta (circle) | error | theta (contact line) | error | "
             "CL max\\|u\\| [m/s] | CL rms\\|u\\| [m/s] | max\\|u\\| elsewhere | KE / peak | "
             "equilibrium | particles | steps | wall [s] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        wall = r["wall_seconds"]
        lines.append(
            f"| {r['theta']:g} | {r['drop']} | "
            f"{r['theta_circle']:.2f}{_spread(r, 'theta_circle')} | {r['error_circle']:+.2f} | "
            f"{r['theta_contact_line']:.2f}{_spread(r, 'theta_contact_line')} | "
            f"{r['error_contact_line']:+.2f} | {r['cl_max_speed']:.2e} | "
            f"{r['cl_rms_speed']:.2e} | {r['far_max_speed']:.2e} | "
            f"{r['kinetic_energy_ratio']:.1e} | {'yes' if r['equilibrium'] else 'no'} | "
            f"{r['particles']} | {r['steps']} | "
            f"{'-' if wall is None else f'{wall:.0f}'} |")
    return "\n".join(lines) + "\n"


def status(out: Path, average: int = 1, **options) -> str:
    """One line per OUT/theta*/ with a snapshot: its newest snapshot(s) measured, finished or
    not (time, angles, currents, kinetic energy against its peak so far)."""
    rows = []
    for where in sorted(out.glob("theta*_*"), key=lambda p: float(p.name[5:].split("_")[0])):
        if not (where / "case.toml").exists() or not snapshots(where):
            continue
        r = measure_run(where, "last", average, **options)
        summary = (json.loads((where / "summary.json").read_text())
                   if (where / "summary.json").exists() else {})
        row = table_row(r["contact_angle"], r, summary)
        row["done"] = study.completed(where)
        rows.append(row)
    if not rows:
        return "no OUT/theta*_*/ with snapshots\n"
    lines = table(rows).splitlines()
    lines[0] = "| t [s] | done " + lines[0]
    lines[1] = "|---|---" + lines[1]
    for k, r in enumerate(rows):
        lines[k + 2] = f"| {r['time']:.4g} | {'yes' if r['done'] else 'no'} " + lines[k + 2]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("outdir", nargs="?", type=Path, help="measure this sessile_droplet run")
    ap.add_argument("--snapshot", default="last", help="step of the snapshot, or last")
    ap.add_argument("--average", type=int, default=1,
                    help="average over this many snapshots up to --snapshot")
    ap.add_argument("--cut", type=float, help="circle fit above this height [k h]; default 2")
    ap.add_argument("--band", type=float, nargs=2, metavar=("A", "B"),
                    help="contact-line fit between these heights [k h]; default 2 dx ... 2")
    ap.add_argument("--radius", type=float,
                    help="contact-line currents within this distance [k h]; default 2")
    ap.add_argument("--method", choices=("colour", "pairs"), default="colour")
    ap.add_argument("--angles", type=float, nargs="+")
    ap.add_argument("--resolution", type=int, default=20)
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2)
    ap.add_argument("--drop", choices=("n", "w"))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", type=Path, default=ROOT / "out/sessile_droplet_study")
    ap.add_argument("--status", action="store_true",
                    help="run nothing; measure every OUT/theta*/ as it stands")
    args = ap.parse_args()
    if args.status:
        print(status(args.out, args.average, **measure_options(args)), end="")
        return 0
    if args.outdir is not None:
        print(report(measure_run(args.outdir, args.snapshot, args.average,
                                 **measure_options(args))))
        return 0
    if not args.angles:
        ap.error("give OUTDIR to measure a run, --angles to run a sweep, or --status")
    args.out.mkdir(parents=True, exist_ok=True)
    with study.points_pool(args.jobs) as pool:
        rows = list(pool.map(lambda t: run_point(t, args), args.angles))
    study.write_csv(rows, args.out / "sessile_droplet.csv")
    text = table(rows)
    (args.out / "sessile_droplet.md").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
