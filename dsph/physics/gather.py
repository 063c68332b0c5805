"""Gathers and scatters of a force evaluation between the owned particles (storage order) and
the cell-ordered rows of a neighbour-list build (`Neighbourhood`), with the equation of state
(3.69) applied on the way:

- `owned_into_rows`: positions and velocities of the owned particles into their rows;
- `fluid_into_rows`: number density (3.40) and pressure (3.69) of the owned fluid into theirs;
- `rows_to_owned`: number density and pressure of the owned particles back to storage order;
- `fluid_to_owned`: the fluid targets' accelerations to storage order, zero at the walls.

Each is one pass writing into arrays the caller allocated (np.empty): what numpy's np.zeros,
fancy indexing and per-evaluation copies of P.m[f], P.rho0[f], P.c2[f] did in several, with
the same values and the same arithmetic. Rows a pass does not own (halo rows, wall rows
before the ghost pass) are set to zero, so every array equals the numpy construction until
the halo refresh or the wall-ghost pass fills those rows.
"""

from __future__ import annotations

import numba

from dsph.physics.eos import pressure


@numba.njit(cache=True)
def owned_into_rows(x, u, own_pos, halo_rows, xs, vs):
    """xs[own_pos[k]] = x[k], vs[own_pos[k]] = u[k]; rows halo_rows zero (a refresh fills
    them)."""
    dim = x.shape[1]
    for k in range(own_pos.size):
        i = own_pos[k]
        for a in range(dim):
            xs[i, a] = x[k, a]
            vs[i, a] = u[k, a]
    for i in halo_rows:
        for a in range(dim):
            xs[i, a] = 0.0
            vs[i, a] = 0.0


@numba.njit(cache=True, error_model="numpy")
def fluid_into_rows(nd_t, fluid_t, own_fluid, m, rho0, c2, p0, wall_t, halo_rows, nds, ps):
    """nds[fluid_t[t]] = nd_t[t] and ps[fluid_t[t]] its pressure (3.69), the material of
    owned particle own_fluid[t] (m, rho0, c2 in storage order); rows wall_t (whose ghost pass
    comes later) and halo_rows zero."""
    for t in range(fluid_t.size):
        i = fluid_t[t]
        k = own_fluid[t]
        nds[i] = nd_t[t]
        ps[i] = pressure(nd_t[t], m[k], rho0[k], c2[k], p0)
    for i in wall_t:
        nds[i] = 0.0
        ps[i] = 0.0
    for i in halo_rows:
        nds[i] = 0.0
        ps[i] = 0.0


@numba.njit(cache=True)
def rows_to_owned(nds, ps, own_pos, nd_own, p_own):
    """nd_own[k] = nds[own_pos[k]], p_own[k] = ps[own_pos[k]]."""
    for k in range(own_pos.size):
        i = own_pos[k]
        nd_own[k] = nds[i]
        p_own[k] = ps[i]


@numba.njit(cache=True)
def fluid_to_owned(acc_t, own_fluid, own_wall, acc):
    """acc[own_fluid[t]] = acc_t[t]; acc[own_wall] zero (walls do not move)."""
    dim = acc.shape[1]
    for t in range(own_fluid.size):
        k = own_fluid[t]
        for a in range(dim):
            acc[k, a] = acc_t[t, a]
    for k in own_wall:
        for a in range(dim):
            acc[k, a] = 0.0
