"""JSON outputs (run.json, summary.json, validation.json) as strict JSON: a value that is not
a finite number (NaN, +-inf) is written as null, since bare NaN is not JSON and breaks other
readers; files are replaced atomically so a failed write leaves the previous one whole."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def finite_or_null(value: Any) -> Any:
    """A copy of value with non-finite floats as None and NumPy scalars/arrays as Python."""
    if isinstance(value, dict):
        return {str(k): finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_null(v) for v in value]
    if isinstance(value, np.ndarray):
        return finite_or_null(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any) -> str:
    return json.dumps(finite_or_null(value), indent=2, allow_nan=False) + "\n"


def write_json(path: Path, value: Any) -> None:
    """Write value as strict JSON to path, through a temporary file renamed over it."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(dumps(value))
    tmp.replace(path)
