"""The halo transfer of one neighbour-list build (the idea of mpi4py-fft's `Transfer`): planned
once, then every refresh moves values only.

A plan (`exchange.plan_halo`) says which owned rows go to which rank with which periodic shift.
Once the caller has sorted owned and halo rows into one order (the cell order of the neighbour
lists), `place` tells the transfer where the sent rows and the received halo rows sit in it;
`refresh(*columns)` then sends the planned rows of those columns and writes what arrives into
their halo rows, one Alltoallv for all the columns. The counts, displacements and buffers are the
transfer's own and are reused by every refresh until the next rebuild. This is the one place
where a point-to-point exchange with the neighbouring ranks could replace the Alltoallv.
"""

from __future__ import annotations

import numba
import numpy as np
from mpi4py import MPI

from dsph.domain import Domain
from dsph.parallel import exchange
from dsph.parallel.decomposition import Slabs


class HaloTransfer:
    """Halo rows of one rank between two neighbour-list builds."""

    def __init__(self, comm: MPI.Comm, plan: exchange.HaloPlan) -> None:
        self.comm = comm
        self.index = plan.index  # owned row (storage order) of each sent row
        self.shift = plan.shift  # (sent rows, dim): periodic shift added to sent positions
        self.codes = plan.code  # periodic image code of each sent row
        self.send_rows = plan.send_rows  # rows per target rank
        self.recv_rows = plan.recv_rows  # rows per source rank
        self.n_halo = int(plan.recv_rows.sum())
        self.send_pos: np.ndarray | None = None  # sent rows in the caller's order
        self.recv_pos: np.ndarray | None = None  # halo rows in the caller's order
        self._layouts: dict[int, tuple[tuple, tuple]] = {}
        self._buffer_pairs: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    @classmethod
    def plan(cls, comm: MPI.Comm, x: np.ndarray, slabs: Slabs, domain: Domain,
             width: float) -> HaloTransfer:
        """The transfer to every rank (and periodic image) whose window, widened by `width`,
        holds an owned position of x; see exchange.plan_halo."""
        return cls(comm, exchange.plan_halo(comm, x, slabs, domain, width))

    def send_owned(self, block: np.ndarray) -> np.ndarray:
        """Rows of `block` (one per sent row, in plan order: e.g. owned[index]) to their
        targets; returns the rows received, in arrival order (the halo rows)."""
        block = np.ascontiguousarray(block)
        if self.comm.Get_size() == 1:
            return block  # a rank's rows to itself (periodic images) are what it receives
        recv = np.empty((self.n_halo,) + block.shape[1:], dtype=block.dtype)
        self._alltoallv(block, recv)
        return recv

    def place(self, send_pos: np.ndarray, recv_pos: np.ndarray) -> None:
        """Where the sent rows (in plan order) and the received halo rows (in arrival order)
        sit in the arrays that `refresh` will be given."""
        self.send_pos = send_pos
        self.recv_pos = recv_pos

    def refresh(self, *columns: np.ndarray) -> None:
        """Send the planned rows of each float64 column and write the values received into
        its halo rows, in place; one Alltoallv for all of them."""
        self._refresh(None, columns)

    def refresh_positions(self, positions: np.ndarray, *columns: np.ndarray) -> None:
        """refresh of positions and columns, each sent position with its periodic shift added,
        so that a halo row holds the position of the image."""
        self._refresh(positions, columns)

    def _refresh(self, positions: np.ndarray | None, columns: tuple[np.ndarray, ...]) -> None:
        sp, rp = self.send_pos, self.recv_pos
        blocks = ([] if positions is None else [positions]) + list(columns)
        if self.comm.Get_size() == 1:
            # a rank's rows to itself (periodic images) are what it receives: copied in place
            for k, c in enumerate(blocks):
                if k == 0 and positions is not None:
                    _copy_shifted_rows(c, sp, self.shift, rp)
                elif c.ndim == 1:
                    _copy_values(c, sp, rp)
                else:
                    _copy_rows(c, sp, rp)
            return
        widths = [1 if c.ndim == 1 else c.shape[1] for c in blocks]
        send, recv = self._buffers(sum(widths))
        col = 0
        for k, (c, w) in enumerate(zip(blocks, widths, strict=True)):
            if k == 0 and positions is not None:
                _pack_shifted_rows(c, sp, self.shift, send, col)
            elif c.ndim == 1:
                _pack_values(c, sp, send, col)
            else:
                _pack_rows(c, sp, send, col)
            col += w
        self._alltoallv(send, recv)
        col = 0
        for c, w in zip(blocks, widths, strict=True):
            if c.ndim == 1:
                _unpack_values(c, rp, recv, col)
            else:
                _unpack_rows(c, rp, recv, col)
            col += w

    def _buffers(self, width: int) -> tuple[np.ndarray, np.ndarray]:
        """Send and receive buffers for float64 rows of `width` values, kept for reuse."""
        if width not in self._buffer_pairs:
            self._buffer_pairs[width] = (np.empty((self.index.size, width)),
                                         np.empty((self.n_halo, width)))
        return self._buffer_pairs[width]

    def _counts(self, width: int) -> tuple[tuple, tuple]:
        """(counts, displacements) of the values sent and received, rows of `width` values."""
        if width not in self._layouts:
            sc = self.send_rows * width
            rc = self.recv_rows * width
            self._layouts[width] = ((sc, np.concatenate([[0], np.cumsum(sc)[:-1]])),
                                    (rc, np.concatenate([[0], np.cumsum(rc)[:-1]])))
        return self._layouts[width]

    def _alltoallv(self, send: np.ndarray, recv: np.ndarray) -> None:
        width = 1 if send.ndim == 1 else send.shape[1]
        counts_send, counts_recv = self._counts(width)
        mpitype = exchange.MPI_TYPES[send.dtype]
        self.comm.Alltoallv([send, counts_send, mpitype], [recv, counts_recv, mpitype])


# Packing and unpacking of the planned rows (numba: a refresh of a small run was dominated by
# the dozen numpy fancy-index operations per call).

@numba.njit(cache=True)
def _copy_rows(a, src, dst):
    for r in range(src.size):
        for c in range(a.shape[1]):
            a[dst[r], c] = a[src[r], c]


@numba.njit(cache=True)
def _copy_shifted_rows(a, src, shift, dst):
    for r in range(src.size):
        for c in range(a.shape[1]):
            a[dst[r], c] = a[src[r], c] + shift[r, c]


@numba.njit(cache=True)
def _copy_values(a, src, dst):
    for r in range(src.size):
        a[dst[r]] = a[src[r]]


@numba.njit(cache=True)
def _pack_rows(a, src, buf, col):
    for r in range(src.size):
        for c in range(a.shape[1]):
            buf[r, col + c] = a[src[r], c]


@numba.njit(cache=True)
def _pack_shifted_rows(a, src, shift, buf, col):
    for r in range(src.size):
        for c in range(a.shape[1]):
            buf[r, col + c] = a[src[r], c] + shift[r, c]


@numba.njit(cache=True)
def _pack_values(a, src, buf, col):
    for r in range(src.size):
        buf[r, col] = a[src[r]]


@numba.njit(cache=True)
def _unpack_rows(a, dst, buf, col):
    for r in range(dst.size):
        for c in range(a.shape[1]):
            a[dst[r], c] = buf[r, col + c]


@numba.njit(cache=True)
def _unpack_values(a, dst, buf, col):
    for r in range(dst.size):
        a[dst[r]] = buf[r, col]
