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
