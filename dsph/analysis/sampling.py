"""Field values at arbitrary points from distributed particles.

Zeroth-order (Shepard) interpolation, Eq. (3.36): f(p) = Σ_j f_j W(p - x_j) V_j / Σ_j W V_j with
V_j = 1/n_j. Each rank sums over the particles it owns and the partial sums are added across
ranks, so no rank ever holds the whole system.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from mpi4py import MPI

from dsph.physics.kernels import shape


@numba.njit(cache=True, error_model="numpy")
def _partial_sums(points, x, values, nd, h, kernel_id, alpha, support):
    npts, dim = points.shape
    k = values.shape[1]
    out = np.zeros((npts, k + 1))
    norm = alpha / h**dim
    rc2 = (support * h) ** 2
    for p in range(npts):
        for j in range(x.shape[0]):
            r2 = 0.0
            for a in range(dim):
                d = points[p, a] - x[j, a]
                r2 += d * d
            if r2 < rc2:
                wv = norm * shape(math.sqrt(r2) / h, kernel_id) / nd[j]
                out[p, k] += wv
                for c in range(k):
                    out[p, c] += values[j, c] * wv
    return out


def shepard_sample(comm: MPI.Comm, points: np.ndarray, x: np.ndarray, values: np.ndarray,
                   nd: np.ndarray, h: float, kernel_id: int, alpha: float,
                   support: float) -> np.ndarray:
    """Interpolated values (npoints, ncols) at `points`; NaN where no particle is in reach."""
    values = np.ascontiguousarray(values.reshape(len(x), -1), dtype=float)
    part = _partial_sums(np.ascontiguousarray(points, dtype=float), np.ascontiguousarray(x),
                         values, np.ascontiguousarray(nd), h, kernel_id, alpha, support)
    total = np.empty_like(part)
    comm.Allreduce(part, total, op=MPI.SUM)
    with np.errstate(invalid="ignore", divide="ignore"):
        return total[:, :-1] / total[:, -1:]
