"""What the study tools share: one `dsph run` per point of a study, skipped when the point is
complete and continued from its newest checkpoint when it was interrupted; and the CSV table
of the results."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dsph.run import completed  # noqa: E402


def run_point(case: Path, sets: list[str], where: Path, log: Path | None = None) -> Path:
    """Run `case` with the --set items into `where` unless it completed there; its output goes
    to `log` (default where/tool.log)."""
    if completed(where):
        return where
    cmd = [str(ROOT / ".venv/bin/dsph"), "run", str(case), "--out", str(where)]
    for item in sets:
        cmd += ["--set", item]
    if list((where / "checkpoints").glob("ckpt_*.h5")):
        cmd += ["--restart", str(where / "checkpoints")]
    where.mkdir(parents=True, exist_ok=True)
    with open(log or where / "tool.log", "a") as out:
        subprocess.run(cmd, check=True, stdout=out, stderr=subprocess.STDOUT,
                       env={**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"})
    return where


def write_csv(rows: list[dict], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
