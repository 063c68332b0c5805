"""Smoothing kernels of §3.3: quintic B-spline and Wendland C4.

W(r, h) = alpha_n / h^n * W~(q) and dW/dr = alpha_n / h^(n+1) * dW~/dq with q = r / h.

- quintic (Schoenberg B-spline), support k = 3, h = 1.45 dx:
  W~(q) = (3-q)^5_+ - 6 (2-q)^5_+ + 15 (1-q)^5_+,
  alpha_1 = 1/120, alpha_2 = 7/(478 pi), alpha_3 = 1/(120 pi).
- Wendland C4, support k = 2, h = 1.7 dx:
  W~(q) = (1 - q/2)^6_+ (3 + 9 q + 35/4 q^2),
  alpha_2 = 3/(4 pi), alpha_3 = 165/(256 pi).
  (The 1D Wendland C4 is a different polynomial; only 2D and 3D are provided.)

Kernels are selected by a small integer. Pair loops are compiled once per kernel with that
integer a compile-time constant (`per_kernel`, `specialised_on`), so each kernel gets its own
loop: with a run-time id, LLVM turned the kernel switch into a select and evaluated both
polynomials (and the quintic's division) for every pair. The same closure mechanism fixes the
dimension and the run's viscosity and wall flags where a loop gains from them (`LoopKey`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

QUINTIC = 0
WENDLAND_C4 = 1

# Floating-point licences for the pair loops: reassociation, contraction, reciprocals. Not
# nnan/ninf, so NaN and Inf still propagate to the checks in the time loop. The same compiled
# loop on the same ordered inputs gives the same bits on every rank.
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}

_NAMES = {"quintic": QUINTIC, "wendland_c4": WENDLAND_C4}


@dataclass(frozen=True)
class KernelSpec:
    """What a kernel is, for the Python side: id for the numba loops, support, default h/dx."""

    name: str
    kernel_id: int
    support: float  # k: W vanishes for q >= k
    h_over_dx: float  # the thesis' default smoothing length in units of dx_0


KERNELS = {
    "quintic": KernelSpec("quintic", QUINTIC, 3.0, 1.45),
    "wendland_c4": KernelSpec("wendland_c4", WENDLAND_C4, 2.0, 1.7),
}


def kernel_spec(name: str) -> KernelSpec:
    try:
        return KERNELS[name]
    except KeyError:
        raise ValueError(
            f"unknown kernel {name!r}; choose one of {sorted(KERNELS)}"
        ) from None


@dataclass(frozen=True)
class LoopKey:
    """What a pair loop may be specialised to at compile time: the kernel, the dimension,
    whether every fluid of the run has one viscosity (then mu_ij = mu_i for every pair, no
    harmonic mean (3.59)), and whether the run has wall particles at all. The general loop
    (two viscosities, walls) is right for every run; the others drop work a run cannot need."""

    kernel_id: int
    dim: int
    uniform_viscosity: bool = False
    walls: bool = True

    def __post_init__(self) -> None:
        if self.kernel_id not in (QUINTIC, WENDLAND_C4):
            raise ValueError(f"unknown kernel id {self.kernel_id}")
        if self.dim not in (2, 3):
            raise ValueError(f"pair loops are compiled for 2 or 3 dimensions, not {self.dim}")


FLAGS = ("dim", "uniform_viscosity", "walls")


class Specialised:
    """A pair loop compiled once per specialisation: `specialised(key)` returns the jitted
    loop that `make(kernel_id, **flags)` builds, where flags are the LoopKey fields this loop
    declared (`specialised_on`); they are closure constants and so compile-time constants
    inside it (numba caches each variant, keyed by the closure's values). Keys that differ
    only in flags the loop does not use share one compiled loop. The one way the pair loops
    of `physics/` are specialised."""

    def __init__(self, make: Callable[..., Callable], flags: tuple[str, ...]) -> None:
        unknown = set(flags) - set(FLAGS)
        if unknown:
            raise ValueError(f"unknown loop flags {sorted(unknown)}; choose from {FLAGS}")
        self._make = make
        self._flags = flags
        self._loops: dict[tuple, Callable] = {}
        self.__doc__ = make.__doc__

    def specialised(self, key: LoopKey) -> Callable:
        flags = {name: getattr(key, name) for name in self._flags}
        used = (key.kernel_id, *flags.values())
        if used not in self._loops:
            self._loops[used] = self._make(key.kernel_id, **flags)
        return self._loops[used]


def specialised_on(*flags: str) -> Callable[[Callable[..., Callable]], Specialised]:
    """Decorator of a factory `make(kernel_id, **flags) -> jitted loop`, flags among FLAGS;
    see Specialised."""
    return lambda make: Specialised(make, flags)


per_kernel = specialised_on()  # a loop specialised to the kernel alone


def normalisation(kernel_id: int, dim: int) -> float:
    """alpha_n of §3.3."""
    if kernel_id == QUINTIC:
        return {1: 1.0 / 120.0, 2: 7.0 / (478.0 * math.pi), 3: 1.0 / (120.0 * math.pi)}[dim]
    if kernel_id == WENDLAND_C4:
        if dim == 1:
            raise ValueError("the Wendland C4 kernel is defined here for 2D and 3D only")
        return {2: 3.0 / (4.0 * math.pi), 3: 165.0 / (256.0 * math.pi)}[dim]
    raise ValueError(f"unknown kernel id {kernel_id}")


# The shape functions are branch-free: neighbour lists carry a skin, so about one pair in ten
# lies beyond the support in an unpredictable pattern, and a mispredicted branch per such pair
# cost a third of the pair loop's time. max(k - q, 0) makes those pairs add exactly zero.


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def shape(q: float, kernel_id: int) -> float:
    """Dimensionless W~(q)."""
    if kernel_id == QUINTIC:
        t3 = max(3.0 - q, 0.0)
        t2 = max(2.0 - q, 0.0)
        t1 = max(1.0 - q, 0.0)
        t3_2, t2_2, t1_2 = t3 * t3, t2 * t2, t1 * t1
        return t3_2 * t3_2 * t3 - 6.0 * t2_2 * t2_2 * t2 + 15.0 * t1_2 * t1_2 * t1
    s = max(1.0 - 0.5 * q, 0.0)
    s2 = s * s
    return s2 * s2 * s2 * (3.0 + 9.0 * q + 8.75 * q * q)


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def shape_derivative(q: float, kernel_id: int) -> float:
    """dW~/dq."""
    if kernel_id == QUINTIC:
        t3 = max(3.0 - q, 0.0)
        t2 = max(2.0 - q, 0.0)
        t1 = max(1.0 - q, 0.0)
        t3_2, t2_2, t1_2 = t3 * t3, t2 * t2, t1 * t1
        return -5.0 * t3_2 * t3_2 + 30.0 * t2_2 * t2_2 - 75.0 * t1_2 * t1_2
    s = max(1.0 - 0.5 * q, 0.0)
    s2 = s * s
    # d/dq [s^6 (3 + 9q + 35/4 q^2)] simplifies to -7 q (2 + 5 q) s^5
    return -7.0 * q * (2.0 + 5.0 * q) * s2 * s2 * s


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def shape_derivative_over_q(q: float, kernel_id: int) -> float:
    """(dW~/dq) / q: what the pair forces need (grad W = dW/dr (x_i - x_j) / r).
    For Wendland C4 it is the polynomial -7 (2 + 5 q) s^5, with no division at all.

    The quintic's quotient tends to -120 as q -> 0, but 0 / 0 at q = 0 is NaN: two particles
    on the same spot (the quintic's pairing instability merges pairs completely, or mirror
    twins meet on a symmetry plane) would turn every pair sum they enter into NaN. Below
    q = 1e-6 the quotient is taken at 1e-6, which is the limit to 1e-10 (it is
    -120 + 120 q^2 - 50 q^3 for q < 1)."""
    if kernel_id == QUINTIC:
        q = max(q, 1e-6)
        return shape_derivative(q, kernel_id) / q
    s = max(1.0 - 0.5 * q, 0.0)
    s2 = s * s
    return -7.0 * (2.0 + 5.0 * q) * s2 * s2 * s


@numba.njit(cache=True, error_model="numpy")
def kernel_values(r: np.ndarray, h: float, kernel_id: int, alpha: float, dim: int) -> np.ndarray:
    """W(r, h) for an array of distances (tests and diagnostics; pair loops inline shape())."""
    out = np.empty_like(r)
    norm = alpha / h**dim
    for i in range(r.size):
        out[i] = norm * shape(r[i] / h, kernel_id)
    return out


@numba.njit(cache=True, error_model="numpy")
def kernel_derivatives(
    r: np.ndarray, h: float, kernel_id: int, alpha: float, dim: int
) -> np.ndarray:
    """dW/dr for an array of distances."""
    out = np.empty_like(r)
    norm = alpha / h ** (dim + 1)
    for i in range(r.size):
        out[i] = norm * shape_derivative(r[i] / h, kernel_id)
    return out
