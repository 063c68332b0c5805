"""The particles a rank owns: flat NumPy arrays, one row per particle (structure of arrays)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dsph.kinds import FLUID, WALL

__all__ = ["CARRIED_FIELDS", "FLUID", "WALL", "FLOAT_FIELDS", "INT_FIELDS", "Particles"]

# per-particle float fields and their widths in units of dim ("d") or scalars (1)
FLOAT_FIELDS: dict[str, str | int] = {
    "x": "d",  # position
    "u": "d",  # velocity (zero for fixed walls; a piston's constant wall_u)
    "m": 1,  # mass m = rho_0 dx^d
    "rho0": 1,  # rest density
    "mu": 1,  # dynamic viscosity
    "c2": 1,  # squared numerical sound speed (3.68)
    "wall_u": "d",  # velocity of the wall surface a ghost represents (3.48)
    "x_ref": "d",  # position when the neighbour lists were last built (Verlet bookkeeping)
    "acc": "d",  # acceleration of the last evaluation, carried into the next step (KDK)
    "shift": "d",  # transport-velocity shift of that evaluation, likewise
}
# fields an integrator carries from step to step: absent from older checkpoints (read as zero,
# and the integrator then evaluates them afresh)
CARRIED_FIELDS = ("acc", "shift")
INT_FIELDS = ("id", "kind", "phase")


def _width(spec: str | int, dim: int) -> int:
    return dim if spec == "d" else int(spec)


@dataclass
class Particles:
    """Owned particles of one rank. Float fields are float64, integer fields int64."""

    dim: int
    arrays: dict[str, np.ndarray]

    @classmethod
    def empty(cls, dim: int, n: int = 0) -> Particles:
        arrays: dict[str, np.ndarray] = {}
        for name, spec in FLOAT_FIELDS.items():
            w = _width(spec, dim)
            arrays[name] = np.zeros((n, w) if spec == "d" else n)
        for name in INT_FIELDS:
            arrays[name] = np.zeros(n, dtype=np.int64)
        return cls(dim, arrays)

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["arrays"][name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def n(self) -> int:
        return int(self.arrays["id"].size)

    def pack(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows idx as one float64 block and one int64 block (for sending)."""
        floats = np.concatenate(
            [self.arrays[k][idx].reshape(len(idx), _width(spec, self.dim))
             for k, spec in FLOAT_FIELDS.items()], axis=1
        )
        ints = np.stack([self.arrays[k][idx] for k in INT_FIELDS], axis=1)
        return np.ascontiguousarray(floats), np.ascontiguousarray(ints)

    @classmethod
    def unpack(cls, dim: int, floats: np.ndarray, ints: np.ndarray) -> Particles:
        arrays: dict[str, np.ndarray] = {}
        col = 0
        for name, spec in FLOAT_FIELDS.items():
            w = _width(spec, dim)
            block = floats[:, col:col + w]
            arrays[name] = np.ascontiguousarray(block if spec == "d" else block[:, 0])
            col += w
        for c, name in enumerate(INT_FIELDS):
            arrays[name] = np.ascontiguousarray(ints[:, c])
        return cls(dim, arrays)

    def keep(self, mask: np.ndarray) -> None:
        for k in self.arrays:
            self.arrays[k] = np.ascontiguousarray(self.arrays[k][mask])

    def extend(self, other: Particles) -> None:
        for k in self.arrays:
            self.arrays[k] = np.concatenate([self.arrays[k], other.arrays[k]])

    def reorder(self, order: np.ndarray) -> None:
        for k in self.arrays:
            self.arrays[k] = np.ascontiguousarray(self.arrays[k][order])

    def check(self) -> None:
        """Shapes and dtypes agree (cheap; called after building and migrating)."""
        n = self.n
        for name, spec in FLOAT_FIELDS.items():
            a = self.arrays[name]
            want = (n, self.dim) if spec == "d" else (n,)
            assert a.shape == want and a.dtype == np.float64, (name, a.shape, want)
