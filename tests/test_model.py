"""The numeric model equals the lecture's forms, its own Jacobian and an energy balance."""

import math

import control
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import pendlab
from pendlab import PRESETS, Params, derivation, model

RNG = np.random.default_rng(20261213)


def lecture_dynamics(x, u, p):
    """(11), typed from the handout, one state at a time with plain floats."""
    _, v, phi, omega = x
    q = 4 * (p.M + p.m) - 3 * p.m * math.cos(phi) ** 2
    return np.array(
        [
            v,
            (
                4 * p.m * p.l * math.sin(phi) * omega**2
                - 1.5 * p.m * p.g * math.sin(2 * phi)
                - 4 * p.b * v
            )
            / q
            + 4 * u / q,
            omega,
            3
            / (p.l * q)
            * (
                -(p.m * p.l / 2) * math.sin(2 * phi) * omega**2
                + (p.M + p.m) * p.g * math.sin(phi)
                + p.b * math.cos(phi) * v
            )
            - 3 * math.cos(phi) / (p.l * q) * u,
        ]
    )


def random_params(n):
    for _ in range(n):
        yield Params(
            M=RNG.uniform(0.1, 5),
            m=RNG.uniform(0.05, 12),
            l=RNG.uniform(0.1, 2),
            g=RNG.uniform(1, 20),
            b=RNG.uniform(0, 15),
        )


ALL_PARAMS = [*PRESETS.values(), *random_params(5)]


def random_states(n):
    return np.vstack(
        [
            RNG.uniform(-2, 2, n),
            RNG.uniform(-3, 3, n),
            RNG.uniform(-2 * np.pi, 2 * np.pi, n),
            RNG.uniform(-5, 5, n),
        ]
    )


