"""Symbolic derivation of the cart–pendulum model with sympy.

Everything here is derived from the Lagrangian, never typed in: the equations of motion (10),
the state-space form (1)/(11)/(12) and the Jacobians (13) and (14). The book renders these
expressions; the tests compare them with the lecture's printed forms.

Coordinates: the cart at horizontal position r, the rod's angle φ from the upward vertical,
clockwise positive, so that the rod's centre of mass is at (r + l sin φ, l cos φ).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

__all__ = [
    "EquationsOfMotion",
    "Linearization",
    "StateSpaceForm",
    "equations_of_motion",
    "linearization",
    "state_space",
    "symbols",
]

_EQUILIBRIA = {"upright": 0, "hanging": sp.pi}


@dataclass(frozen=True)
class Symbols:
    """The sympy symbols shared by every derived expression."""

    t: sp.Symbol
    M: sp.Symbol
    m: sp.Symbol
    l: sp.Symbol
    g: sp.Symbol
    b: sp.Symbol
    F: sp.Symbol
    q: sp.Symbol
    r: sp.Symbol
    v: sp.Symbol
    phi: sp.Symbol
    omega: sp.Symbol

    @property
    def state(self) -> sp.Matrix:
        """The state vector x = (r, v, φ, ω)ᵀ."""
        return sp.Matrix([self.r, self.v, self.phi, self.omega])


@cache
def symbols() -> Symbols:
    """Return the symbols of the model: parameters, input, q and the state.

    The parameters are declared positive (b nonnegative) so that sympy simplifies as a person
    would; φ is real.
    """
    M, m, l, g = sp.symbols("M m l g", positive=True)
    return Symbols(
        t=sp.Symbol("t", real=True),
        M=M,
        m=m,
        l=l,
        g=g,
        b=sp.Symbol("b", nonnegative=True),
        F=sp.Symbol("F", real=True),
        q=sp.Symbol("q", positive=True),
        r=sp.Symbol("r", real=True),
        v=sp.Symbol("v", real=True),
        phi=sp.Symbol("phi", real=True),
        omega=sp.Symbol("omega", real=True),
    )


@dataclass(frozen=True)
class EquationsOfMotion:
    """The Lagrangian and the equations of motion (10) it gives.

    Attributes
    ----------
    r, phi : sympy.Function
        The generalised coordinates as functions of time, ``r(t)`` and ``phi(t)``.
    kinetic, potential, lagrangian : sympy.Expr
        T, V and L = T − V.
    generalized_forces : tuple of sympy.Expr
        The non-conservative forces on r and φ: F − b ṙ on the cart, none on the rod.
    equations : tuple of sympy.Eq
        Lagrange's equations d/dt ∂L/∂q̇ − ∂L/∂q = Q for q = r and q = φ, i.e. (10) with the
        friction term that the handout omits.
    """

    r: sp.Expr
    phi: sp.Expr
    kinetic: sp.Expr
    potential: sp.Expr
    lagrangian: sp.Expr
    generalized_forces: tuple[sp.Expr, sp.Expr]
    equations: tuple[sp.Eq, sp.Eq]


@cache
def equations_of_motion() -> EquationsOfMotion:
    """Derive the equations of motion (10) from the Lagrangian of cart and rod.

    The cart (mass M) moves along r; the rod (mass m, length 2l, moment of inertia m l²/3
    about its centre of mass) turns about the pivot on the cart. The cart's viscous friction
    −b ṙ and the force F enter as the generalised force on r. At b = 0 the result is the
    lecture's printed equation (10)::

        (M+m) r̈ + m l φ̈ cos φ − m l φ̇² sin φ = F
        m l r̈ cos φ + (4/3) m l² φ̈ − m g l sin φ = 0

    Returns
    -------
    EquationsOfMotion
        The energies, the Lagrangian and the two equations, with ``r(t)`` and ``phi(t)``.
    """
    s = symbols()
    t = s.t
    r = sp.Function("r", real=True)(t)
    phi = sp.Function("phi", real=True)(t)

    com_x = r + s.l * sp.sin(phi)
    com_y = s.l * sp.cos(phi)
    inertia_about_com = s.m * s.l**2 / 3
    kinetic = (
        s.M * r.diff(t) ** 2 / 2
        + s.m * (com_x.diff(t) ** 2 + com_y.diff(t) ** 2) / 2
        + inertia_about_com * phi.diff(t) ** 2 / 2
    )
    potential = s.m * s.g * com_y
    lagrangian = sp.simplify(kinetic - potential)

    forces = (s.F - s.b * r.diff(t), sp.Integer(0))
    equations = []
    for coordinate, force in zip((r, phi), forces, strict=True):
        lhs = lagrangian.diff(coordinate.diff(t)).diff(t) - lagrangian.diff(coordinate)
        equations.append(sp.Eq(sp.expand(sp.simplify(lhs)), force))
    return EquationsOfMotion(
        r=r,
        phi=phi,
        kinetic=sp.simplify(kinetic),
        potential=potential,
        lagrangian=lagrangian,
        generalized_forces=forces,
        equations=(equations[0], equations[1]),
    )


@dataclass(frozen=True)
class StateSpaceForm:
    """The model ẋ = f(x) + g(x) u of (1)/(12), written with q as the lecture writes it.

    Attributes
    ----------
    state : sympy.Matrix
        x = (r, v, φ, ω)ᵀ.
    f, g : sympy.Matrix
        The drift and input vectors, 4 × 1, containing the symbol ``q``.
    q : sympy.Symbol
        The shorthand of the lecture.
    q_definition : sympy.Expr
        q = 4(M+m) − 3 m cos²φ.
    """

    state: sp.Matrix
    f: sp.Matrix
    g: sp.Matrix
    q: sp.Symbol
    q_definition: sp.Expr

    @property
    def rhs(self) -> sp.Matrix:
        """ẋ = f(x) + g(x) F, still written with q: the component form (11)."""
        return self.f + self.g * symbols().F

    def explicit(self) -> tuple[sp.Matrix, sp.Matrix]:
        """Return (f, g) with q replaced by its definition."""
        substitution = {self.q: self.q_definition}
        return self.f.subs(substitution), self.g.subs(substitution)


def _lecture_form(numerator: sp.Expr, s: Symbols) -> sp.Expr:
    """Write numerator/q as the lecture does: a constant factor over (l) q, times a sum.

    The denominators are cleared first, the common constant is pulled out, sin φ cos φ becomes
    sin(2φ)/2, and the coefficient of sin φ is factored, as in (M+m) g sin φ.
    """
    numerator = sp.expand(numerator)
    denominator = sp.denom(sp.together(numerator))
    cleared = sp.expand(numerator * denominator)
    coefficient, rest = sp.factor_terms(cleared).as_coeff_Mul()
    rest = sp.expand(rest).subs(sp.sin(s.phi) * sp.cos(s.phi), sp.sin(2 * s.phi) / 2)
    sin_coefficient = sp.expand(rest).coeff(sp.sin(s.phi))
    rest = sp.expand(rest - sin_coefficient * sp.sin(s.phi)) + sp.factor(sin_coefficient) * sp.sin(
        s.phi
    )
    scale = coefficient / (denominator * s.q)
    if rest.is_Add:
        return sp.Mul(scale, rest, evaluate=False)
    return scale * rest


@cache
def state_space() -> StateSpaceForm:
    """Solve the equations of motion (10) for the accelerations: f(x) and g(x) of (1)/(12).

    Writing q = 4(M+m) − 3 m cos²φ, the result is the lecture's (11)::

        ṙ = v
        v̇ = (1/q)(4 m l sin φ ω² − 1.5 m g sin 2φ − 4 b v) + (4/q) F
        φ̇ = ω
        ω̇ = (3/(l q))(−(m l/2) sin 2φ ω² + (M+m) g sin φ + b cos φ v) − (3 cos φ/(l q)) F

    Returns
    -------
    StateSpaceForm
        f and g written with ``q``, and the definition of q.
    """
    s = symbols()
    eom = equations_of_motion()
    t = s.t
    r_dd, phi_dd = sp.symbols("rdd phidd")
    to_state = {
        eom.r.diff(t, 2): r_dd,
        eom.phi.diff(t, 2): phi_dd,
    }
    to_state_first = {eom.r.diff(t): s.v, eom.phi.diff(t): s.omega}
    to_state_zero = {eom.r: s.r, eom.phi: s.phi}
    equations = [
        (eq.lhs - eq.rhs).subs(to_state).subs(to_state_first).subs(to_state_zero)
        for eq in eom.equations
    ]
    solution = sp.solve(equations, [r_dd, phi_dd], dict=True)[0]

    # Kept unevaluated so that it prints as the lecture writes it, 4(M+m) − 3m cos²φ.
    q_definition = sp.Add(
        sp.Mul(4, s.M + s.m, evaluate=False), -3 * s.m * sp.cos(s.phi) ** 2, evaluate=False
    )
    f_entries = [s.v, None, s.omega, None]
    g_entries = [sp.Integer(0), None, sp.Integer(0), None]
    for row, acceleration in ((1, solution[r_dd]), (3, solution[phi_dd])):
        # q is the whole denominator: what is left is a polynomial in sin φ, cos φ, v, ω, F.
        numerator = sp.expand(sp.expand_trig(sp.cancel(acceleration * q_definition)))
        f_entries[row] = _lecture_form(numerator.subs(s.F, 0), s)
        g_entries[row] = _lecture_form(numerator.diff(s.F), s)
    return StateSpaceForm(
        state=s.state,
        f=sp.Matrix(f_entries),
        g=sp.Matrix(g_entries),
        q=s.q,
        q_definition=q_definition,
    )


@dataclass(frozen=True)
class Linearization:
    """The centred linear model x̄̇ = A x̄ + B u around an equilibrium, (13) or (14).

    Attributes
    ----------
    at : str
        ``"upright"`` (x* = 0, unstable) or ``"hanging"`` (x* = (0, 0, π, 0), stable).
    x_star : sympy.Matrix
        The operating point.
    A, B : sympy.Matrix
        ∂f/∂x at x* (4 × 4) and g(x*) (4 × 1).
    """

    at: str
    x_star: sp.Matrix
    A: sp.Matrix
    B: sp.Matrix


def _check_equilibrium_name(at: str) -> None:
    if at not in _EQUILIBRIA:
        names = " or ".join(repr(name) for name in _EQUILIBRIA)
        raise ValueError(f"unknown equilibrium {at!r}; expected {names}")


@cache
def _linearization(at: str) -> Linearization:
    s = symbols()
    form = state_space()
    f, g = form.explicit()
    x_star = sp.Matrix([0, 0, _EQUILIBRIA[at], 0])
    at_star = dict(zip(s.state, x_star, strict=True))
    # Appendix I: D[f + g u] = (∂f/∂x + (∂g/∂x) u | g); at u* = 0 the u-term drops out.
    A = f.jacobian(s.state).subs(at_star).applyfunc(sp.factor)
    B = g.subs(at_star).applyfunc(sp.factor)
    return Linearization(at=at, x_star=x_star, A=A, B=B)


def linearization(at: str = "upright") -> Linearization:
    """Linearise (1) around an equilibrium, as in Appendix I of the handout.

    Parameters
    ----------
    at : {"upright", "hanging"}
        ``"upright"``: x* = (0, 0, 0, 0)ᵀ, the unstable equilibrium, giving (2)/(14);
        ``"hanging"``: x* = (0, 0, π, 0)ᵀ, the stable one, giving (13).

    Returns
    -------
    Linearization
        The symbolic A = ∂f(x*)/∂x and B = g(x*).

    Raises
    ------
    ValueError
        If `at` is neither name.
    """
    _check_equilibrium_name(at)
    return _linearization(at)
