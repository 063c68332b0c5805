"""No-slip, no-penetration walls of fixed ghost particles (§3.5.1, Adami et al.).

For a wall particle i with fluid neighbours j (V_j = 1/n_j), each force evaluation sets
- fictitious velocity (3.48):  u*_i = 2 u_Γ,i - Σ u_j W_ij V_j / Σ W_ij V_j
- fictitious pressure (3.54):  p*_i = Σ p_j W_ij V_j / Σ W_ij V_j
                                      + (b - a_Γ,i) · Σ m_j (x_i - x_j) W_ij / Σ W_ij V_j
- and the number density that goes with p* through the equation of state (3.69).
u_Γ is the velocity of the wall surface: a lid sliding in its own plane (its particles stay),
or a piston whose particles move with it (the drainage case); its acceleration a_Γ is zero
(no case accelerates a wall; one that did would add it back here).
"""

from __future__ import annotations

import math

import numba

from dsph.physics.eos import number_density_from_pressure
from dsph.physics.kernels import FASTMATH, shape, specialised_on


@specialised_on("dim")
def extrapolate_wall_ghosts(kernel_id, dim):
    """(3.48) and (3.54) for the wall `targets`: write p*, n* and u* into p, nd and v
    (cell-sorted arrays). rho0, c2 and wall_u are per target (row t belongs to targets[t])."""
    three = dim == 3

    @numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
    def extrapolate_wall_ghosts(targets, nbr_start, nbr, x, p, nd, v, m, rho0, c2, wall_u,
                                body, p0, h, alpha):
        if x.shape[1] != dim:
            raise ValueError("positions have not the dimension the loop was compiled for")
        inv_h = 1.0 / h
        norm = alpha / h**dim
        for t in range(targets.size):
            i = targets[t]
            xi0, xi1 = x[i, 0], x[i, 1]
            xi2 = x[i, 2] if three else 0.0
            sw = 0.0
            sp = 0.0
            su0 = su1 = su2 = 0.0
            sx0 = sx1 = sx2 = 0.0
            for q in range(nbr_start[t], nbr_start[t + 1]):
                j = nbr[q]
                d0 = xi0 - x[j, 0]
                d1 = xi1 - x[j, 1]
                d2 = xi2 - x[j, 2] if three else 0.0
                w = norm * shape(math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h, kernel_id)
                wv = w / nd[j]
                sw += wv
                sp += p[j] * wv
                su0 += v[j, 0] * wv
                su1 += v[j, 1] * wv
                mw = m[j] * w
                sx0 += mw * d0
                sx1 += mw * d1
                if three:
                    su2 += v[j, 2] * wv
                    sx2 += mw * d2
            if sw > 0.0:
                g0 = body[0]
                g1 = body[1]
                g2 = body[2] if three else 0.0
                pw = (sp + g0 * sx0 + g1 * sx1 + g2 * sx2) / sw
                v[i, 0] = 2.0 * wall_u[t, 0] - su0 / sw
                v[i, 1] = 2.0 * wall_u[t, 1] - su1 / sw
                if three:
                    v[i, 2] = 2.0 * wall_u[t, 2] - su2 / sw
            else:
                pw = p0
                for a in range(dim):
                    v[i, a] = wall_u[t, a]
            p[i] = pw
            nd[i] = number_density_from_pressure(pw, m[i], rho0[t], c2[t], p0)
    return extrapolate_wall_ghosts
