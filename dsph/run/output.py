"""Output cadence: snapshots (with the XDMF index) and rows of diagnostics.csv at their
intervals of simulated time, and the snapshot of a failed step."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dsph.analysis import measures, two_phase
from dsph.analysis.steady import SteadyState
from dsph.cases import Case
from dsph.config import Config
from dsph.io.diagnostics import DiagnosticsFile
from dsph.io.snapshots import write_snapshot, write_xdmf
from dsph.particles import FLUID, WALL
from dsph.solver import Simulation


def code_meanings(n_fluid_phases: int) -> dict[str, Any]:
    """Snapshot attributes saying what the integer codes of `kind` and `phase` mean: phases
    0 .. n-1 are the fluids (w, then n), phase n is the solid (the wall ghosts)."""
    fluids = ["w (wetting, or the only fluid)", "n (non-wetting)"][:n_fluid_phases]
    phases = [f"{k} = {name}" for k, name in enumerate(fluids)]
    return {"kind_codes": f"{FLUID} = fluid, {WALL} = wall (solid ghost particle)",
            "phase_codes": ", ".join(phases + [f"{n_fluid_phases} = solid"]),
            "solid_phase": n_fluid_phases, "fluid_phases": n_fluid_phases}


class Output:
    """Snapshots, XDMF index and diagnostics at their cadence."""

    def __init__(self, outdir: Path, sim: Simulation, case: Case, cfg: Config) -> None:
        self.outdir = outdir
        self.sim = sim
        self.case = case
        o = cfg["output"]
        t_end = cfg["time"]["t_end"]
        self.snap_every = o["snapshot_interval"]
        self.diag_every = o["diagnostics_interval"] or t_end / 200.0
        self.next_snap = 0.0
        self.next_diag = 0.0
        self.last_cadence_row = 0  # step of the newest row written at its interval
        self.snapshots: list[tuple[float, str, int, int]] = []
        self.diag = DiagnosticsFile(outdir / "diagnostics.csv", sim.rank)
        self.kernel = cfg["sph"]["kernel"]
        self.tension_wn = cfg["tension"]["wn"]
        st = cfg["steady"]
        self.steady = None if st["window"] is None else SteadyState(st["tolerance"], st["window"])

    def state(self) -> dict[str, Any]:
        return {"next_snap": self.next_snap, "next_diag": self.next_diag,
                "snapshots": self.snapshots, "last_cadence_row": self.last_cadence_row,
                "steady": None if self.steady is None else self.steady.state()}

    def restore(self, state: dict[str, Any]) -> None:
        """Continue the cadence of an interrupted run; its rows after the checkpoint go."""
        self.next_snap = state["next_snap"]
        self.next_diag = state["next_diag"]
        self.snapshots = [tuple(e) for e in state["snapshots"]]
        if self.steady is not None and state.get("steady"):
            self.steady.restore(state["steady"])
        # a row forced by the end of the interrupted run (--max-steps) is not one of the
        # series an uninterrupted run writes: it goes too
        self.last_cadence_row = state.get("last_cadence_row", self.sim.step)
        self.diag.resume(self.last_cadence_row)

    def due(self, final: bool = False) -> None:
        t = self.sim.time
        eps = 1e-9 * self.sim.num.dt
        on_cadence = t >= self.next_diag - eps
        if final or on_cadence:
            row: dict[str, Any] = measures.diagnostics(self.sim)
            if self.steady is not None:
                row["energy_change"] = self.steady.update(t, row["kinetic_energy"])
            if self.sim.num.n_phases > 2:
                sums = measures.phase_sums(self.sim, self.tension_wn,
                                           self.case.viscous_region)
                row.update(two_phase.measures(self.sim.comm, sums,
                                              self.case.sample_volume(self.sim),
                                              self.sim.num.dim))
                row.update(self.case.two_phase_diagnostics(self.sim, sums))
            row.update(self.case.diagnostics(self.sim))
            self.diag.write(row)
            if on_cadence:
                self.last_cadence_row = self.sim.step
            while self.next_diag <= t + eps:
                self.next_diag += self.diag_every
        snap_due = self.snap_every is not None and t >= self.next_snap - eps
        if final or self.sim.step == 0 or snap_due:
            self.snapshot()
            if self.snap_every is not None:
                while self.next_snap <= t + eps:
                    self.next_snap += self.snap_every

    def snapshot(self) -> None:
        sim = self.sim
        if self.snapshots and self.snapshots[-1][1].endswith(f"{sim.step:08d}.h5"):
            return
        f = sim.state_fields()
        rel = f"snapshots/snap_{sim.step:08d}.h5"
        self._write(rel, f.pressure, f.number_density)
        n = sim.global_count()
        self.snapshots.append((sim.time, rel, n, sim.num.dim))
        if sim.rank == 0:
            write_xdmf(self.outdir / "snapshots.xdmf", self.snapshots)
        self.case.on_snapshot(sim, self.outdir)

    def failure_snapshot(self) -> Path:
        """The state the run stopped in, fields of the failing evaluation where they exist
        (collective; no force evaluation, which may be what failed)."""
        sim = self.sim
        n = sim.particles.n
        last = sim.last_evaluation
        ok = last is not None and last.pressure.shape[0] == n
        rel = f"snapshots/failure_{sim.step + 1:08d}.h5"
        self._write(rel, last.pressure if ok else np.full(n, np.nan),
                    last.number_density if ok else np.full(n, np.nan))
        return self.outdir / rel

    def _write(self, rel: str, pressure: np.ndarray, number_density: np.ndarray) -> None:
        sim = self.sim
        P = sim.particles
        attrs = {"time": sim.time, "step": sim.step, "dim": sim.num.dim, "dx": sim.num.dx,
                 "h": sim.num.h, "kernel": self.kernel, **code_meanings(sim.num.n_phases - 1)}
        position = P.x.copy()
        sim.domain.wrap(position)  # the time loop wraps lazily, at list rebuilds
        cols = {"id": P.id, "position": position, "velocity": P.u, "pressure": pressure,
                "density": P.m * number_density, "kind": P.kind.astype(np.int8),
                "phase": P.phase.astype(np.int8)}
        write_snapshot(self.outdir / rel, sim.comm, attrs, cols)
