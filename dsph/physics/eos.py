"""Weakly compressible closure: sound speed (3.68), equation of state (3.69), time step (3.67).

- (3.68)  c_i^2 = max{ U_ref^2 / Δρ,  μ_i U_ref / (ρ_0,i L_ref Δρ),  |b| L_ref / Δρ,
                       σ_wn / (ρ_0,i L_ref Δρ) }, per fluid phase
- (3.69)  p_i = c_i^2 (m_i n_i - ρ_0,i) + p_0,  with p_0 = background * max_i(c_i^2 ρ_0,i)
- (3.67)  Δt <= min{ 0.25 h / max c,  h^2 / (8 max ν),  sqrt(h / (16 |b|)),
                    sqrt(h^3 min ρ_0 / (32 π σ_wn)) }
"""

from __future__ import annotations

import math

import numba
import numpy as np


def sound_speed_squared(
    u_ref: float, l_ref: float, viscosity: float, density: float, body: float,
    density_variation: float, tension: float = 0.0,
) -> float:
    """c^2 of (3.68) for one fluid phase (tension: sigma_wn of two-phase flow)."""
    return max(
        u_ref**2 / density_variation,
        viscosity * u_ref / (density * l_ref * density_variation),
        body * l_ref / density_variation,
        tension / (density * l_ref * density_variation),
    )


def viscous_limit_pair(fluids: list[tuple[float, float]]) -> tuple[float, float]:
    """(rho_a, mu_ab) maximising mu_ab / rho_a over fluid phases a, b, with mu_ab the harmonic
    mean viscosity of (3.59) (mu_aa = mu_a): the fastest viscous diffusion a particle feels."""
    best = fluids[0]
    for rho_a, mu_a in fluids:
        for _, mu_b in fluids:
            mu_ab = mu_a if mu_b == mu_a else 2.0 * mu_a * mu_b / (mu_a + mu_b)
            if mu_ab / rho_a > best[1] / best[0]:
                best = (rho_a, mu_ab)
    return best


def viscous_time_step(h: float, density: float, viscosity: float) -> float:
    """The viscous part of (3.67), h^2 rho / (8 mu)."""
    return h * h * density / (8.0 * viscosity)


def stable_time_step(
    h: float, max_c: float, density: float, viscosity: float, body: float,
    tension: float = 0.0, min_density: float | None = None,
) -> float:
    """The bound (3.67): acoustic, viscous, body-force and (with sigma_wn > 0) capillary.
    The viscous bound is h^2 rho / (8 mu) for the pair (rho, mu) of viscous_limit_pair: for
    one fluid that is (3.67) itself; for two, (3.67)'s min rho_0 / max mu would pair the light
    phase's density with the heavy phase's viscosity (100 times too strict for the oscillating
    droplet of §4.7). min_density (default: density) enters the capillary bound."""
    rho_min = density if min_density is None else min_density
    limits = [0.25 * h / max_c, viscous_time_step(h, density, viscosity)]
    if body > 0.0:
        limits.append(math.sqrt(h / (16.0 * body)))
    if tension > 0.0:
        limits.append(math.sqrt(h**3 * rho_min / (32.0 * math.pi * tension)))
    return min(limits)


@numba.njit(cache=True, inline="always", error_model="numpy")
def pressure(nd, m, rho0, c2, p0):
    """(3.69) for one particle, inlined. Callers compile it without fastmath: a contracted
    (fused multiply-add) form would round differently from pressure_from_number_density."""
    return c2 * (m * nd - rho0) + p0


@numba.njit(cache=True, error_model="numpy")
def pressure_from_number_density(nd, m, rho0, c2, p0, out):
    """(3.69) for each particle."""
    for i in range(nd.size):
        out[i] = pressure(nd[i], m[i], rho0[i], c2[i], p0)


@numba.njit(cache=True, inline="always", error_model="numpy")
def number_density_from_pressure(p, m, rho0, c2, p0):
    """(3.69) solved for n: the number density a wall ghost carries with its pressure p*."""
    return (rho0 + (p - p0) / c2) / m


def density_error(nd: np.ndarray, m: np.ndarray, rho0: np.ndarray) -> float:
    """max_i |m_i n_i / ρ_0,i - 1| (0 for an empty set)."""
    if nd.size == 0:
        return 0.0
    return float(np.max(np.abs(m * nd / rho0 - 1.0)))
