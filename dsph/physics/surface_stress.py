"""Immersed interfacial forces of the continuum-surface-stress model (§2.4.6, §3.5.4).

Phases are numbered 0 .. P-1 for the fluids (0 = wetting w, 1 = non-wetting n, ...) and P for
the solid s, whose particles are the wall ghosts. For a pair of phases a < b the phase
indicator C^ab is 0 in a and 1 in b (the thesis' C^wn, C^ns, C^ws).

- (3.60) colour gradient at a particle i of phase a or b, neighbours of neither phase taking
  the value C_i:
      grad_i C^ab = n_i Σ_j [C_i / n_i^2 + C'_j / n_j^2] dW_ij/dr_ij (x_i - x_j) / r_ij
  which, with S0 = Σ_j (1/n_i^2 + 1/n_j^2) dW_ij e_ij and S_q = Σ_{j in q} dW_ij e_ij / n_j^2,
  is n_i [C_i S0 + (1 - 2 C_i) S_q] for the other phase q of the pair (one pass for all q);
  it vanishes at particles of neither phase;
- (2.88) delta_i^ab = |grad_i C^ab|, normal n_i^ab = grad_i C^ab / delta_i^ab;
- (3.61) interfacial stress Π_i = Σ_ab σ^ab (I - n^ab ⊗ n^ab) delta^ab, on fluid and wall
  particles alike (so that the divergence below has full support next to walls);
- (3.62) interfacial force F^S_i = Σ_j [Π_i / n_i^2 + Π_j / n_j^2] · dW_ij/dr_ij e_ij;
- (3.63) reduced force: at a fluid particle with delta^{fs} > 0 (f its phase, s the solid) the
  component along n^{fs} is removed, so that at contact lines the interfacial forces act in
  the plane of the solid surface only (Young's equation (2.86) then sets the contact angle);
- (4.7) interfacial area A_ab = Σ_i delta_i^ab / n_i.

Π is stored packed and symmetric: [xx, xy, yy] in 2D, [xx, xy, xz, yy, yz, zz] in 3D.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dsph.physics.kernels import FASTMATH, QUINTIC, WENDLAND_C4, shape_derivative_over_q


def stress_components(dim: int) -> int:
    return 3 if dim == 2 else 6


@numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _colour_gradients(targets, nbr_start, nbr, x, nd, phase, n_phases, solid, h, kernel_id,
                      alpha, out):
    """out[t, q, :] = grad C^{p q} (3.60) at target t of phase p, for every phase q != p
    (zero for q == p).

    At wall ghosts (phase `solid`, C_i = 1 for every pair) the S0 term, the discrete gradient
    of a constant, is left out: the ghost layer is only k h thick, so a ghost's support is cut
    on the solid side, where a filled solid would cancel S0; the solid's own neighbours then
    need not be listed either."""
    kernel_id = numba.literally(kernel_id)
    dim = x.shape[1]
    inv_h = 1.0 / h
    norm = alpha / h ** (dim + 2)
    s_q = np.zeros((n_phases, dim))
    s0 = np.zeros(dim)
    d = np.zeros(dim)
    for t in range(targets.size):
        i = targets[t]
        inv_ni2 = 1.0 / (nd[i] * nd[i])
        s_q[:, :] = 0.0
        s0[:] = 0.0
        for k in range(nbr_start[t], nbr_start[t + 1]):
            j = nbr[k]
            r2 = 0.0
            for a in range(dim):
                d[a] = x[i, a] - x[j, a]
                r2 += d[a] * d[a]
            dwr = norm * shape_derivative_over_q(math.sqrt(r2) * inv_h, kernel_id)
            if dwr == 0.0:
                continue
            inv_nj2 = 1.0 / (nd[j] * nd[j])
            pj = phase[j]
            for a in range(dim):
                s0[a] += (inv_ni2 + inv_nj2) * dwr * d[a]
                s_q[pj, a] += inv_nj2 * dwr * d[a]
        p = phase[i]
        for q in range(n_phases):
            if q == p:
                for a in range(dim):
                    out[t, q, a] = 0.0
                continue
            c_i = 0.0 if p < q else 1.0
            c_0 = 0.0 if p == solid else c_i
            for a in range(dim):
                out[t, q, a] = nd[i] * (c_0 * s0[a] + (1.0 - 2.0 * c_i) * s_q[q, a])


@numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def interfacial_stress(grad, phase, sigma, out):
    """(3.61): out[t] = Σ_q σ[p, q] (delta I - g g^T / delta), g = grad[t, q], delta = |g|,
    packed symmetric; `phase` per row of grad."""
    dim = grad.shape[2]
    for t in range(grad.shape[0]):
        p = phase[t]
        for c in range(out.shape[1]):
            out[t, c] = 0.0
        for q in range(grad.shape[1]):
            s = sigma[p, q]
            if q == p or s == 0.0:
                continue
            g0, g1 = grad[t, q, 0], grad[t, q, 1]
            g2 = grad[t, q, 2] if dim == 3 else 0.0
            delta = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
            if delta == 0.0:
                continue
            f = s / delta
            if dim == 2:
                out[t, 0] += f * (delta * delta - g0 * g0)
                out[t, 1] -= f * g0 * g1
                out[t, 2] += f * (delta * delta - g1 * g1)
            else:
                out[t, 0] += f * (delta * delta - g0 * g0)
                out[t, 1] -= f * g0 * g1
                out[t, 2] -= f * g0 * g2
                out[t, 3] += f * (delta * delta - g1 * g1)
                out[t, 4] -= f * g1 * g2
                out[t, 5] += f * (delta * delta - g2 * g2)


@numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _interfacial_forces(targets, nbr_start, nbr, x, nd, stress, h, kernel_id, alpha, out):
    """(3.62): out[t, :] = Σ_j [Π_i / n_i^2 + Π_j / n_j^2] · dW_ij/dr e_ij for the targets;
    `stress` packed per cell-sorted row."""
    kernel_id = numba.literally(kernel_id)
    dim = x.shape[1]
    inv_h = 1.0 / h
    norm = alpha / h ** (dim + 2)
    d = np.zeros(dim)
    s = np.zeros(stress.shape[1])
    for t in range(targets.size):
        i = targets[t]
        inv_ni2 = 1.0 / (nd[i] * nd[i])
        f0 = f1 = f2 = 0.0
        for k in range(nbr_start[t], nbr_start[t + 1]):
            j = nbr[k]
            r2 = 0.0
            for a in range(dim):
                d[a] = x[i, a] - x[j, a]
                r2 += d[a] * d[a]
            dwr = norm * shape_derivative_over_q(math.sqrt(r2) * inv_h, kernel_id)
            if dwr == 0.0:
                continue
            inv_nj2 = 1.0 / (nd[j] * nd[j])
            for c in range(s.size):
                s[c] = (stress[i, c] * inv_ni2 + stress[j, c] * inv_nj2) * dwr
            if dim == 2:
                f0 += s[0] * d[0] + s[1] * d[1]
                f1 += s[1] * d[0] + s[2] * d[1]
            else:
                f0 += s[0] * d[0] + s[1] * d[1] + s[2] * d[2]
                f1 += s[1] * d[0] + s[3] * d[1] + s[4] * d[2]
                f2 += s[2] * d[0] + s[4] * d[1] + s[5] * d[2]
        out[t, 0] = f0
        out[t, 1] = f1
        if dim == 3:
            out[t, 2] = f2


@numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def reduce_at_solid(force, grad, phase, solid):
    """(3.63) in place: remove from force[t] its component along n^{p s} where the particle
    (phase p) sees the solid, delta^{p s} > 0."""
    dim = force.shape[1]
    for t in range(force.shape[0]):
        g2 = 0.0
        fg = 0.0
        for a in range(dim):
            g = grad[t, solid, a]
            g2 += g * g
            fg += force[t, a] * g
        if g2 > 0.0 and phase[t] != solid:
            for a in range(dim):
                force[t, a] -= fg / g2 * grad[t, solid, a]


@numba.njit(cache=True)
def colour_gradients(targets, nbr_start, nbr, x, nd, phase, n_phases, solid, h, kernel_id,
                     alpha, out):
    """(3.60) at the targets for all phase pairs they belong to; see _colour_gradients."""
    if kernel_id == QUINTIC:
        _colour_gradients(targets, nbr_start, nbr, x, nd, phase, n_phases, solid, h, QUINTIC,
                          alpha, out)
    else:
        _colour_gradients(targets, nbr_start, nbr, x, nd, phase, n_phases, solid, h,
                          WENDLAND_C4, alpha, out)


@numba.njit(cache=True)
def interfacial_forces(targets, nbr_start, nbr, x, nd, stress, h, kernel_id, alpha, out):
    """(3.62) at the targets; see _interfacial_forces."""
    if kernel_id == QUINTIC:
        _interfacial_forces(targets, nbr_start, nbr, x, nd, stress, h, QUINTIC, alpha, out)
    else:
        _interfacial_forces(targets, nbr_start, nbr, x, nd, stress, h, WENDLAND_C4, alpha,
                            out)


def tension_matrix(n_fluids: int, sigma_pairs: dict[tuple[int, int], float]) -> np.ndarray:
    """Symmetric (P+1) x (P+1) matrix of σ between phases 0..P (P = solid) from {(a, b): σ}."""
    n = n_fluids + 1
    sigma = np.zeros((n, n))
    for (a, b), s in sigma_pairs.items():
        sigma[a, b] = sigma[b, a] = s
    return sigma


def interfacial_area(grad: np.ndarray, nd: np.ndarray, phase: np.ndarray, a: int, b: int
                     ) -> float:
    """(4.7) A_ab = Σ_i delta_i^ab / n_i: rows of phase a hold grad C^ab in column b, rows of
    phase b in column a."""
    delta = np.where(phase == a, np.linalg.norm(grad[:, b, :], axis=1),
                     np.where(phase == b, np.linalg.norm(grad[:, a, :], axis=1), 0.0))
    return float(np.sum(delta / nd))
