"""Global reductions. A time step needs exactly one (`max_over_ranks` of the step's summary,
see `dsph.step_summary`): on a shared or oversubscribed machine every collective makes each
rank wait for the slowest, so the checks, the Verlet-list decision and the time loop's
checkpoint flags all travel in one small vector."""

from __future__ import annotations

import numpy as np
from mpi4py import MPI


def max_over_ranks(comm: MPI.Comm, values: np.ndarray) -> np.ndarray:
    """Element-wise maximum over ranks of a float64 vector, one Allreduce."""
    out = np.array(values, dtype=np.float64)
    if comm.Get_size() > 1:
        comm.Allreduce(MPI.IN_PLACE, out, op=MPI.MAX)
    return out


def sum_over_ranks(comm: MPI.Comm, value: float) -> float:
    return float(comm.allreduce(float(value), op=MPI.SUM))


def sums_over_ranks(comm: MPI.Comm, values: np.ndarray) -> np.ndarray:
    """Element-wise sum over ranks of a float64 vector, one Allreduce."""
    out = np.array(values, dtype=np.float64)
    if comm.Get_size() > 1:
        comm.Allreduce(MPI.IN_PLACE, out, op=MPI.SUM)
    return out


def values_by_rank(comm: MPI.Comm, value: float) -> np.ndarray:
    """One number from every rank, in rank order."""
    return np.array(comm.allgather(float(value)))


def first_report(comm: MPI.Comm, report: str | None) -> str | None:
    """The lowest rank's report (for error messages, on the rare path only)."""
    return next((r for r in comm.allgather(report) if r), None)