@pytest.mark.parametrize("p", ALL_PARAMS)
def test_dynamics_equals_lecture_eq_11(p):
    X = random_states(20)
    U = RNG.uniform(-20, 20, 20)
    for x, u in zip(X.T, U, strict=True):
        np.testing.assert_allclose(
            model.dynamics(x, u, p), lecture_dynamics(x, u, p), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(
            model.f(x, p) + model.g(x, p) * u, lecture_dynamics(x, u, p), rtol=1e-12, atol=1e-12
        )


@pytest.mark.parametrize("p", ALL_PARAMS)
def test_dynamics_equals_sympy_derivation(p):
    s = derivation.symbols()
    f, g = derivation.state_space().explicit()
    rhs = f + g * s.F
    values = {s.M: p.M, s.m: p.m, s.l: p.l, s.g: p.g, s.b: p.b}
    numeric = sp.lambdify([s.r, s.v, s.phi, s.omega, s.F], rhs.subs(values), "numpy")
    X = random_states(10)
    U = RNG.uniform(-20, 20, 10)
    for x, u in zip(X.T, U, strict=True):
        expected = np.asarray(numeric(*x, u), dtype=float).ravel()
        np.testing.assert_allclose(model.dynamics(x, u, p), expected, rtol=1e-12, atol=1e-12)


def test_vectorised_call_equals_column_by_column():
    p = PRESETS["C"]
    X = random_states(50)
    U = RNG.uniform(-10, 10, 50)
    batch = model.dynamics(X, U, p)
    assert batch.shape == X.shape
    # One state goes through the plain-float kernel, a batch through the array form of f and g:
    # the two agree to rounding.
    columns = np.column_stack([model.dynamics(x, u, p) for x, u in zip(X.T, U, strict=True)])
    np.testing.assert_allclose(batch, columns, rtol=1e-13, atol=1e-12)
    # A scalar input applies to every column.
    np.testing.assert_allclose(
        model.dynamics(X, 2.5, p),
        np.column_stack([model.dynamics(x, 2.5, p) for x in X.T]),
        rtol=1e-13,
        atol=1e-12,
    )
    assert model.f(X, p).shape == X.shape
    assert model.g(X, p).shape == X.shape
    assert model.f(X[:, 0], p).shape == (4,)


def finite_difference_jacobian(fun, x0, eps=1e-6):
    n = x0.size
    J = np.zeros((4, n))
    for k in range(n):
        step = np.zeros(n)
        step[k] = eps
        J[:, k] = (fun(x0 + step) - fun(x0 - step)) / (2 * eps)
    return J


@pytest.mark.parametrize("at", ["upright", "hanging"])
@pytest.mark.parametrize("p", ALL_PARAMS)
def test_linearize_equals_finite_difference_jacobian(p, at):
    sys = model.linearize(p, at)
    x_star = model.equilibrium(at)
    A = finite_difference_jacobian(lambda x: model.dynamics(x, 0.0, p), x_star)
    B = finite_difference_jacobian(lambda u: model.dynamics(x_star, u[0], p), np.zeros(1))
    np.testing.assert_allclose(sys.A, A, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(sys.B, B, rtol=1e-7, atol=1e-7)
    np.testing.assert_array_equal(sys.C, [[1, 0, 0, 0], [0, 0, 1, 0]])
    np.testing.assert_array_equal(sys.D, np.zeros((2, 1)))


@pytest.mark.parametrize("at", ["upright", "hanging"])
@pytest.mark.parametrize("p", ALL_PARAMS)
def test_linearize_equals_symbolic_jacobian(p, at):
    s = derivation.symbols()
    lin = derivation.linearization(at)
    values = {s.M: p.M, s.m: p.m, s.l: p.l, s.g: p.g, s.b: p.b}
    sys = model.linearize(p, at)
    np.testing.assert_allclose(sys.A, np.array(lin.A.subs(values), dtype=float), rtol=1e-13)
    np.testing.assert_allclose(sys.B, np.array(lin.B.subs(values), dtype=float), rtol=1e-13)


def test_linearize_names_states_inputs_outputs():
    sys = model.linearize("A")
    assert isinstance(sys, control.StateSpace)
    assert sys.state_labels == ["r", "v", "phi", "omega"]
    assert sys.input_labels == ["F"]
    assert sys.output_labels == ["r", "phi"]


def test_equilibria_are_equilibria():
    np.testing.assert_array_equal(model.equilibrium("upright"), [0, 0, 0, 0])
    np.testing.assert_array_equal(model.equilibrium("hanging"), [0, 0, np.pi, 0])
    for p in ALL_PARAMS:
        for at in ("upright", "hanging"):
            np.testing.assert_allclose(model.dynamics(model.equilibrium(at), 0.0, p), 0, atol=1e-14)


def energy_drift(p, x0, t_final=10.0):
    sol = solve_ivp(
        lambda t, x: model.dynamics(x, 0.0, p),
        (0, t_final),
        x0,
        rtol=1e-12,
        atol=1e-12,
        method="DOP853",
        dense_output=False,
        t_eval=np.linspace(0, t_final, 201),
    )
    assert sol.success
    e = model.energy(sol.y, p)
    return e, sol


def test_frictionless_model_conserves_energy():
    p = PRESETS["A"]
    x0 = np.array([0.0, 0.3, 2.5, -1.0])  # a large swing through the bottom and back
    e, _ = energy_drift(p, x0)
    scale = abs(e[0]) + p.m * p.g * p.l
    assert np.max(np.abs(e - e[0])) / scale < 1e-8


@pytest.mark.parametrize("name", ["B", "C"])
def test_friction_dissipates_energy(name):
    p = PRESETS[name]
    x0 = np.array([0.0, 0.5, 2.5, 1.0])
    e, sol = energy_drift(p, x0, t_final=5.0)
    assert np.all(np.diff(e) <= 1e-9)
    assert e[-1] < e[0] - 1e-3

    # The balance itself, dE/dt = −b v²: integrate b v² alongside the state.
    def augmented(t, z):
        return np.append(model.dynamics(z[:4], 0.0, p), p.b * z[1] ** 2)

    sol = solve_ivp(
        augmented, (0, 5.0), np.append(x0, 0.0), rtol=1e-12, atol=1e-12, method="DOP853"
    )
    lost = model.energy(x0, p) - model.energy(sol.y[:4, -1], p)
    assert lost == pytest.approx(sol.y[4, -1], rel=1e-8)


@pytest.mark.parametrize("p", ALL_PARAMS)
def test_upright_unstable_hanging_stable_controllable_observable(p):
    upright = model.linearize(p, "upright")
    hanging = model.linearize(p, "hanging")
    assert np.sum(np.linalg.eigvals(upright.A).real > 1e-9) == 1
    assert np.sum(np.linalg.eigvals(hanging.A).real > 1e-9) == 0
    for sys in (upright, hanging):
        assert np.linalg.matrix_rank(control.ctrb(sys.A, sys.B)) == 4
        assert np.linalg.matrix_rank(control.obsv(sys.A, sys.C)) == 4


def test_nlsys_matches_dynamics():
    sys = model.nlsys("B")
    x = np.array([0.1, -0.2, 0.3, 0.4])
    np.testing.assert_allclose(sys._rhs(0.0, x, np.array([1.5])), model.dynamics(x, 1.5, "B"))
    np.testing.assert_allclose(sys._out(0.0, x, np.array([1.5])), [0.1, 0.3])
    assert sys.state_labels == ["r", "v", "phi", "omega"]


def test_package_exports():
    assert pendlab.linearize is model.linearize
    assert set(PRESETS) == {"A", "B", "C"}


# -- validation ---------------------------------------------------------------------------------


def test_presets_are_the_lecture_configurations():
    assert PRESETS["A"] == Params(M=0.5, m=0.2, l=1, g=9.8, b=0)
    assert PRESETS["B"] == Params(M=0.5, m=0.2, l=1, g=9.8, b=10)
    assert PRESETS["C"] == Params(M=0.5, m=10, l=1, g=9.8, b=10)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"M": 0}, r"Params\.M must be > 0, got 0\.0"),
        ({"m": -1}, r"Params\.m must be > 0, got -1\.0"),
        ({"l": float("nan")}, r"Params\.l must be finite, got nan"),
        ({"g": float("inf")}, r"Params\.g must be finite, got inf"),
        ({"g": 0}, r"Params\.g must be > 0"),
        ({"b": -0.1}, r"Params\.b \(friction\) must be >= 0, got -0\.1"),
    ],
)
def test_params_rejects_impossible_values(kwargs, message):
    values = {"M": 0.5, "m": 0.2, "l": 1.0} | kwargs
    with pytest.raises(ValueError, match=message):
        Params(**values)


