"""Full permeability tensor of a porous-flow case: one steady run per driving direction
(body force along e_1, e_2[, e_3] with the magnitude of the case file's), then
k_ij = mu q_i / (rho g) (4.4), its symmetric part, asymmetry and principal values
(dsph.analysis.permeability).

    .venv/bin/python tools/permeability_tensor.py CASE.toml [--out DIR] [--set key=value ...]
        [--mpi N]

Each direction runs in OUT/drive_<axis> and is not run again once it holds a final result.
Writes OUT/permeability_tensor.json. The case should stop at steady state ([steady] window).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from dsph import study
from dsph.analysis.permeability import tensor_from_columns
from dsph.cases import make_case
from dsph.config import load
from dsph.io.jsonfile import write_json

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("case", type=Path)
    ap.add_argument("--out", type=Path, default=ROOT / "out/permeability_tensor")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--mpi", type=int, default=1)
    args = ap.parse_args(argv)
    case = make_case(load(args.case, overrides=args.set))
    if case.cfg["steady"]["window"] is None:
        print(f"{args.case}: set [steady] window so each direction stops at steady state",
              file=sys.stderr)
        return 2
    columns = []
    for axis in range(case.dim):
        where = args.out / f"drive_{'xyz'[axis]}"
        acc = [0.0] * case.dim
        acc[axis] = case.g
        study.run_point(args.case, [*args.set, f"body_force.acceleration={acc!r}"], where,
                        log=where / "run.log", ranks=args.mpi)
        v = json.loads((where / "validation.json").read_text())
        # column j: the permeability along the drive and the transverse k_ij of that run
        columns.append([v["permeability"] if a == axis else v[f"k_{'xyz'[a]}{'xyz'[axis]}"]
                        for a in range(case.dim)])
    t = tensor_from_columns(columns)
    report = {"k": t.k.tolist(), "symmetric": t.symmetric.tolist(),
              "asymmetry": t.asymmetry, "principal": t.principal.tolist(),
              "length_scale": case.geometry.length_scale,
              "k_over_D2": (t.k / case.geometry.length_scale**2).tolist()}
    write_json(args.out / "permeability_tensor.json", report)
    np.set_printoptions(precision=5)
    print(f"k [m^2] =\n{t.k}\nasymmetry {t.asymmetry:.2e}, principal values {t.principal}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
