"""Young's contact angle prescribed at the wall by the colour of the wall ghosts.

The thesis' model lets three interfaces meet at the contact line, w/n, w/s and n/s, each a
continuum surface stress (3.60)-(3.63) with its own tension; Young's balance (2.86) then
holds for fluid and ghosts together, but a share of the wall interfaces' pull acts on the
ghosts, which do not move, so the fluid's angle is not Young's
(docs/validation/contact_line_forces.md). Here the solid enters only through the angle:

- the w/n interface alone carries stress, sigma_wn (I - n n) delta (3.61);
- every wall ghost g takes the colour (0 = w, 1 = n) it would have if the interface next to
  it went on straight into the wall at Young's angle theta (cos theta = (sigma_ns -
  sigma_ws) / sigma_wn, (2.86)). Where the interface meets the wall is read off the fluid: a
  ghost with w/n interface particles of both phases in reach takes as its anchor the point X
  midway between the delta-weighted centroids of the two (the two sides of the band) and the
  normal n_theta = cos(theta) m + sin(theta) t, m the wall normal into the fluid (towards the
  Shepard centroid of its fluid neighbours), t the direction along the wall of their colour
  gradients. At Young's angle the band reaches k h |cot theta| along the wall, further than
  a ghost sees, so anchors are handed on through the ghost layer, each ghost taking the
  nearest of its ghost neighbours' (ceil(|cot theta|) + 1 sweeps, none further than the
  band's reach k h / sin theta). A ghost's colour is then the side of its anchor's line,
  ramped over one dx so that it changes continuously as the line moves; a ghost without an
  anchor takes the rounded Shepard colour of its fluid neighbours (one phase in reach), one
  without fluid neighbours none, and stays out of the sums.
- colour gradients (3.60) in the difference form n_i Σ_j (C_j - C_i) / n_j^2 dW_ij e_ij at
  the fluid include the ghosts' colours, and at the ghosts run over fluid and ghosts, so the
  interface is one band across the wall surface; the stress of the ghosts enters (3.62) as
  the fluid's does; (3.63) removes the wall-normal part at the fluid as before.

At Young's angle a straight interface is then a straight band through fluid and ghosts and
feels no force at the wall; at another angle the band kinks at the wall surface and its
curvature turns the fluid's interface towards theta. This is the geometric wetting condition
of colour-gradient lattice-Boltzmann models (Leclaire et al. 2017, Akai et al. 2018) and of
the normal correction of Breinlinger et al. (2013), set on the ghosts of Adami's walls.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba
import numpy as np

from dsph.physics import surface_stress
from dsph.physics.kernels import (
    FASTMATH,
    KERNELS,
    LoopKey,
    per_kernel,
    shape,
    shape_derivative_over_q,
)

NO_COLOUR = -1.0  # a ghost with no fluid neighbour: left out of the colour sums
_EVERY = np.zeros(0, dtype=np.bool_)  # no target mask


@per_kernel
def ghost_anchors(kernel_id):
    """For the wall targets, from their fluid neighbours j (lists of fluid only, V_j = 1/n_j):
    the Shepard colour shepard[t] = Σ C_j W V / Σ W V, and where w/n interface particles of
    both phases are in reach (|grad_j| > 0) an anchor: X midway between the centroids of the w
    and of the n interface particles, weighted by |grad_j| tapered to zero over the outer
    fifth of the support (so that X moves continuously as particles enter and leave it), and
    n_theta = cos(theta) m + sin(theta) t, m the unit vector from the ghost to the Shepard
    centroid, t the unit part along the wall of Σ |grad_j| grad_j (an interface parallel to
    the wall keeps its normal). anchors[g] = [X, n_theta, 1] (row g = walls[t]), else
    anchors[g, 2 dim] = 0."""
    @numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
    def ghost_anchors(walls, nbr_start, nbr, x, nd, colour, grad, cos_t, sin_t, h, cut,
                      shepard, anchors):
        dim = x.shape[1]
        inv_h = 1.0 / h
        xb = np.empty(dim)
        xa = np.empty((2, dim))
        da = np.empty(2)
        gb = np.empty(dim)
        for t in range(walls.size):
            g = walls[t]
            wsum = 0.0
            dsum = 0.0
            cb = 0.0
            xb[:] = 0.0
            xa[:, :] = 0.0
            da[:] = 0.0
            gb[:] = 0.0
            for k in range(nbr_start[t], nbr_start[t + 1]):
                j = nbr[k]
                r2 = 0.0
                d2 = 0.0
                for a in range(dim):
                    r2 += (x[g, a] - x[j, a]) ** 2
                    d2 += grad[j, a] * grad[j, a]
                w = shape(math.sqrt(r2) * inv_h, kernel_id) / nd[j]
                wsum += w
                cb += w * colour[j]
                # tapered to zero at the support's edge: the anchor moves continuously as
                # interface particles enter and leave the ghost's reach
                q = math.sqrt(r2) / cut
                e = min(max((1.0 - q) * 5.0, 0.0), 1.0)  # 1 inside 0.8 of the support
                delta = math.sqrt(d2) * e * e * (3.0 - 2.0 * e)
                dsum += delta
                side = 1 if colour[j] > 0.5 else 0
                da[side] += delta
                for a in range(dim):
                    xb[a] += w * x[j, a]
                    xa[side, a] += delta * x[j, a]
                    gb[a] += delta * grad[j, a]
            anchors[g, 2 * dim] = 0.0
            if wsum == 0.0:
                shepard[t] = NO_COLOUR
                continue
            shepard[t] = cb / wsum
            if da[0] == 0.0 or da[1] == 0.0:
                continue
            m2 = 0.0
            for a in range(dim):
                xb[a] = xb[a] / wsum - x[g, a]  # x' - x_g, along m
                m2 += xb[a] * xb[a]
            if m2 == 0.0:
                continue
            inv_m = 1.0 / math.sqrt(m2)
            gm = 0.0
            for a in range(dim):
                xb[a] *= inv_m
                gm += gb[a] * xb[a]
            t2 = 0.0
            for a in range(dim):
                t2 += (gb[a] - gm * xb[a]) ** 2
            g2 = gm * gm + t2
            for a in range(dim):
                anchors[g, a] = 0.5 * (xa[0, a] / da[0] + xa[1, a] / da[1])
                if t2 > 1e-24 * g2:
                    anchors[g, dim + a] = (cos_t * xb[a]
                                           + sin_t * (gb[a] - gm * xb[a]) / math.sqrt(t2))
                else:  # an interface parallel to the wall keeps its own normal
                    anchors[g, dim + a] = (1.0 if gm > 0.0 else -1.0) * xb[a]
            anchors[g, 2 * dim] = 1.0
    return ghost_anchors


@numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def spread_anchors(walls, nbr_start, nbr, x, anchors, reach, out):
    """One sweep through the ghost layer (lists of wall neighbours): a wall target without an
    anchor of its own takes the nearest to it of its neighbours' anchors closer to it than
    `reach` (flag 2: inherited); reads `anchors`, writes `out` (rows of walls), so that the
    result does not depend on the order of the sweep or the ranks. The band continued at
    theta lies within k h / sin(theta) of its anchor: the reach keeps an anchor from
    spreading further, through a thin solid to its other face."""
    dim = x.shape[1]
    for t in range(walls.size):
        g = walls[t]
        for c in range(2 * dim + 1):
            out[g, c] = anchors[g, c]
        if anchors[g, 2 * dim] == 1.0:
            continue
        best = reach * reach
        if anchors[g, 2 * dim] > 0.0:
            best = 0.0
            for a in range(dim):
                best += (x[g, a] - anchors[g, a]) ** 2
        for k in range(nbr_start[t], nbr_start[t + 1]):
            j = nbr[k]
            if anchors[j, 2 * dim] == 0.0:
                continue
            r2 = 0.0
            for a in range(dim):
                r2 += (x[g, a] - anchors[j, a]) ** 2
            if r2 < best:
                best = r2
                for c in range(2 * dim):
                    out[g, c] = anchors[j, c]
                out[g, 2 * dim] = 2.0


@numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def colours_from_anchors(walls, x, anchors, shepard, ramp, out):
    """out[t]: the side of its anchor's line (X, n_theta) wall target t lies on (1 = n), a
    linear ramp over the signed distance from -ramp/2 to ramp/2 (ramp 0: a step), or, with no
    anchor, its Shepard colour rounded (a region of one phase), or NO_COLOUR."""
    dim = x.shape[1]
    for t in range(walls.size):
        g = walls[t]
        if shepard[t] == NO_COLOUR:
            out[t] = NO_COLOUR
        elif anchors[g, 2 * dim] > 0.0:
            level = 0.0
            for a in range(dim):
                level += (x[g, a] - anchors[g, a]) * anchors[g, dim + a]
            if ramp > 0.0:
                out[t] = min(max(0.5 + level / ramp, 0.0), 1.0)
            else:
                out[t] = 1.0 if level > 0.0 else 0.0
        else:
            out[t] = 1.0 if shepard[t] > 0.5 else 0.0


@per_kernel
def add_colour_differences(kernel_id):
    """out[t] += n_i Σ_j (C_j - C_i) / n_j^2 dW_ij/dr e_ij over the listed neighbours j of
    target i = targets[t] that have a colour (C_j >= 0) and, if only_walls, are wall ghosts
    (phase == solid): the difference form of (3.60) for the w/n pair with ghosts coloured.
    Targets with active[t] false are skipped (an empty `active`: none is)."""
    @numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
    def add_colour_differences(targets, nbr_start, nbr, x, nd, colour, phase, solid,
                               only_walls, active, h, alpha, out):
        dim = x.shape[1]
        inv_h = 1.0 / h
        norm = alpha / h ** (dim + 2)
        every = active.size == 0
        for t in range(targets.size):
            i = targets[t]
            ci = colour[i]
            if ci < 0.0 or not (every or active[t]):
                continue
            s0 = s1 = s2 = 0.0
            for k in range(nbr_start[t], nbr_start[t + 1]):
                j = nbr[k]
                if only_walls and phase[j] != solid:
                    continue
                cj = colour[j]
                if cj < 0.0 or cj == ci:
                    continue
                d0 = x[i, 0] - x[j, 0]
                d1 = x[i, 1] - x[j, 1]
                d2 = x[i, 2] - x[j, 2] if dim == 3 else 0.0
                w = (cj - ci) / (nd[j] * nd[j]) * norm * shape_derivative_over_q(
                    math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h, kernel_id)
                s0 += w * d0
                s1 += w * d1
                s2 += w * d2
            out[t, 0] += nd[i] * s0
            out[t, 1] += nd[i] * s1
            if dim == 3:
                out[t, 2] += nd[i] * s2
    return add_colour_differences


def band_stress(grad: np.ndarray, rows: np.ndarray, sigma: float, out: np.ndarray) -> None:
    """(3.61) of the one interface: out[rows[t]] = sigma (delta I - g g^T / delta), g =
    grad[t], packed as surface_stress.interfacial_stress, which computes it (a pair of phases
    0 | 1 with all rows in phase 0 and g in column 1)."""
    pair = np.zeros((grad.shape[0], 2, grad.shape[1]))
    pair[:, 1] = grad
    surface_stress.interfacial_stress(pair, rows, np.zeros(out.shape[0], dtype=np.int64),
                                      np.array([[0.0, sigma], [sigma, 0.0]]), out)


def young_angle(tension: np.ndarray, wetting: int, non_wetting: int, solid: int) -> float:
    """theta [rad] from Young's equation (2.86): cos theta = (sigma_ns - sigma_ws) / sigma_wn."""
    c = (tension[non_wetting, solid] - tension[wetting, solid]) / tension[wetting, non_wetting]
    if not -1.0 <= c <= 1.0:
        raise ValueError(f"Young's equation (2.86) has no angle for (sigma_ns - sigma_ws) / "
                         f"sigma_wn = {c:g}: the tensions must satisfy |sigma_ns - sigma_ws| "
                         f"<= sigma_wn")
    return math.acos(c)


