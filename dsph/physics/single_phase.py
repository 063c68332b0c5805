"""Number density and single-phase pair forces, number-density SPH (§3.5.2, §3.5.3).

n_i = Σ_j W_ij (the particle itself included)                                    (3.40)
m_i du_i/dt = Σ_j F^V_ij - Σ_j F^P_ij + m_i b                                     (3.45)
- pressure (3.55):  F^P_ij = (p_i/n_i^2 + p_j/n_j^2) dW_ij/dr_ij (x_i - x_j)/r_ij, with p*_j for
  wall ghosts;
- viscous (3.59):   F^V_ij = (1/n_i^2 + 1/n_j^2) μ_ij (u_i - u_j)/r_ij dW_ij/dr_ij, with
  μ_ij = 2 μ_i μ_j / (μ_i + μ_j) between fluid particles (periodic images included) and
  μ_ij = μ_i against wall ghosts, whose velocity is the fictitious u*_j of (3.48).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dsph.neighbors import FLUID
from dsph.physics.kernels import FASTMATH, shape, shape_derivative_over_q


@numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def accelerations(
    targets, nbr_start, nbr, x, v, p, nd, m, mu, kind, body, h, kernel_id, alpha, out
):
    """du/dt of the fluid `targets` (cell-sorted arrays) into out[t, :]; 2D or 3D.

    p/n^2 and 1/n^2 are formed once per particle rather than once per pair, and scalar
    accumulators (the third component switched off in 2D) keep the inner loop in registers."""
    three = x.shape[1] == 3
    inv_h = 1.0 / h
    # dW/dr / r = alpha / h^(d+2) * (dW~/dq) / q
    norm = alpha / h ** (x.shape[1] + 2)
    inv_n2 = np.empty(nd.size)
    p_n2 = np.empty(nd.size)
    for k in range(nd.size):
        inv_n2[k] = 1.0 / (nd[k] * nd[k])
        p_n2[k] = p[k] * inv_n2[k]
    for t in range(targets.size):
        i = targets[t]
        inv_ni2 = inv_n2[i]
        pi_term = p_n2[i]
        mu_i = mu[i]
        xi0, xi1 = x[i, 0], x[i, 1]
        vi0, vi1 = v[i, 0], v[i, 1]
        xi2 = x[i, 2] if three else 0.0
        vi2 = v[i, 2] if three else 0.0
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        for q in range(nbr_start[t], nbr_start[t + 1]):
            j = nbr[q]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2] if three else 0.0
            # r > 0: a particle is not its own neighbour, and two coinciding particles
            # would give NaN, which the time loop reports
            r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            dwr = norm * shape_derivative_over_q(r * inv_h, kernel_id)
            mu_j = mu[j]
            if kind[j] != FLUID or mu_j == mu_i:
                mu_ij = mu_i
            else:
                mu_ij = 2.0 * mu_i * mu_j / (mu_i + mu_j)
            fp = (pi_term + p_n2[j]) * dwr
            fv = (inv_ni2 + inv_n2[j]) * mu_ij * dwr
            f0 += fv * (vi0 - v[j, 0]) - fp * d0
            f1 += fv * (vi1 - v[j, 1]) - fp * d1
            if three:
                f2 += fv * (vi2 - v[j, 2]) - fp * d2
        inv_m = 1.0 / m[i]
        out[t, 0] = f0 * inv_m + body[0]
        out[t, 1] = f1 * inv_m + body[1]
        if three:
            out[t, 2] = f2 * inv_m + body[2]


@numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def number_density(targets, nbr_start, nbr, x, h, kernel_id, alpha):
    """(3.40) for the fluid `targets`; neighbours beyond the support add exactly zero."""
    three = x.shape[1] == 3
    inv_h = 1.0 / h
    norm = alpha / h ** x.shape[1]
    w0 = shape(0.0, kernel_id)
    nd = np.empty(targets.size)
    for t in range(targets.size):
        i = targets[t]
        xi0, xi1 = x[i, 0], x[i, 1]
        xi2 = x[i, 2] if three else 0.0
        acc = 0.0
        for q in range(nbr_start[t], nbr_start[t + 1]):
            j = nbr[q]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2] if three else 0.0
            acc += shape(math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h, kernel_id)
        nd[t] = norm * (w0 + acc)
    return nd
