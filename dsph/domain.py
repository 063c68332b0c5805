"""The simulation box: extent along each axis and which axes are periodic."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Domain:
    """Axis-aligned box [lo, hi). Along a periodic axis hi - lo is the period; along a walled
    axis [lo, hi) must contain every particle, wall ghosts included."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    periodic: tuple[bool, ...]

    @property
    def dim(self) -> int:
        return len(self.lo)

    @property
    def length(self) -> np.ndarray:
        return np.asarray(self.hi) - np.asarray(self.lo)

    def wrap(self, x: np.ndarray) -> None:
        """Bring positions that left through a periodic face back in, in place.

        Only particles outside are touched (x ± L), so positions inside keep every bit."""
        for a in range(self.dim):
            if not self.periodic[a]:
                continue
            lo, hi = self.lo[a], self.hi[a]
            length = hi - lo
            col = x[:, a]
            above = col >= hi
            col[above] -= length
            below = col < lo
            col[below] += length

    def outside(self, x: np.ndarray) -> np.ndarray:
        """Mask of positions outside the box along a walled axis (escaped particles)."""
        bad = np.zeros(len(x), dtype=bool)
        for a in range(self.dim):
            if not self.periodic[a]:
                bad |= (x[:, a] < self.lo[a]) | (x[:, a] >= self.hi[a])
        return bad
