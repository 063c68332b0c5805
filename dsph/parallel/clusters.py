"""The communication of the distributed cluster analysis (`dsph/analysis/distributed_clusters.py`):
halo copies of the owned particles for one analysis, and the small tables it moves between
ranks (per-cluster rows to the rank that owns a cluster, rows every rank needs). Rows of int64
and float64, nothing of physics.

The halo copies are the run's mechanism (`exchange.plan_halo`): every owned particle goes to
every (rank, periodic image) whose slab window, widened by `width`, holds the image, so a copy
carries the integer image shift s (position = owner's position + s L) that the analysis needs
to unwrap clusters across periodic faces and slab faces alike.
"""

from __future__ import annotations

import numpy as np
from mpi4py import MPI

from dsph.domain import Domain
from dsph.parallel import exchange
from dsph.parallel.decomposition import Slabs
from dsph.parallel.reductions import max_over_ranks


def image_shifts(codes: np.ndarray, dim: int) -> np.ndarray:
    """Integer image shifts (rows, dim) in {-1, 0, 1} from `exchange.image_code` codes."""
    codes = np.asarray(codes, dtype=np.int64)
    return np.stack([(codes // 3**a) % 3 - 1 for a in range(dim)], axis=1) if len(codes) \
        else np.zeros((0, dim), dtype=np.int64)


def owned_excess(comm: MPI.Comm, x: np.ndarray, slabs: Slabs, domain: Domain) -> float:
    """The furthest any rank's owned particle lies outside its slab (along the slab axis) or
    outside the box (along periodic axes): migration and wrapping are lazy, so a halo must be
    this much wider to reach every particle's neighbours."""
    lo, hi = slabs.slab(comm.Get_rank())
    worst = 0.0
    if len(x):
        c = x[:, slabs.axis]
        worst = float(max(lo - c.min(), c.max() - hi, 0.0))
        for a in np.flatnonzero(domain.periodic):
            worst = max(worst, float(domain.lo[a] - x[:, a].min()),
                        float(x[:, a].max() - domain.hi[a]))
    return float(max_over_ranks(comm, np.array([worst]))[0])


class HaloCopies:
    """Copies of the owned particles within `width` of each rank's slab (periodic images
    included): their positions and integer image shifts, and any owned column on request."""

    def __init__(self, comm: MPI.Comm, x: np.ndarray, slabs: Slabs, domain: Domain,
                 width: float) -> None:
        self.comm = comm
        self.plan = exchange.plan_halo(comm, x, slabs, domain, width)
        self.positions = self._send_rows(x[self.plan.index] + self.plan.shift)
        self.images = image_shifts(self._send_rows(self.plan.code), domain.dim)

    def __len__(self) -> int:
        return len(self.positions)

    def send(self, owned: np.ndarray) -> np.ndarray:
        """The values of an owned column (int64 or float64, one row per owned particle) at
        the copies, in the copies' order."""
        return self._send_rows(owned[self.plan.index])

    def _send_rows(self, rows: np.ndarray) -> np.ndarray:
        return exchange.alltoallv(self.comm, rows, self.plan.send_rows, self.plan.recv_rows)


def rank_offsets(comm: MPI.Comm, count: int) -> np.ndarray:
    """Start of each rank's block in a numbering of count items per rank, and the total
    (nranks + 1 values)."""
    counts = np.array(comm.allgather(int(count)), dtype=np.int64)
    return np.concatenate([[0], np.cumsum(counts)])


def allgather_rows(comm: MPI.Comm, ints: np.ndarray, floats: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray | None]:
    """Every rank's rows, concatenated in rank order, on every rank."""
    got_ints = _allgatherv(comm, np.ascontiguousarray(ints, dtype=np.int64))
    got_floats = None if floats is None else _allgatherv(
        comm, np.ascontiguousarray(floats, dtype=np.float64))
    return got_ints, got_floats


def _allgatherv(comm: MPI.Comm, rows: np.ndarray) -> np.ndarray:
    if comm.Get_size() == 1:
        return rows.copy()
    width = int(np.prod(rows.shape[1:]))
    counts = np.array(comm.allgather(rows.size), dtype=np.int64)
    out = np.empty((int(counts.sum()) // max(width, 1),) + rows.shape[1:], dtype=rows.dtype)
    displ = np.concatenate([[0], np.cumsum(counts)[:-1]])
    mpitype = exchange.MPI_TYPES[rows.dtype]
    comm.Allgatherv([rows, mpitype], [out, (counts, displ), mpitype])
    return out


def rows_to_owners(comm: MPI.Comm, owner: np.ndarray, ints: np.ndarray, floats: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Send each row (ints and floats alike) to the rank `owner` names; returns the rows
    received, in source-rank order (a rank's rows to itself included)."""
    order = np.argsort(owner, kind="stable")
    send_rows = np.bincount(owner, minlength=comm.Get_size()).astype(np.int64)
    recv_rows = exchange.exchange_counts(comm, send_rows)
    got_ints = exchange.alltoallv(comm, np.ascontiguousarray(ints[order], dtype=np.int64),
                                  send_rows, recv_rows)
    got_floats = exchange.alltoallv(comm, np.ascontiguousarray(floats[order],
                                                               dtype=np.float64),
                                    send_rows, recv_rows)
    return got_ints, got_floats
