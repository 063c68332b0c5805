"""Hydraulically disconnected wetting clusters of one snapshot (thesis §6.4, (6.6)-(6.7)):
the serial analysis of dsph/analysis/clusters.py, printed as totals, Euler characteristics
and one line per cluster.

    .venv/bin/python tools/clusters.py OUTDIR [--snapshot N|last]
        [--reservoir-above X | --reservoir-below X] [--axis 0] [--sample X0 X1]
        [--connection 1.5] [--film-ratio 0.1] [--bulk-kh F] [--csv FILE] [--json FILE]
    .venv/bin/python tools/clusters.py OUTDIR/snapshots/snap_00001000.h5 [...]

The box (extent, periodic axes) and the phases' rest densities come from OUTDIR/case.toml;
particle volumes are V = rho_0 dx^dim / rho (= 1 / n) from the snapshot's densities. A
cluster is connected to the wetting reservoir when one of its particles lies beyond
--reservoir-above X (or below --reservoir-below X) along --axis (metres); without either,
every cluster counts as disconnected (said in the output). Saturations are over the fluid
volume of the sample, the fluid particles with X0 <= X_axis < X1 (--sample; default all
fluid). P_C^bbox averages every particle of n and w in a box, or with --bulk-kh F only those
with no particle of the other fluid within F k h. --csv / --json write the table / the
whole analysis (dsph/io/clusters.py).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from dsph.analysis.clusters import (
    CLASS_NAMES,
    CONNECTION,
    FILM_RATIO,
    ClusterAnalysis,
    analyse,
    no_other_fluid_within,
)
from dsph.cases import make_case
from dsph.config import load
from dsph.io.clusters import write_cluster_csv, write_cluster_json
from dsph.io.snapshots import read_snapshot
from dsph.physics.kernels import kernel_spec

PHASE_NAMES = {0: "w", 1: "n", 2: "s"}


def find_snapshot(path: Path, which: str) -> tuple[Path, Path]:
    """(snapshot file, run directory) from a run directory or a snapshot file in it."""
    if path.suffix == ".h5":
        return path, path.parent.parent
    found = sorted((path / "snapshots").glob("snap_*.h5"))
    if not found:
        raise SystemExit(f"{path}: no snapshots/snap_*.h5")
    if which == "last":
        return found[-1], path
    pick = path / "snapshots" / f"snap_{int(which):08d}.h5"
    if not pick.exists():
        steps = ", ".join(str(int(p.stem.split("_")[1])) for p in found)
        raise SystemExit(f"{path}: no snapshot of step {which}; there are steps {steps}")
    return pick, path


def analyse_snapshot(snapshot: Path, rundir: Path, args) -> tuple[ClusterAnalysis, dict]:
    case_file = rundir / "case.toml"
    if not case_file.exists():
        raise SystemExit(f"{rundir}: no case.toml (the box and the densities come from it)")
    cfg = load(case_file)
    domain = make_case(cfg).domain()
    s = read_snapshot(snapshot)
    a = s["attrs"]
    dim, dx = int(a["dim"]), float(a["dx"])
    x, phase = s["position"], s["phase"].astype(np.int64)
    fluid = s["kind"] == 0
    rho0 = [cfg["fluid"]["density"], cfg["non_wetting"]["density"]]
    if rho0[1] is None:
        raise SystemExit(f"{rundir}: a single-phase run; the cluster analysis needs w and n")
    volume = np.full(len(x), dx**dim)
    for p, rho in enumerate(rho0):
        on = fluid & (phase == p)
        volume[on] = rho * dx**dim / s["density"][on]
    reservoir = np.zeros(len(x), dtype=bool)
    if args.reservoir_above is not None:
        reservoir = x[:, args.axis] > args.reservoir_above
    elif args.reservoir_below is not None:
        reservoir = x[:, args.axis] < args.reservoir_below
    sample = fluid.copy()
    if args.sample is not None:
        sample &= (x[:, args.axis] >= args.sample[0]) & (x[:, args.axis] < args.sample[1])
    fluid_volume = float(np.sum(volume[sample]))
    bulk = None
    if args.bulk_kh is not None:
        kh = kernel_spec(str(a["kernel"])).support * float(a["h"])
        bulk = no_other_fluid_within(x, phase, domain, args.bulk_kh * kh)
    result = analyse(x, s["id"], phase, volume, s["pressure"], domain, dx, reservoir,
                     fluid_volume, bulk=bulk, sample=sample, connection=args.connection,
                     film_ratio=args.film_ratio)
    meta = {"snapshot": str(snapshot), "time": float(a["time"]), "step": int(a["step"]),
            "particles": len(x), "dim": dim, "dx": dx, "fluid_volume": fluid_volume,
            "reservoir": reservoir.any()}
    return result, meta


def report(result: ClusterAnalysis, meta: dict) -> str:
    t, dim, dx = result.totals, meta["dim"], meta["dx"]
    lines = [f"{meta['snapshot']}: t = {meta['time']:.6g} s, step {meta['step']}, "
             f"{meta['particles']} particles, {dim}D, dx = {dx:g} m"]
    if not meta["reservoir"]:
        lines.append("no particle in a reservoir region (--reservoir-above/below): every "
                     "cluster counts as disconnected")
    lines.append(f"clusters of w: {t['clusters']} ({t['clusters_connected']} connected to "
                 f"the reservoir, S = {t['saturation_w_connected']:.4f}; "
                 f"{t['clusters_disconnected']} disconnected, "
                 f"S = {t['saturation_w_disconnected']:.4f})")
    lines.append("disconnected by class: " + ", ".join(
        f"{name} {t[f'clusters_{name}']} (S = {t[f'saturation_{name}']:.4f})"
        for name in CLASS_NAMES))
    lines.append("Euler characteristic: " + ", ".join(
        f"{PHASE_NAMES.get(p, p)} {chi}" for p, chi in result.euler.items()))
    if len(result.table):
        lines.append(f"{'id':>10} {'class':>10} {'particles':>9} {'saturation':>10} "
                     f"{'centroid / dx':>22} {'V/Vconv':>8} {'P_C^bbox':>11} "
                     f"{'box / dx':>16}")
    for r in result.table.rows(meta["fluid_volume"]):
        centroid = " ".join(f"{r[f'centroid_{a}'] / dx:7.1f}" for a in "xyz"[:dim])
        box = " x ".join(f"{r[f'box_length_{i + 1}'] / dx:.1f}" for i in range(dim))
        ratio = r["hull_ratio"]
        lines.append(f"{r['id']:>10} {r['class']:>10} {r['particles']:>9} "
                     f"{r['saturation']:>10.5f} {centroid:>22} "
                     f"{ratio if math.isnan(ratio) else round(ratio, 4):>8} "
                     f"{r['pc_bbox']:>11.4g} {box:>16}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("path", type=Path, help="run directory or snapshot file")
    ap.add_argument("--snapshot", default="last", help="step of the snapshot (default last)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--reservoir-above", type=float, help="reservoir beyond X along --axis")
    where.add_argument("--reservoir-below", type=float, help="reservoir below X along --axis")
    ap.add_argument("--axis", type=int, default=0, help="axis of --reservoir and --sample")
    ap.add_argument("--sample", type=float, nargs=2, metavar=("X0", "X1"),
                    help="the sample's extent along --axis (its fluid volume)")
    ap.add_argument("--connection", type=float, default=CONNECTION,
                    help=f"connection distance in dx (default {CONNECTION})")
    ap.add_argument("--film-ratio", type=float, default=FILM_RATIO,
                    help=f"critical V / V_conv of (6.7) (default {FILM_RATIO})")
    ap.add_argument("--bulk-kh", type=float,
                    help="average P_C^bbox over particles with no other fluid within F k h")
    ap.add_argument("--csv", type=Path, help="write the table here")
    ap.add_argument("--json", type=Path, help="write the whole analysis here")
    args = ap.parse_args(argv)
    snapshot, rundir = find_snapshot(args.path, args.snapshot)
    try:
        result, meta = analyse_snapshot(snapshot, rundir, args)
    except ValueError as e:
        raise SystemExit(f"{snapshot}: {e}") from None
    print(report(result, meta))
    if args.csv:
        write_cluster_csv(args.csv, result.table, meta["fluid_volume"])
    if args.json:
        write_cluster_json(args.json, result, meta["fluid_volume"], PHASE_NAMES,
                           **{k: meta[k] for k in ("snapshot", "time", "step")})
    return 0


if __name__ == "__main__":
    sys.exit(main())