@pytest.mark.parametrize("bad", ["1.0", None, True, 1 + 2j])
def test_params_rejects_non_numbers(bad):
    with pytest.raises(ValueError, match=r"Params\.M must be a real number"):
        Params(M=bad, m=0.2, l=1.0)


def test_params_is_frozen_and_accepts_numpy_scalars():
    p = Params(M=np.float64(0.5), m=np.int64(1), l=1)
    assert p.m == 1.0
    assert type(p.m) is float
    with pytest.raises(AttributeError):
        p.M = 2.0  # type: ignore[misc]


def test_as_params():
    assert pendlab.as_params("b") is PRESETS["B"]
    with pytest.raises(ValueError, match=r"unknown preset 'D'; expected one of 'A', 'B', 'C'"):
        pendlab.as_params("D")
    with pytest.raises(TypeError, match=r"expected a pendlab\.Params or a preset name"):
        pendlab.as_params({"M": 1})


@pytest.mark.parametrize("shape", [(3,), (5,), (4, 2, 2), (2, 4), ()])
def test_wrong_state_shape_is_rejected(shape):
    x = np.zeros(shape)
    with pytest.raises(ValueError, match=r"x must have shape \(4,\) or \(4, N\).*got shape"):
        model.dynamics(x, 0.0, "A")
    with pytest.raises(ValueError, match=r"x must have shape"):
        model.f(x, "A")


def test_wrong_input_shape_is_rejected():
    with pytest.raises(ValueError, match=r"u must be a scalar or shape \(3,\).*got shape \(2,\)"):
        model.dynamics(np.zeros((4, 3)), np.zeros(2), "A")
    with pytest.raises(ValueError, match=r"u must be a scalar for x of shape \(4,\)"):
        model.dynamics(np.zeros(4), np.zeros(3), "A")


def test_unknown_equilibrium_lists_both_names():
    with pytest.raises(ValueError, match=r"unknown equilibrium 'down'; expected 'upright' or"):
        model.equilibrium("down")
    with pytest.raises(ValueError, match=r"expected 'upright' or 'hanging'"):
        model.linearize("A", at="down")


def test_frictionless_linearization_has_no_negative_zero():
    A = model.linearize("A").A
    assert not np.any(np.signbit(A) & (A == 0))
