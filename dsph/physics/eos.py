"""Weakly compressible closure: sound speed (3.68), equation of state (3.69), time step (3.67).

- (3.68)  c_i^2 = max{ U_ref^2 / Δρ,  μ_i U_ref / (ρ_0,i L_ref Δρ),  |b| L_ref / Δρ,
                       σ_wn / (ρ_0,i L_ref Δρ) }, per fluid phase
- (3.69)  p_i = c_i^2 (m_i n_i - ρ_0,i) + p_0,  with p_0 = background * max_i(c_i^2 ρ_0,i)
- (3.67)  Δt <= min{ 0.25 h / max c,  h^2 min ρ_0 / (8 max μ),  sqrt(h / (16 |b|)),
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


def stable_time_step(
    h: float, max_c: float, min_density: float, max_viscosity: float, body: float,
    tension: float = 0.0,
) -> float:
    """The bound (3.67): acoustic, viscous, body-force and (with sigma_wn > 0) capillary."""
    limits = [0.25 * h / max_c, h * h * min_density / (8.0 * max_viscosity)]
    if body > 0.0:
        limits.append(math.sqrt(h / (16.0 * body)))
    if tension > 0.0:
        limits.append(math.sqrt(h**3 * min_density / (32.0 * math.pi * tension)))
    return min(limits)


@numba.njit(cache=True, error_model="numpy")
def pressure_from_number_density(nd, m, rho0, c2, p0, out):
    """(3.69) for each particle."""
    for i in range(nd.size):
        out[i] = c2[i] * (m[i] * nd[i] - rho0[i]) + p0


@numba.njit(cache=True, inline="always", error_model="numpy")
def number_density_from_pressure(p, m, rho0, c2, p0):
    """(3.69) solved for n: the number density a wall ghost carries with its pressure p*."""
    return (rho0 + (p - p0) / c2) / m


def density_error(nd: np.ndarray, m: np.ndarray, rho0: np.ndarray) -> float:
    """max_i |m_i n_i / ρ_0,i - 1| (0 for an empty set)."""
    if nd.size == 0:
        return 0.0
    return float(np.max(np.abs(m * nd / rho0 - 1.0)))
