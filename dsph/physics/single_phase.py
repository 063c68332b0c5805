"""Single-phase pair forces of the number-density SPH formulation (§3.5.2, §3.5.3).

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
from dsph.physics.kernels import shape_derivative


@numba.njit(cache=True)
def accelerations(
    targets, nbr_start, nbr, x, v, p, nd, m, mu, kind, body, h, kernel_id, alpha, out
):
    """du/dt of the fluid `targets` (cell-sorted arrays) into out[t, :]."""
    dim = x.shape[1]
    inv_h = 1.0 / h
    norm = alpha / h ** (dim + 1)
    f = np.zeros(3)
    for t in range(targets.size):
        i = targets[t]
        inv_ni2 = 1.0 / (nd[i] * nd[i])
        pi_term = p[i] * inv_ni2
        mu_i = mu[i]
        for a in range(dim):
            f[a] = 0.0
        for q in range(nbr_start[t], nbr_start[t + 1]):
            j = nbr[q]
            r2 = 0.0
            for a in range(dim):
                d = x[i, a] - x[j, a]
                r2 += d * d
            r = math.sqrt(r2)
            if r == 0.0:
                continue
            dw = norm * shape_derivative(r * inv_h, kernel_id)
            inv_nj2 = 1.0 / (nd[j] * nd[j])
            if kind[j] == FLUID:
                mu_ij = 2.0 * mu_i * mu[j] / (mu_i + mu[j])
            else:
                mu_ij = mu_i
            fp = (pi_term + p[j] * inv_nj2) * dw / r
            fv = (inv_ni2 + inv_nj2) * mu_ij * dw / r
            for a in range(dim):
                f[a] += fv * (v[i, a] - v[j, a]) - fp * (x[i, a] - x[j, a])
        inv_m = 1.0 / m[i]
        for a in range(dim):
            out[t, a] = f[a] * inv_m + body[a]
