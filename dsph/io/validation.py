"""``OUT/validation.json`` and ``OUT/validation.png``: a case's comparison with its reference
(written by every case's finish(), through write_validation), and how the run ended (added by
the run layer, record_run_end), so that a result read later says whether it is final."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mpi4py import MPI

from dsph.io.jsonfile import write_json


def pyplot():
    """matplotlib.pyplot on the file-only Agg backend (imported on first use: runs that draw
    nothing do not pay for it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_validation(outdir: Path, comm: MPI.Comm, results: dict[str, Any],
                     plot: Callable[[Path], None] | None = None) -> dict[str, Any]:
    """Rank 0 writes results to outdir/validation.json (non-finite numbers as null) and, when
    given, calls plot(outdir/validation.png). Returns results (the case's summary)."""
    if comm.Get_rank() == 0:
        write_json(outdir / "validation.json", results)
        if plot is not None:
            plot(outdir / "validation.png")
    return results


def record_run_end(outdir: Path, comm: MPI.Comm, end: dict[str, Any]) -> None:
    """Add `end` (stopped_by, final, note) to outdir/validation.json, if the case wrote one."""
    path = outdir / "validation.json"
    if comm.Get_rank() != 0 or not path.exists():
        return
    results = json.loads(path.read_text())
    results.update(end)
    write_json(path, results)
