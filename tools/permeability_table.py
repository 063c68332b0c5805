"""Permeability of SC, BCC and FCC sphere packings (issue 4, thesis §4.3): runs
runs/sphere_packing.toml for every lattice and porosity the lattice allows, at one resolution,
and writes a table of k/D^2 against Carman-Kozeny and against Zick & Homsy (1982) for SC.

    .venv/bin/python tools/permeability_table.py [--resolution 30] [--jobs 2]
        [--lattices sc bcc fcc] [--porosities 0.3 0.476 0.6 0.8] [--out /path/to/runs]
    .venv/bin/python tools/permeability_table.py --lattices sc --porosities 0.476 \
        --resolution 20 30 40           # convergence

Each point is one `dsph run` (stopping at steady state) in OUT/<lattice>_<phi>_<n>; a point
that stopped at steady state (or t_end) is not run again, one stopped by a signal or a failure
continues from its newest checkpoint, so an interrupted table continues where it stopped.
Results: OUT/permeability_table.csv and .md.

Published values: dsph.analysis.references (Zick & Homsy 1982 for SC; phi = 0.6, c = 0.4, is
interpolated between their c = 0.343 and 0.45).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from dsph import study
from dsph.analysis.references import sc_spheres_k_over_d2
from dsph.geometry.sphere_packing import porosity_range

ROOT = Path(__file__).resolve().parents[1]


def run_point(lattice: str, phi: float, n: int, out: Path, settings: list[str]) -> dict:
    name = f"{lattice}_{phi:g}_{n}"
    where = study.run_point(ROOT / "runs/sphere_packing.toml", [
        f"sphere_packing.lattice={lattice}", f"sphere_packing.porosity={phi}",
        f"sphere_packing.resolution={n}", *settings], out / name, log=out / f"{name}.log")
    result = where / "validation.json"
    v = json.loads(result.read_text())
    summary = json.loads((where / "summary.json").read_text())
    zh = sc_spheres_k_over_d2(phi) if lattice == "sc" else None
    return {"lattice": lattice, "porosity": phi, "resolution": n,
            "porosity_discretised": v["porosity_discretised"], "k_over_D2": v["k_over_D2"],
            "carman_kozeny": v["carman_kozeny_k_over_D2"], "zick_homsy": zh,
            "vs_zick_homsy": None if zh is None else v["k_over_D2"] / zh - 1.0,
            "reynolds": v["reynolds"], "mach": v["mach"], "time": v["time"],
            "stopped_by": summary.get("stopped_by"), "steps": summary.get("steps"),
            "wall_seconds": summary.get("wall_seconds")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--resolution", type=int, nargs="+", default=[30])
    ap.add_argument("--lattices", nargs="+", default=["sc", "bcc", "fcc"])
    ap.add_argument("--porosities", type=float, nargs="+", default=[0.3, 0.476, 0.6, 0.8])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "out/permeability_table")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a case setting for every point (repeatable)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    table = [(lat, phi, n) for n in args.resolution for lat in args.lattices
             for phi in args.porosities if porosity_range(lat)[0] < phi < 1.0]
    with study.points_pool(args.jobs) as pool:
        rows = list(pool.map(lambda p: run_point(*p, args.out, args.set), table))
    study.write_csv(rows, args.out / "permeability_table.csv")
    lines = ["| lattice | phi | L/dx | phi (particles) | k/D^2 SPH | Carman-Kozeny | "
             "Zick & Homsy | SPH / Z&H - 1 | Re | Ma |", "|" + "---|" * 10]
    for r in rows:
        zh = "–" if r["zick_homsy"] is None else f"{r['zick_homsy']:.5f}"
        rel = "–" if r["vs_zick_homsy"] is None else f"{100 * r['vs_zick_homsy']:+.1f} %"
        lines.append(f"| {r['lattice'].upper()} | {r['porosity']:g} | {r['resolution']} | "
                     f"{r['porosity_discretised']:.4f} | {r['k_over_D2']:.5f} | "
                     f"{r['carman_kozeny']:.5f} | {zh} | {rel} | {r['reynolds']:.2g} | "
                     f"{r['mach']:.2g} |")
    (args.out / "permeability_table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
