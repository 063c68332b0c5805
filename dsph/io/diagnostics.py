"""``OUT/diagnostics.csv``: one row per output interval, written by rank 0."""

from __future__ import annotations

from pathlib import Path


class DiagnosticsFile:
    def __init__(self, path: Path, rank: int) -> None:
        self.path = path
        self.rank = rank
        self.columns: list[str] | None = None

    def write(self, row: dict[str, float]) -> None:
        if self.rank != 0:
            return
        if self.columns is None:
            self.columns = list(row)
            self.path.write_text(",".join(self.columns) + "\n")
        with self.path.open("a") as f:
            f.write(",".join(_fmt(row.get(c, float("nan"))) for c in self.columns) + "\n")


def _fmt(v) -> str:
    if isinstance(v, int):
        return str(v)
    return repr(float(v))
