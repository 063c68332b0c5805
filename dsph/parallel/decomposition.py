"""Slab decomposition: rank r owns the particles with bounds[r] <= x[axis] < bounds[r+1]."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dsph.domain import Domain


class DecompositionError(ValueError):
    """The requested rank count or slab layout cannot work for this domain."""


@dataclass
class Slabs:
    axis: int
    bounds: np.ndarray  # (nranks + 1,), increasing

    @property
    def nranks(self) -> int:
        return len(self.bounds) - 1

    def owner(self, coord: np.ndarray) -> np.ndarray:
        """Rank owning each coordinate along the slab axis (inside [bounds[0], bounds[-1]))."""
        return np.searchsorted(self.bounds, coord, side="right") - 1

    def slab(self, rank: int) -> tuple[float, float]:
        return float(self.bounds[rank]), float(self.bounds[rank + 1])


def equal_slabs(domain: Domain, axis: int, nranks: int, dx: float, min_width: float) -> Slabs:
    """Slabs of (nearly) equal width whose faces fall between lattice columns (multiples of dx
    from the box origin), each at least `min_width` wide."""
    lo, hi = domain.lo[axis], domain.hi[axis]
    columns = int(round((hi - lo) / dx))

    def cut(n: int) -> np.ndarray:
        cuts = [round(r * columns / n) for r in range(n + 1)]
        b = np.array([lo + c * dx for c in cuts], dtype=float)
        b[-1] = hi
        return b

    def fits(b: np.ndarray) -> bool:
        return float(np.min(np.diff(b))) >= min_width * (1 - 1e-12)

    bounds = cut(nranks)
    if not fits(bounds):
        narrowest = float(np.min(np.diff(bounds)))
        most = max([n for n in range(1, nranks) if fits(cut(n))], default=1)
        raise DecompositionError(
            f"{nranks} ranks cut axis {axis} ({hi - lo:g} m, {columns} particle columns) into "
            f"slabs {narrowest:g} m wide, narrower than the kernel support k h = {min_width:g} m; "
            f"run on at most {most} rank(s), or cut along a longer axis with parallel.axis"
        )
    return Slabs(axis=axis, bounds=bounds)
