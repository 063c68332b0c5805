"""What the study tools (tools/*.py) share: one `dsph run` per point of a study, skipped when
the point holds a final result, continued from its own newest checkpoint when it was stopped
before (signal, --max-steps, failure), started afresh otherwise; and the CSV table of the
results."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

from dsph.io.checkpoint import list_checkpoints
from dsph.run import completed

CHECKPOINTS = "checkpoints"


class NotFinal(RuntimeError):
    """A point's run ended without a final result (stopped by a signal or --max-steps)."""


def dsph_command(ranks: int = 1) -> list[str]:
    """`dsph` of the installed package, under mpiexec for more than one rank."""
    base = [sys.executable, "-m", "dsph.cli"]
    return base if ranks == 1 else ["mpiexec", "-n", str(ranks), *base]


def point_command(case: Path, sets: list[str], where: Path, ranks: int = 1,
                  start: tuple[Path, float] | None = None) -> list[str]:
    """The command line that runs (or continues) one point in `where`. `start`: another
    point's output directory and a velocity factor, to start from its particles (used only
    while the point has no checkpoint of its own)."""
    cmd = dsph_command(ranks) + ["run", str(case), "--out", str(where)]
    for item in sets:
        cmd += ["--set", item]
    if list_checkpoints(where / CHECKPOINTS):
        cmd += ["--restart", str(where / CHECKPOINTS)]
    else:
        cmd += ["--overwrite"]  # what an attempt that never checkpointed left goes
        if start is not None:
            cmd += ["--initial-state", str(start[0] / CHECKPOINTS),
                    "--velocity-scale", repr(start[1])]
    return cmd


def run_point(case: Path, sets: list[str], where: Path, log: Path | None = None,
              ranks: int = 1, start: tuple[Path, float] | None = None,
              header: str | None = None) -> Path:
    """Run `case` with the --set items into `where` unless it holds a final result there;
    the output goes to `log` (default where/point.log), after `header` if given. Raises
    subprocess.CalledProcessError when the run fails and NotFinal when it stopped before its
    end (a truncated point is never a result)."""
    where = Path(where)
    if completed(where):
        return where
    cmd = point_command(case, sets, where, ranks, start)
    where.mkdir(parents=True, exist_ok=True)
    with open(log or where / "point.log", "a") as out:
        if header:
            print(f"{header} ({' '.join(cmd)})", file=out, flush=True)
        subprocess.run(cmd, check=True, stdout=out, stderr=subprocess.STDOUT,
                       env={**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"})
    if not completed(where):
        raise NotFinal(f"{where}: the run stopped before its end ({_stopped_by(where)}); run "
                       f"the tool again to continue it from its checkpoint")
    return where


def _stopped_by(where: Path) -> str:
    import json

    try:
        return json.loads((where / "summary.json").read_text()).get("stopped_by", "?")
    except (OSError, ValueError):
        return "no summary.json"


@contextmanager
def points_pool(jobs: int) -> Iterator[ThreadPoolExecutor]:
    """Threads that run points `jobs` at a time; a point that failed or stopped before its
    end ends the tool with one line naming it (exit status 1)."""
    try:
        with ThreadPoolExecutor(jobs) as pool:
            yield pool
    except subprocess.CalledProcessError as err:
        where = err.cmd[err.cmd.index("--out") + 1] if "--out" in err.cmd else "?"
        raise SystemExit(f"a point failed (exit status {err.returncode}): see the log in "
                         f"{where}") from None
    except NotFinal as err:
        raise SystemExit(str(err)) from None


def write_csv(rows: list[dict], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
