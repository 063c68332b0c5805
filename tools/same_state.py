"""Are two runs in the same state, bit for bit?

Compares the newest checkpoint of each output directory: the particles matched by id, every bit
of position and velocity (and, with --all-fields, of every particle array). Exit 0 if equal,
1 with the largest differences if not. Used to prove that a refactoring changed no result:

    dsph run runs/poiseuille.toml --max-steps 200 --out /root/before/poiseuille_1
    ... the same with the changed code into /root/after/poiseuille_1 ...
    python tools/same_state.py /root/before/poiseuille_1 /root/after/poiseuille_1
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import h5py
import numpy as np


def newest_checkpoint(outdir: Path) -> Path:
    found = sorted((outdir / "checkpoints").glob("ckpt_*.h5"))
    if not found:
        raise SystemExit(f"same_state: no checkpoint in {outdir / 'checkpoints'}")
    return found[-1]


def particle_arrays(path: Path) -> tuple[int, dict[str, np.ndarray]]:
    """The step and every particle array of a checkpoint, rows sorted by particle id."""
    with h5py.File(path, "r") as f:
        step = int(f.attrs["step"])
        rows = {name: f["particles"][name][...] for name in f["particles"]}
    order = np.argsort(rows["id"], kind="stable")
    return step, {name: values[order] for name, values in rows.items()}


def compare(a: Path, b: Path, fields: list[str] | None) -> list[str]:
    """Differences between the newest checkpoints of a and b, in words (empty: identical)."""
    step_a, rows_a = particle_arrays(newest_checkpoint(a))
    step_b, rows_b = particle_arrays(newest_checkpoint(b))
    if step_a != step_b:
        return [f"steps differ: {step_a} against {step_b}"]
    if not np.array_equal(rows_a["id"], rows_b["id"]):
        return ["the particle ids differ"]
    names = fields or sorted(set(rows_a) & set(rows_b))
    problems = []
    for name in names:
        x, y = rows_a[name], rows_b[name]
        if x.shape != y.shape:
            problems.append(f"{name}: shapes {x.shape} and {y.shape}")
        elif x.tobytes() != y.tobytes():
            differ = np.count_nonzero(np.any((x != y).reshape(len(x), -1), axis=1))
            worst = float(np.max(np.abs(x.astype(float) - y.astype(float))))
            problems.append(f"{name}: {differ} of {len(x)} particles differ, by up to {worst:.3g}")
    return problems


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("a", type=Path, help="output directory of one run")
    p.add_argument("b", type=Path, help="output directory of the other")
    p.add_argument("--all-fields", action="store_true",
                   help="every particle array, not only position and velocity")
    args = p.parse_args(argv)
    problems = compare(args.a, args.b, None if args.all_fields else ["x", "u"])
    if problems:
        print(f"{args.a} and {args.b} differ:\n  " + "\n  ".join(problems))
        return 1
    print(f"{args.a} and {args.b}: identical")
    return 0


if __name__ == "__main__":
    sys.exit(main())
