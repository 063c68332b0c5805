"""``OUT/diagnostics.csv``: one row per output interval, written by rank 0, and its one
reader (columns, tail means) for the cases, the tools and ``dsph plot``."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np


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

    def resume(self, step: int) -> None:
        """After a restart from `step`: keep the rows up to that step, drop the ones the
        interrupted run wrote after it (they are about to be computed again)."""
        if self.rank != 0 or not self.path.exists():
            return
        lines = self.path.read_text().splitlines()
        if not lines:
            return
        self.columns = lines[0].split(",")
        kept = [lines[0]] + [ln for ln in lines[1:] if ln and int(ln.split(",")[0]) <= step]
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text("\n".join(kept) + "\n")
        tmp.replace(self.path)  # a failed rewrite leaves the old rows whole


def _fmt(v) -> str:
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


@dataclass
class Diagnostics:
    """The columns of a diagnostics.csv as float arrays, in file order."""

    columns: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.columns["time"]) if "time" in self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    @property
    def names(self) -> list[str]:
        return list(self.columns)

    def rows(self) -> list[dict[str, float]]:
        """One dict per row (for code that wants rows)."""
        return [dict(zip(self.columns, values, strict=True))
                for values in zip(*self.columns.values(), strict=True)]

    def tail(self, start_time: float) -> Diagnostics:
        """The rows at time >= start_time."""
        keep = self.columns["time"] >= start_time
        return Diagnostics({k: v[keep] for k, v in self.columns.items()})

    def last_fraction(self, fraction: float) -> Diagnostics:
        """The rows of the last `fraction` of the run's time, counted from t = 0."""
        if not len(self):
            return self
        return self.tail((1.0 - fraction) * self.columns["time"][-1])

    def last_window(self, window: float) -> Diagnostics:
        """The rows of the last `window` seconds, the row at the window's start included."""
        if not len(self):
            return self
        return self.tail(self.columns["time"][-1] - window * (1 + 1e-9))

    def means(self, keys: tuple[str, ...] | list[str]) -> dict[str, float]:
        return {k: float(np.mean(self.columns[k])) if len(self) else math.nan for k in keys}

    def late_means(self, keys: tuple[str, ...] | list[str], fraction: float = 0.25
                   ) -> dict[str, float]:
        """<key>_late_mean and <key>_late_std over the last `fraction` of the run's time."""
        late = self.last_fraction(fraction)
        if not len(late):
            return {}
        out: dict[str, float] = {}
        for k in keys:
            out[f"{k}_late_mean"] = float(np.mean(late[k]))
            out[f"{k}_late_std"] = float(np.std(late[k]))
        return out


def read_diagnostics(path: Path) -> Diagnostics:
    """diagnostics.csv (or the directory holding it) as columns of floats; a missing file or
    one without rows gives empty columns. Empty cells (a column the run did not write at that
    row) read as NaN."""
    path = Path(path)
    if path.is_dir():
        path = path / "diagnostics.csv"
    if not path.exists():
        return Diagnostics({})
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return Diagnostics({})
        values = [[float(v) if v != "" else math.nan for v in row] for row in reader if row]
    data = np.array(values, dtype=float).reshape(len(values), len(header))
    return Diagnostics({name: data[:, k].copy() for k, name in enumerate(header)})
