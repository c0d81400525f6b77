"""The symbolic derivation equals the lecture's printed equations, typed out here independently."""

import pytest
import sympy as sp
from sympy import cos, sin

from pendlab import derivation


@pytest.fixture(scope="module")
def s():
    return derivation.symbols()


def is_zero(expr) -> bool:
    return sp.simplify(sp.expand_trig(sp.expand(expr))) == 0


def test_equations_of_motion_are_eq_10_with_friction(s):
    eom = derivation.equations_of_motion()
    t = s.t
    r, phi = eom.r, eom.phi
    rd, rdd = r.diff(t), r.diff(t, 2)
    phid, phidd = phi.diff(t), phi.diff(t, 2)
    M, m, l, g, b, F = s.M, s.m, s.l, s.g, s.b, s.F
    # (10), with the cart's viscous friction moved to the right-hand side.
    printed = [
        (M + m) * rdd + m * l * phidd * cos(phi) - m * l * phid**2 * sin(phi) - (F - b * rd),
        m * l * rdd * cos(phi) + sp.Rational(4, 3) * m * l**2 * phidd - m * g * l * sin(phi),
    ]
    for equation, expected in zip(eom.equations, printed, strict=True):
        assert is_zero(equation.lhs - equation.rhs - expected)
    # At b = 0 they are the handout's (10) exactly as printed, without friction.
    printed_without_friction = [
        (M + m) * rdd + m * l * phidd * cos(phi) - m * l * phid**2 * sin(phi) - F,
        printed[1],
    ]
    for equation, expected in zip(eom.equations, printed_without_friction, strict=True):
        assert is_zero((equation.lhs - equation.rhs).subs(b, 0) - expected)


def test_lagrangian_energies(s):
    eom = derivation.equations_of_motion()
    t = s.t
    rd, phi, phid = eom.r.diff(t), eom.phi, eom.phi.diff(t)
    M, m, l, g = s.M, s.m, s.l, s.g
    kinetic = (
        (M + m) * rd**2 / 2 + m * l * cos(phi) * rd * phid + sp.Rational(2, 3) * m * l**2 * phid**2
    )
    assert is_zero(eom.kinetic - kinetic)
    assert is_zero(eom.potential - m * g * l * cos(phi))


def lecture_rhs(s):
    """(11), typed from the handout."""
    M, m, l, g, b, F = s.M, s.m, s.l, s.g, s.b, s.F
    v, phi, omega = s.v, s.phi, s.omega
    q = 4 * (M + m) - 3 * m * cos(phi) ** 2
    return sp.Matrix(
        [
            v,
            (4 * m * l * sin(phi) * omega**2 - sp.Rational(3, 2) * m * g * sin(2 * phi) - 4 * b * v)
            / q
            + 4 * F / q,
            omega,
            3
            / (l * q)
            * (-(m * l / 2) * sin(2 * phi) * omega**2 + (M + m) * g * sin(phi) + b * cos(phi) * v)
            - 3 * cos(phi) / (l * q) * F,
        ]
    )


def test_state_space_is_eq_11_and_12(s):
    form = derivation.state_space()
    f, g = form.explicit()
    expected = lecture_rhs(s)
    rhs = f + g * s.F
    for row in range(4):
        assert is_zero(rhs[row] - expected[row]), row
    # (12): g(x) = 1/(l q) (0, 4l, 0, −3 cos φ)
    q = form.q_definition
    expected_g = sp.Matrix([0, 4 * s.l, 0, -3 * cos(s.phi)]) / (s.l * q)
    for row in range(4):
        assert is_zero(g[row] - expected_g[row])


def test_state_space_is_written_as_the_lecture_writes_it(s):
    form = derivation.state_space()
    assert is_zero(form.q_definition - (4 * (s.M + s.m) - 3 * s.m * cos(s.phi) ** 2))
    # The printed form keeps q symbolic and uses sin 2φ.
    assert form.f[1].has(form.q)
    assert form.f[3].has(form.q)
    assert form.f[1].has(sin(2 * s.phi))
    assert form.f[3].has(sin(2 * s.phi))
    assert "q" in sp.latex(form.f)
    # q itself keeps the lecture's collected 4(M+m).
    assert r"4 \left(M + m\right)" in sp.latex(form.q_definition)
    assert is_zero(form.rhs.subs(form.q, form.q_definition)[1] - lecture_rhs(s)[1])


def lecture_linearization(s, sign):
    M, m, l, g, b = s.M, s.m, s.l, s.g, s.b
    d = 4 * M + m
    A = sp.Matrix(
        [
            [0, 1, 0, 0],
            [0, -4 * b / d, -3 * m * g / d, 0],
            [0, 0, 0, 1],
            [0, sign * 3 * b / (l * d), sign * 3 * (M + m) * g / (l * d), 0],
        ]
    )
    B = sp.Matrix([0, 4 * l, 0, -sign * 3]) / (l * d)
    return A, B


@pytest.mark.parametrize(("at", "sign", "x_star"), [("upright", 1, 0), ("hanging", -1, sp.pi)])
def test_linearization_is_eq_13_and_14(s, at, sign, x_star):
    lin = derivation.linearization(at)
    A, B = lecture_linearization(s, sign)
    assert lin.x_star == sp.Matrix([0, 0, x_star, 0])
    assert (lin.A - A).applyfunc(sp.simplify) == sp.zeros(4, 4)
    assert (lin.B - B).applyfunc(sp.simplify) == sp.zeros(4, 1)


def test_linearization_rejects_unknown_equilibrium():
    with pytest.raises(ValueError, match=r"'sideways'.*'upright' or 'hanging'"):
        derivation.linearization("sideways")
