"""Drivers take a run as done only when it ended at steady state or t_end; a run stopped by
a signal is continued from its checkpoint instead (dsph.run.completed)."""

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from dsph.run import completed
from tests.test_porous_flow import square_array

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from reynolds_sweep import last_window  # noqa: E402


@pytest.mark.parametrize("stopped_by, done", [("steady", True), ("end", True),
                                               ("signal SIGTERM", False)])
def test_a_run_is_completed_only_when_it_ended_normally(tmp_path, stopped_by, done):
    (tmp_path / "validation.json").write_text("{}")
    (tmp_path / "summary.json").write_text(json.dumps({"stopped_by": stopped_by}))
    assert completed(tmp_path) is done


def test_a_run_without_results_is_not_completed(tmp_path):
    assert completed(tmp_path) is False
    (tmp_path / "summary.json").write_text(json.dumps({"stopped_by": "steady"}))
    assert completed(tmp_path) is False  # validation.json missing


def test_sweep_reports_means_over_the_last_window(tmp_path):
    cfg = square_array(0.4, 40)  # [steady] window = 0.05 s
    (tmp_path / "case.toml").write_text(cfg.to_toml())
    keys = ("time", "q_1", "permeability", "drag_form", "drag_skin", "drag_total",
            "tortuosity_bound", "mach", "max_density_error")
    t = np.arange(0.0, 0.2001, 0.01)
    k = 1e-9 * (1.0 + 0.1 * np.cos(40 * t))  # fluctuating about 1e-9
    with open(tmp_path / "diagnostics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for ti, ki in zip(t, k, strict=True):
            w.writerow([ti, 2 * ki, ki, 1.0, 2.0, 3.0, 1.1, 1e-3, 0.01])
    m = last_window(tmp_path)
    tail = k[t >= 0.2 - 0.05 - 1e-12]
    assert m["rows"] == tail.size == 6
    assert m["permeability"] == pytest.approx(tail.mean(), rel=1e-12)
    assert m["q_1"] == pytest.approx(2 * tail.mean(), rel=1e-12)
    assert m["k_spread"] == pytest.approx((tail.max() - tail.min()) / tail.mean(), rel=1e-12)
