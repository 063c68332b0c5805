"""No-slip, no-penetration walls of fixed ghost particles (§3.5.1, Adami et al.).

For a wall particle i with fluid neighbours j (V_j = 1/n_j), each force evaluation sets
- fictitious velocity (3.48):  u*_i = 2 u_Γ,i - Σ u_j W_ij V_j / Σ W_ij V_j
- fictitious pressure (3.54):  p*_i = Σ p_j W_ij V_j / Σ W_ij V_j
                                      + (b - a_Γ,i) · Σ m_j (x_i - x_j) W_ij / Σ W_ij V_j
- and the number density that goes with p* through the equation of state (3.69).
Wall particles do not move: u_Γ is the velocity of the wall surface (a lid sliding in its own
plane), a_Γ its acceleration.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dsph.physics.eos import number_density_from_pressure
from dsph.physics.kernels import shape


@numba.njit(cache=True)
def extrapolate_wall_ghosts(
    targets, nbr_start, nbr, x, p, nd, v, m, rho0, c2, wall_u, wall_acc, body, p0,
    h, kernel_id, alpha,
):
    """Write p*, n* and u* of the wall `targets` into p, nd and v (cell-sorted arrays).

    rho0, c2, wall_u and wall_acc are per target (row t belongs to targets[t])."""
    dim = x.shape[1]
    inv_h = 1.0 / h
    norm = alpha / h**dim
    su = np.zeros(3)
    sx = np.zeros(3)
    for t in range(targets.size):
        i = targets[t]
        sw = 0.0
        sp = 0.0
        for a in range(dim):
            su[a] = 0.0
            sx[a] = 0.0
        for q in range(nbr_start[t], nbr_start[t + 1]):
            j = nbr[q]
            r2 = 0.0
            for a in range(dim):
                d = x[i, a] - x[j, a]
                r2 += d * d
            w = norm * shape(math.sqrt(r2) * inv_h, kernel_id)
            wv = w / nd[j]
            sw += wv
            sp += p[j] * wv
            for a in range(dim):
                su[a] += v[j, a] * wv
                sx[a] += m[j] * (x[i, a] - x[j, a]) * w
        if sw > 0.0:
            pw = sp / sw
            for a in range(dim):
                pw += (body[a] - wall_acc[t, a]) * sx[a] / sw
                v[i, a] = 2.0 * wall_u[t, a] - su[a] / sw
        else:
            pw = p0
            for a in range(dim):
                v[i, a] = wall_u[t, a]
        p[i] = pw
        nd[i] = number_density_from_pressure(pw, m[i], rho0[t], c2[t], p0)
