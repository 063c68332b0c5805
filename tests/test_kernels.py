"""Kernel normalisation (§3.3) and derivative properties against quadrature and finite
differences."""

import math

import numpy as np
import pytest
from scipy import integrate

from dsph.physics.kernels import (
    KERNELS,
    kernel_derivatives,
    kernel_values,
    normalisation,
)

CASES = [(name, dim) for name in KERNELS for dim in (2, 3)]


@pytest.mark.parametrize("name,dim", CASES)
def test_normalisation_integrates_to_one(name, dim):
    spec = KERNELS[name]
    h = 0.37
    alpha = normalisation(spec.kernel_id, dim)
    shell = 2 * math.pi if dim == 2 else 4 * math.pi

    def integrand(r):
        return kernel_values(np.array([r]), h, spec.kernel_id, alpha, dim)[0] * shell * r ** (
            dim - 1)

    total, _ = integrate.quad(integrand, 0, spec.support * h, points=[h, 2 * h],
                              epsabs=1e-13, epsrel=1e-13, limit=200)
    assert abs(total - 1.0) < 1e-6


@pytest.mark.parametrize("name,dim", CASES)
def test_derivative_matches_finite_difference_and_vanishes_outside(name, dim):
    spec = KERNELS[name]
    h = 1.3
    alpha = normalisation(spec.kernel_id, dim)
    r = np.linspace(0.01, spec.support * h - 0.01, 97)
    eps = 1e-6
    fd = (kernel_values(r + eps, h, spec.kernel_id, alpha, dim)
          - kernel_values(r - eps, h, spec.kernel_id, alpha, dim)) / (2 * eps)
    dw = kernel_derivatives(r, h, spec.kernel_id, alpha, dim)
    assert np.allclose(dw, fd, rtol=1e-6, atol=1e-9)
    assert np.all(dw < 0)  # monotone bell shape inside the support
    outside = np.array([spec.support * h, spec.support * h * 1.5])
    assert np.all(kernel_values(outside, h, spec.kernel_id, alpha, dim) == 0)
    assert np.all(kernel_derivatives(outside, h, spec.kernel_id, alpha, dim) == 0)
    assert kernel_derivatives(np.array([0.0]), h, spec.kernel_id, alpha, dim)[0] == 0


@pytest.mark.parametrize("name,dim", CASES)
def test_gradient_is_odd(name, dim):
    """grad W(x) = dW/dr x/r, so grad W(-x) = -grad W(x) exactly."""
    spec = KERNELS[name]
    alpha = normalisation(spec.kernel_id, dim)
    rng = np.random.default_rng(4)
    x = rng.uniform(-2, 2, size=(50, dim))
    r = np.linalg.norm(x, axis=1)
    dw = kernel_derivatives(r, 1.0, spec.kernel_id, alpha, dim)
    grad = dw[:, None] * x / r[:, None]
    grad_neg = kernel_derivatives(np.linalg.norm(-x, axis=1), 1.0, spec.kernel_id, alpha,
                                  dim)[:, None] * (-x) / r[:, None]
    assert np.array_equal(grad_neg, -grad)
    assert np.any(grad != 0)


def test_unknown_kernel_is_refused():
    from dsph.physics.kernels import kernel_spec

    with pytest.raises(ValueError, match="unknown kernel 'cubic'"):
        kernel_spec("cubic")


def test_derivative_over_q_is_finite_and_the_limit_at_coincident_particles():
    """Two particles on one spot (the quintic's pairing instability merges pairs) must add a
    finite zero, not 0/0, to every pair sum: (dW~/dq)/q is -120 + 120 q^2 - 50 q^3 for the
    quintic below q = 1 and -7 (2 + 5 q) (1 - q/2)^5 for Wendland C4, down to q = 0."""
    from dsph.physics.kernels import shape_derivative_over_q

    q = np.array([0.0, 1e-12, 1e-7, 1e-3, 0.3, 0.9])
    exact = {"quintic": -120 + 120 * q**2 - 50 * q**3,
             "wendland_c4": -7 * (2 + 5 * q) * (1 - q / 2) ** 5}
    for name, spec in KERNELS.items():
        got = np.array([shape_derivative_over_q(v, spec.kernel_id) for v in q])
        assert np.all(np.isfinite(got))
        assert np.allclose(got, exact[name], rtol=1e-8), name
