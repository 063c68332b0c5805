"""Momentum balance and colour gradients of the two-phase fluid in one pass over its
neighbours (§3.5.3, §3.5.4).

For a fluid particle i of phase p the pair loop of the momentum balance (3.45), pressure
(3.55) and viscous (3.59) forces, forms per neighbour j the weight
    w_ij = (1/n_i^2 + 1/n_j^2) dW_ij/dr_ij / r_ij.
The colour gradient (3.60) at i against every other phase q (surface_stress docstring),
    grad_i C^{pq} = n_i [C_i S0 + (1 - 2 C_i) S_q],
    S0 = Σ_j w_ij (x_i - x_j),   S_q = Σ_{j of phase q} dW_ij/dr_ij / r_ij (x_i - x_j) / n_j^2,
needs only sums over the same neighbours, so the loop below forms them too: S0 ('symmetric',
(3.60) as printed) from w_ij, S_q from the neighbours of another phase. The separate colour
pass (surface_stress.colour_gradients) then runs over the wall ghosts alone, whose lists hold
fluid neighbours only. The sums are taken in the order of the lists, as the separate passes
took them.
"""

from __future__ import annotations

import math

import numba

from dsph.physics.kernels import FASTMATH, shape_derivative_over_q, specialised_on
from dsph.physics.single_phase import INV_N2, IS_WALL, P_OVER_N2, VISCOSITY


def _momentum_and_colour_gradients(kernel_id: int, with_s0: int, dim: int):
    """The fused loop; with_s0 (1: (3.60) as printed, 0: its difference form), the kernel id
    and the dimension are closure constants, so each form compiles its own loop.

    A fluid target of phase p has at most two other phases (the other fluid and the solid),
    qa the lower one: their S_q sit in scalar accumulators, which the pair loop keeps in
    registers (a per-phase array cost a fifth of the loop's time), and S0 is summed only where
    it enters, at targets of a phase p > 0 (C_i = 1 against q < p)."""
    three = dim == 3
    c_pn2 = 2 * dim + P_OVER_N2
    c_in2 = 2 * dim + INV_N2
    c_mu = 2 * dim + VISCOSITY
    c_wall = 2 * dim + IS_WALL

    @numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
    def momentum_and_colour_gradients(targets, nbr_start, nbr, state, nd, phase, m, body, h,
                                      alpha, acc, grad):
        if body.size != dim:
            raise ValueError("the body force has not the dimension the loop was compiled for")
        n_phases = grad.shape[1]
        inv_h = 1.0 / h
        norm = alpha / h ** (dim + 2)
        for t in range(targets.size):
            i = targets[t]
            p = phase[i]
            pi_term = state[i, c_pn2]
            inv_ni2 = state[i, c_in2]
            mu_i = state[i, c_mu]
            xi0, xi1 = state[i, 0], state[i, 1]
            xi2 = state[i, 2] if three else 0.0
            vi0, vi1 = state[i, dim], state[i, dim + 1]
            vi2 = state[i, dim + 2] if three else 0.0
            f0 = f1 = f2 = 0.0
            g0 = g1 = g2 = 0.0
            qa = 1 if p == 0 else 0  # the other phases: qa, and qb = the solid if p + qa < 2
            need_s0 = with_s0 == 1 and p != 0
            a0 = a1 = a2 = 0.0  # S_qa
            b0 = b1 = b2 = 0.0  # S_qb
            for k in range(nbr_start[t], nbr_start[t + 1]):
                j = nbr[k]
                d0 = xi0 - state[j, 0]
                d1 = xi1 - state[j, 1]
                d2 = xi2 - state[j, 2] if three else 0.0
                r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                dwr = norm * shape_derivative_over_q(r * inv_h, kernel_id)
                mu_j = state[j, c_mu]
                if state[j, c_wall] != 0.0 or mu_j == mu_i:
                    mu_ij = mu_i
                else:
                    mu_ij = 2.0 * mu_i * mu_j / (mu_i + mu_j)
                inv_nj2 = state[j, c_in2]
                fp = (pi_term + state[j, c_pn2]) * dwr
                w0 = (inv_ni2 + inv_nj2) * dwr
                fv = w0 * mu_ij
                f0 += fv * (vi0 - state[j, dim]) - fp * d0
                f1 += fv * (vi1 - state[j, dim + 1]) - fp * d1
                if three:
                    f2 += fv * (vi2 - state[j, dim + 2]) - fp * d2
                if need_s0:
                    g0 += w0 * d0
                    g1 += w0 * d1
                    if three:
                        g2 += w0 * d2
                pj = phase[j]
                if pj != p:  # the bulk of a phase skips this: only S_q, q != p, is needed
                    wq = inv_nj2 * dwr
                    if pj == qa:
                        a0 += wq * d0
                        a1 += wq * d1
                        if three:
                            a2 += wq * d2
                    else:
                        b0 += wq * d0
                        b1 += wq * d1
                        if three:
                            b2 += wq * d2
            inv_m = 1.0 / m[i]
            acc[t, 0] = f0 * inv_m + body[0]
            acc[t, 1] = f1 * inv_m + body[1]
            if three:
                acc[t, 2] = f2 * inv_m + body[2]
            n_i = nd[i]
            for q in range(n_phases):
                if q == p:
                    for a in range(dim):
                        grad[t, q, a] = 0.0
                    continue
                c_i = 0.0 if p < q else 1.0
                c_0 = c_i if with_s0 == 1 else 0.0
                c_q = 1.0 - 2.0 * c_i
                if q == qa:
                    grad[t, q, 0] = n_i * (c_0 * g0 + c_q * a0)
                    grad[t, q, 1] = n_i * (c_0 * g1 + c_q * a1)
                    if three:
                        grad[t, q, 2] = n_i * (c_0 * g2 + c_q * a2)
                else:
                    grad[t, q, 0] = n_i * (c_0 * g0 + c_q * b0)
                    grad[t, q, 1] = n_i * (c_0 * g1 + c_q * b1)
                    if three:
                        grad[t, q, 2] = n_i * (c_0 * g2 + c_q * b2)
    return momentum_and_colour_gradients


@specialised_on("dim")
def with_symmetric_gradient(kernel_id, dim):
    """acc[t, :] = du/dt (3.45, 3.55, 3.59) of the fluid `targets` (cell-sorted rows of the
    packed pair state, single_phase.pack_pair_state) and grad[t, q, :] = grad C^{pq} (3.60) as
    printed, with the S0 term, for every phase q (zero for q = p, the target's phase);
    nd: number densities, phase: phase codes (int8 keeps them in cache), per row; at most
    three phases (two fluids and the solid)."""
    return _momentum_and_colour_gradients(kernel_id, 1, dim)


@specialised_on("dim")
def with_difference_gradient(kernel_id, dim):
    """with_symmetric_gradient, the colour gradients in the difference form (no S0 term;
    surface_stress docstring)."""
    return _momentum_and_colour_gradients(kernel_id, 0, dim)
