"""The generated kernel: current with the derivation, and equal to it point by point."""

import math

import numpy as np
import pytest
import sympy as sp

from pendlab import codegen, derivation, kernel, model
from pendlab.params import PRESETS, Params

RNG = np.random.default_rng(7)
PARAMS = [*PRESETS.values(), Params(M=2.3, m=0.4, l=0.7, g=9.81, b=0.35)]


def random_states(n):
    return np.stack(
        [
            RNG.uniform(-1, 1, n),
            RNG.uniform(-3, 3, n),
            RNG.uniform(-math.pi, math.pi, n),
            RNG.uniform(-6, 6, n),
        ]
    )


def test_the_checked_in_kernel_is_what_the_derivation_generates():
    # `python -m pendlab.codegen` rewrites the file; this fails until it has been run.
    assert codegen.kernel_source() == codegen.KERNEL_PATH.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def derived():
    """f and g of the derivation as numpy functions of (M, m, l, g, b, v, φ, ω)."""
    s = derivation.symbols()
    f, g = derivation.state_space().explicit()
    args = (s.M, s.m, s.l, s.g, s.b, s.v, s.phi, s.omega)
    return sp.lambdify(args, f, "numpy"), sp.lambdify(args, g, "numpy")


@pytest.mark.parametrize("p", PARAMS)
def test_rates_equal_the_derivation_at_random_states(derived, p):
    f_sym, g_sym = derived
    X = random_states(50)
    u = RNG.uniform(-20, 20, 50)
    c = model.coefficients(p)
    for x, force in zip(X.T, u, strict=True):
        args = (p.M, p.m, p.l, p.g, p.b, x[1], x[2], x[3])
        expected = (np.asarray(f_sym(*args)) + np.asarray(g_sym(*args)) * force).ravel()
        actual = kernel.rates(c, float(x[1]), float(x[2]), float(x[3]), float(force))
        np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-12)
    # The same text on arrays, as the batch integrator calls it.
    batch = np.stack(kernel.rates(c, X[1], X[2], X[3], u, np.sin, np.cos))
    single = [kernel.rates(c, *x[1:].tolist(), force) for x, force in zip(X.T, u, strict=True)]
    np.testing.assert_allclose(batch, np.array(single).T, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("p", PARAMS)
def test_model_f_and_g_equal_the_derivation(derived, p):
    f_sym, g_sym = derived
    X = random_states(20)
    for x in X.T:
        args = (p.M, p.m, p.l, p.g, p.b, x[1], x[2], x[3])
        np.testing.assert_allclose(model.f(x, p), np.ravel(f_sym(*args)), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(model.g(x, p), np.ravel(g_sym(*args)), rtol=1e-12, atol=1e-12)
    # Columns at once, as the batch forms compute them.
    np.testing.assert_allclose(model.f(X, p), np.array([model.f(x, p) for x in X.T]).T)
    np.testing.assert_allclose(model.g(X, p), np.array([model.g(x, p) for x in X.T]).T)


@pytest.mark.parametrize("at", ["upright", "hanging"])
@pytest.mark.parametrize("p", PARAMS)
def test_linear_matrices_are_the_jacobian_of_the_rates(p, at):
    # An independent form: central differences of the kernel's own right-hand side.
    A, B = model.linear_matrices(p, at)
    c = model.coefficients(p)
    x_star = model.equilibrium(at)
    h = 1e-6

    def rates(x, u):
        return np.array(kernel.rates(c, x[1], x[2], x[3], u))

    jac = np.column_stack(
        [(rates(x_star + h * e, 0.0) - rates(x_star - h * e, 0.0)) / (2 * h) for e in np.eye(4)]
    )
    np.testing.assert_allclose(A, jac, atol=1e-7)
    np.testing.assert_allclose(B[:, 0], (rates(x_star, h) - rates(x_star, -h)) / (2 * h), atol=1e-7)


@pytest.mark.parametrize("p", PARAMS)
def test_energy_balance_along_the_rates(p):
    # dE/dt = F v − b v²: the energy's gradient against the kernel's ẋ, by central differences.
    c = model.coefficients(p)
    h = 1e-6
    for x in random_states(20).T:
        force = float(RNG.uniform(-10, 10))
        xdot = np.array(kernel.rates(c, x[1], x[2], x[3], force))

        def energy(y):
            return kernel.energy(p.M, p.m, p.l, p.g, y[1], y[2], y[3])

        grad = np.array([(energy(x + h * e) - energy(x - h * e)) / (2 * h) for e in np.eye(4)])
        assert grad @ xdot == pytest.approx(force * x[1] - p.b * x[1] ** 2, abs=1e-6)