class GhostColourStress:
    """The w/n interfacial stress (3.61) of fluid and wall ghosts with the ghosts coloured
    at Young's angle (module docstring), for one run's loops. `lists` has the attributes of a
    Neighbourhood that this reads (n_rows, phases, fluid_t, fluid_starts, nbr, wall_t,
    wall_starts, wall_wall_start, wall_wall); `refresh(*columns)` fills the halo rows of
    row arrays (a no-op where there is no halo)."""

    def __init__(self, key: LoopKey, sigma_wn: float, theta: float, h: float, alpha: float,
                 solid: int, ramp: float = 0.0) -> None:
        self.cut = next(k.support for k in KERNELS.values() if k.kernel_id == key.kernel_id) * h
        self.sigma = sigma_wn
        self.ramp = ramp
        self.cos_t, self.sin_t = math.cos(theta), math.sin(theta)
        self.h, self.alpha, self.solid = h, alpha, solid
        self._anchors = ghost_anchors.specialised(key)
        self._differences = add_colour_differences.specialised(key)
        # sweeps through the ghost layer: the band continued at theta reaches
        # k h |cot theta| along the wall from where the interface meets it
        self.sweeps = int(math.ceil(abs(self.cos_t) / max(self.sin_t, 1e-3))) + 1
        self.reach = 1.1 * self.cut / max(self.sin_t, 1e-3)

    def __call__(self, lists, xs: np.ndarray, nds: np.ndarray, g_wn: np.ndarray,
                 near_wall: np.ndarray, refresh: Callable[..., None]) -> np.ndarray:
        """Stress rows (n_rows, 3 or 6), owned rows filled, halo rows not refreshed; g_wn,
        the fluid targets' w/n colour gradients without the ghosts, gets the ghosts' part
        added in place for the targets near_wall marks (those with ghosts in reach)."""
        dim = xs.shape[1]
        h, alpha, solid = self.h, self.alpha, self.solid
        grad_rows = np.zeros((lists.n_rows, dim))
        grad_rows[lists.fluid_t] = g_wn
        refresh(grad_rows)
        colour = np.where(lists.phases == solid, NO_COLOUR, lists.phases.astype(float))
        walls = lists.wall_t
        shepard = np.empty(walls.size)
        anchors = np.zeros((lists.n_rows, 2 * dim + 1))
        self._anchors(walls, lists.wall_starts, lists.nbr, xs, nds, colour, grad_rows,
                      self.cos_t, self.sin_t, h, self.cut, shepard, anchors)
        spread = anchors.copy()
        for _ in range(self.sweeps):
            refresh(anchors)
            spread_anchors(walls, lists.wall_wall_start, lists.wall_wall, xs, anchors,
                           self.reach, spread)
            anchors, spread = spread, anchors
        ghosts = np.empty(walls.size)
        colours_from_anchors(walls, xs, anchors, shepard, self.ramp, ghosts)
        colour[walls] = ghosts
        refresh(colour)
        self._differences(lists.fluid_t, lists.fluid_starts, lists.nbr, xs, nds, colour,
                          lists.phases, solid, True, near_wall, h, alpha, g_wn)
        g_walls = np.zeros((lists.wall_t.size, dim))
        for start, nbr in ((lists.wall_starts, lists.nbr),
                           (lists.wall_wall_start, lists.wall_wall)):
            self._differences(lists.wall_t, start, nbr, xs, nds, colour, lists.phases, solid,
                              False, _EVERY, h, alpha, g_walls)
        stress = np.zeros((lists.n_rows, 3 if dim == 2 else 6))
        band_stress(g_wn, lists.fluid_t, self.sigma, stress)
        band_stress(g_walls, lists.wall_t, self.sigma, stress)
        return stress
