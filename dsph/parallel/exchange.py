"""Halo exchange, halo refresh and the transfers migration uses, over one MPI communicator.

Periodic images and MPI neighbours are one mechanism: a particle is sent to every (rank, image
shift) whose halo window contains the shifted position, and a rank may be its own target (a
periodic image on one rank). All transfers are a single Alltoallv per data type, so slabs of any
width and any rank count work the same way.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from mpi4py import MPI

from dsph.domain import Domain
from dsph.parallel.decomposition import Slabs

MPI_TYPES = {np.dtype(np.float64): MPI.DOUBLE, np.dtype(np.int64): MPI.INT64_T}


def image_code(shift: tuple[int, ...]) -> int:
    """Integer naming a periodic image shift in {-1, 0, 1}^dim (the unshifted code is the
    middle value)."""
    return sum((s + 1) * 3**a for a, s in enumerate(shift))


def alltoallv(comm: MPI.Comm, send: np.ndarray, send_rows: np.ndarray,
              recv_rows: np.ndarray) -> np.ndarray:
    """Exchange row blocks: send[rows for rank 0], send[rows for rank 1], ... ."""
    send = np.ascontiguousarray(send)
    cols = 1 if send.ndim == 1 else send.shape[1]
    shape = (int(recv_rows.sum()),) + send.shape[1:]
    if comm.Get_size() == 1:
        return send.copy().reshape(shape)
    recv = np.empty(shape, dtype=send.dtype)
    sc = send_rows * cols
    rc = recv_rows * cols
    sd = np.concatenate([[0], np.cumsum(sc)[:-1]])
    rd = np.concatenate([[0], np.cumsum(rc)[:-1]])
    mpitype = MPI_TYPES[send.dtype]
    comm.Alltoallv([send, (sc, sd), mpitype], [recv, (rc, rd), mpitype])
    return recv


def exchange_counts(comm: MPI.Comm, send_rows: np.ndarray) -> np.ndarray:
    if comm.Get_size() == 1:
        return send_rows.copy()
    recv = np.empty_like(send_rows)
    comm.Alltoall(send_rows, recv)
    return recv


@dataclass
class HaloPlan:
    """Which owned particles go to which rank, with which image shift."""

    index: np.ndarray  # local owned index of each sent row, grouped by target rank
    code: np.ndarray  # image code of each sent row
    shift: np.ndarray  # (rows, dim) shift in metres added to the position
    send_rows: np.ndarray  # rows per target rank
    recv_rows: np.ndarray  # rows per source rank


def plan_halo(comm: MPI.Comm, x: np.ndarray, slabs: Slabs, domain: Domain,
              width: float) -> HaloPlan:
    """Every (target rank, image) whose window [b_t - width, b_t+1 + width) (and the box ±
    width along periodic axes) contains an owned particle's image, except the particle itself."""
    rank = comm.Get_rank()
    nranks = slabs.nranks
    dim = domain.dim
    axis = slabs.axis
    lo = np.asarray(domain.lo)
    hi = np.asarray(domain.hi)
    length = hi - lo
    bounds = slabs.bounds
    lower_edges = bounds[:-1] - width
    upper_edges = bounds[1:] + width
    choices = [(-1, 0, 1) if domain.periodic[a] else (0,) for a in range(dim)]
    targets, indices, codes, shifts = [], [], [], []
    for shift in itertools.product(*choices):
        mask = np.ones(len(x), dtype=bool)
        for a, s in enumerate(shift):
            if s == 1:  # image at x + L is near the upper face only if x is near the lower one
                mask &= x[:, a] < lo[a] + width
            elif s == -1:
                mask &= x[:, a] >= hi[a] - width
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            continue
        shift_m = np.array(shift, dtype=float) * length
        coord = x[idx, axis] + shift_m[axis]
        first = np.searchsorted(upper_edges, coord, side="right")
        last = np.searchsorted(lower_edges, coord, side="right") - 1
        is_home = all(s == 0 for s in shift)
        for k in range(int(np.max(last - first, initial=-1)) + 1):
            t = first + k
            ok = t <= last
            if is_home:
                ok &= t != rank
            if not ok.any():
                continue
            targets.append(t[ok])
            indices.append(idx[ok])
            codes.append(np.full(int(ok.sum()), image_code(shift), dtype=np.int64))
            shifts.append(np.broadcast_to(shift_m, (int(ok.sum()), dim)))
    if targets:
        target = np.concatenate(targets)
        order = np.argsort(target, kind="stable")
        target = target[order]
        index = np.concatenate(indices)[order]
        code = np.concatenate(codes)[order]
        shift_arr = np.concatenate(shifts)[order]
    else:
        target = np.zeros(0, dtype=np.int64)
        index = np.zeros(0, dtype=np.int64)
        code = np.zeros(0, dtype=np.int64)
        shift_arr = np.zeros((0, dim))
    send_rows = np.bincount(target, minlength=nranks).astype(np.int64)
    recv_rows = exchange_counts(comm, send_rows)
    return HaloPlan(index, code, shift_arr, send_rows, recv_rows)
