"""Checkpointing: when to write a checkpoint (every N steps, every M wall-clock minutes, on
SIGTERM, SIGUSR1 or Ctrl-C, at the end) and writing it with the run's state and run id."""

from __future__ import annotations

import logging
import os
import signal
import time as wallclock
from pathlib import Path
from typing import Any

import numpy as np
from mpi4py import MPI

from dsph import __version__
from dsph.cases import Case
from dsph.config import Config
from dsph.io.checkpoint import write_checkpoint
from dsph.run.output import Output
from dsph.solver import Simulation

log = logging.getLogger("dsph")

ABORT_STATUS = 130  # a second Ctrl-C: the shell's status for a process ended by SIGINT


class Checkpointing:
    """Checkpoint cadence and stop signals. The first SIGINT/SIGTERM/SIGUSR1 asks the run to
    stop after the current step with a final checkpoint; a second SIGINT ends the process at
    once (nothing more is written)."""

    SIGNALS = (signal.SIGTERM, signal.SIGUSR1, signal.SIGINT)

    def __init__(self, outdir: Path, cfg: Config, comm: MPI.Comm, run_id: str) -> None:
        c = cfg["checkpoint"]
        self.directory = outdir / c["directory"]
        self.every_steps = c["interval_steps"]
        self.every_seconds = 60.0 * c["interval_minutes"]
        self.keep = c["keep"]
        self.case_toml = cfg.to_toml()
        self.run_id = run_id
        self.comm = comm
        self.rank = comm.Get_rank()  # read here: no MPI calls in a signal handler
        self.last_write = wallclock.perf_counter()
        self.signal_name: str | None = None  # the first signal that arrived here
        self._signum = 0
        self.written: list[Path] = []
        self._previous = {}
        for sig in self.SIGNALS:
            self._previous[sig] = signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame: Any) -> None:
        name = signal.Signals(signum).name
        if signum == signal.SIGINT and self.signal_name == "SIGINT":
            if self.rank == 0:
                _say("dsph: second Ctrl-C: aborting now, without a checkpoint\n")
            os._exit(ABORT_STATUS)
        if self.signal_name is None:
            self.signal_name = name
            self._signum = signum
            if signum == signal.SIGINT and self.rank == 0:  # mpiexec sends it to every rank
                _say("dsph: Ctrl-C: stopping after this step and writing a checkpoint "
                     "(Ctrl-C again to abort at once)\n")

    def restore_signals(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def local_flags(self) -> np.ndarray:
        """(the number of a signal that arrived here or 0, the wall-clock interval is up here):
        reduced (maximum) over ranks with the step's own checks, so every rank decides the
        same, and knows the signal, whichever received it, at no collective of its own."""
        wall_due = wallclock.perf_counter() - self.last_write >= self.every_seconds
        return np.array([self._signum, wall_due], dtype=np.float64)

    def decide(self, step: int, flags: np.ndarray) -> tuple[bool, str | None]:
        """(checkpoint now, the name of the signal to stop for or None) from the flags reduced
        over ranks."""
        by_steps = self.every_steps is not None and step % self.every_steps == 0
        stop = signal.Signals(int(flags[0])).name if flags[0] else None
        return bool(flags[0] or flags[1] or by_steps), stop

    def write(self, sim: Simulation, out: Output, case: Case) -> Path:
        state = {"lists": sim.list_state(), "integrator": sim.integrator_state(),
                 "output": out.state(), "case": case.state()}
        attrs = {"step": sim.step, "time": sim.time, "dt": sim.num.dt,
                 "case_toml": self.case_toml, "dsph_version": __version__,
                 "run_id": self.run_id}
        path = write_checkpoint(self.directory, self.comm, sim.step, attrs, state,
                                sim.slabs.bounds, dict(sim.particles.arrays), self.keep)
        self.last_write = wallclock.perf_counter()
        self.written.append(path)
        log.debug("step %d: checkpoint %s", sim.step, path)
        return path


def _say(text: str) -> None:
    """Write to stderr from a signal handler (no logging or buffered I/O there)."""
    try:
        os.write(2, text.encode())
    except OSError:
        pass
