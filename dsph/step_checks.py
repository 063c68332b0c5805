"""One pass over the owned particles after each step: the health checks (finite fields,
halo-skin overrun, density bound, wall escape) and the distances the next decisions need
(Verlet-list drift, how far particles sit outside the periodic box and their slab). Reduced
over ranks as one vector, so a step costs one collective (`dsph.parallel.reductions`)."""

from __future__ import annotations

import numba
import numpy as np

# field codes of the first non-finite value, in the order they are reported
FIELD_NAMES = ("position", "velocity", "density", "pressure")

# slots of the `found` index array
NONFINITE_FIELD, NONFINITE_INDEX, FASTEST, MOST_DEVIATING, ESCAPED = range(5)
# slots of the `extent` value array
MOVE, DEVIATION, MID_DRIFT, DRIFT_AHEAD, BOX_EXCESS, SLAB_EXCESS = range(6)


@numba.njit(cache=True)
def _outside(c: float, lo: float, hi: float) -> float:
    """How far c lies outside [lo, hi) (a point exactly on hi is outside); -1 inside."""
    if c < lo:
        return lo - c
    if c >= hi:
        return c - hi
    return -1.0


@numba.njit(cache=True)
def scan_step(x0: np.ndarray, x_mid: np.ndarray, x1: np.ndarray, u1: np.ndarray,
              nd: np.ndarray, p: np.ndarray, m: np.ndarray, rho0: np.ndarray,
              fluid: np.ndarray, x_ref: np.ndarray, ahead_dt: float,
              box_lo: np.ndarray, box_hi: np.ndarray, periodic: np.ndarray,
              slab_axis: int, slab_lo: float, slab_hi: float,
              found: np.ndarray, extent: np.ndarray) -> None:
    """found: first non-finite (field code, index), fastest particle, most deviating fluid
    particle, first fluid particle outside a walled axis (-1 for none). extent: largest step
    move, density deviation |rho/rho0 - 1|, drift of x_mid and of x1 + ahead_dt |u1| from
    x_ref, and excess outside the periodic box and (fluid) outside the slab."""
    n, dim = x1.shape
    first_bad = np.full(4, n, dtype=np.int64)
    move2_max, dev_max, mid2_max, ahead_max = 0.0, 0.0, 0.0, 0.0
    box_excess, slab_excess = -1.0, -1.0
    fastest, deviating, escaped = -1, -1, -1
    for i in range(n):
        rho = m[i] * nd[i]
        move2, mid2, ref2, speed2 = 0.0, 0.0, 0.0, 0.0
        finite_x, finite_u = True, True
        for k in range(dim):
            finite_x &= np.isfinite(x1[i, k])
            finite_u &= np.isfinite(u1[i, k])
            d = x1[i, k] - x0[i, k]
            move2 += d * d
            d = x_mid[i, k] - x_ref[i, k]
            mid2 += d * d
            d = x1[i, k] - x_ref[i, k]
            ref2 += d * d
            speed2 += u1[i, k] * u1[i, k]
            if periodic[k]:
                box_excess = max(box_excess, _outside(x1[i, k], box_lo[k], box_hi[k]))
            elif fluid[i] and escaped < 0 and _outside(x1[i, k], box_lo[k], box_hi[k]) >= 0.0:
                escaped = i
        if not finite_x and first_bad[0] == n:
            first_bad[0] = i
        if not finite_u and first_bad[1] == n:
            first_bad[1] = i
        if not np.isfinite(rho) and first_bad[2] == n:
            first_bad[2] = i
        if not np.isfinite(p[i]) and first_bad[3] == n:
            first_bad[3] = i
        if fastest < 0 or move2 > move2_max:
            move2_max = move2
            fastest = i
        mid2_max = max(mid2_max, mid2)
        ahead_max = max(ahead_max, np.sqrt(ref2) + ahead_dt * np.sqrt(speed2))
        if fluid[i]:
            deviation = abs(rho / rho0[i] - 1.0)
            if deviating < 0 or deviation > dev_max:
                dev_max = deviation
                deviating = i
        if fluid[i] or speed2 > 0.0:  # fluid and pistons change owner as they move
            slab_excess = max(slab_excess, _outside(x1[i, slab_axis], slab_lo, slab_hi))
    found[:] = -1
    for f in range(4):
        if first_bad[f] < n:
            found[NONFINITE_FIELD] = f
            found[NONFINITE_INDEX] = first_bad[f]
            break
    found[FASTEST] = fastest
    found[MOST_DEVIATING] = deviating
    found[ESCAPED] = escaped
    extent[MOVE] = np.sqrt(move2_max)
    extent[DEVIATION] = dev_max
    extent[MID_DRIFT] = np.sqrt(mid2_max)
    extent[DRIFT_AHEAD] = ahead_max
    extent[BOX_EXCESS] = box_excess
    extent[SLAB_EXCESS] = slab_excess
