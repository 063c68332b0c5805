"""The per-snapshot files of the cluster analysis (`dsph/analysis/clusters.py`): the table of
the reservoir-disconnected wetting clusters as CSV (one row per cluster, header always
written) and the whole analysis as strict JSON (totals, Euler characteristics, rows). Written
by one rank; the analysis gives every rank the same table."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from dsph.analysis.clusters import ClusterAnalysis, ClusterTable
from dsph.io.jsonfile import write_json


def write_cluster_csv(path: Path, table: ClusterTable, fluid_volume: float) -> None:
    """The table as CSV, through a temporary file renamed over path."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=ClusterTable.columns(table.dim))
        writer.writeheader()
        writer.writerows(table.rows(fluid_volume))
    tmp.replace(path)


def write_cluster_json(path: Path, analysis: ClusterAnalysis, fluid_volume: float,
                       phase_names: dict[int, str], **meta: Any) -> None:
    """meta (e.g. time, step), the totals, the Euler characteristic of each named phase and
    the rows, as strict JSON (NaN as null)."""
    write_json(path, {**meta, "fluid_volume": fluid_volume, "totals": analysis.totals,
                      "euler": {phase_names.get(p, str(p)): chi
                                for p, chi in analysis.euler.items()},
                      "clusters": analysis.table.rows(fluid_volume)})
