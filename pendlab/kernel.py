"""The cart–pendulum's equations in plain arithmetic, made from pendlab.derivation.

Do not edit: ``python -m pendlab.codegen`` writes this file from the symbolic derivation, and a
test regenerates it and compares. It holds equation (11) as :func:`rates` and
:func:`input_vector`, the linearisations (13)/(14) and the energy. Callers validate their
input; these functions trust it.
"""

import math

__all__ = [
    "coefficients",
    "energy",
    "hanging_matrices",
    "input_vector",
    "rates",
    "upright_matrices",
]


def coefficients(M, m, l, g, b):
    """The constants of :func:`rates` for one parameter set.

    Each is a float::

        c0 = -3*g*m
        c1 = 4*l*m
        c2 = -4*b
        c3 = -3*m
        c4 = 4*M + 4*m
        c5 = -3*l*m
        c6 = 3*M*g + 3*g*m
        c7 = 3*b
        c8 = 4*M*l + 4*l*m
    """
    return (
        -3 * g * m,
        4 * l * m,
        -4 * b,
        -3 * m,
        4 * M + 4 * m,
        -3 * l * m,
        3 * M * g + 3 * g * m,
        3 * b,
        4 * M * l + 4 * l * m,
    )


def rates(c, v, phi, omega, u, sin=math.sin, cos=math.cos):
    """ẋ = f(x) + g(x) u, equation (11), for the state (r, v, φ, ω) and the force u.

    `c` is :func:`coefficients` of the parameters; the cart's position r does not enter. With the
    default ``math`` functions every argument is a float; with ``numpy.sin`` and ``numpy.cos``
    they may be arrays of one shape (a batch of states as columns).
    """
    c0, c1, c2, c3, c4, c5, c6, c7, c8 = c
    s = sin(phi)
    co = cos(phi)
    s_co = s * co
    omega_omega = omega * omega
    co_co = co * co
    inv0 = 1.0 / (c3 * co_co + c4)
    inv1 = 1.0 / (c5 * co_co + c8)
    return (
        v,
        (c0 * s_co + c1 * s * omega_omega + c2 * v + 4.0 * u) * inv0,
        omega,
        (c5 * s_co * omega_omega + c6 * s + c7 * co * v - 3.0 * co * u) * inv1,
    )


def input_vector(c, v, phi, omega, sin=math.sin, cos=math.cos):
    """g(x) of ẋ = f(x) + g(x) u, equation (1)/(12); the drift f(x) is
    ``rates(c, v, phi, omega, 0.0)``. See :func:`rates`; an entry that does not depend on the
    state is a float even for array arguments.
    """
    c3, c4, c5, c8 = c[3], c[4], c[5], c[8]
    co = cos(phi)
    co_co = co * co
    inv0 = 1.0 / (c3 * co_co + c4)
    inv1 = 1.0 / (c5 * co_co + c8)
    return (
        0.0,
        4.0 * inv0,
        0.0,
        -3.0 * co * inv1,
    )


def upright_matrices(M, m, l, g, b):
    """(A, B) of the linearisation around the upright equilibrium, as nested tuples of floats."""
    A = (
        (0.0, 1.0, 0.0, 0.0),
        (0.0, -4 * b / (4 * M + m), -3 * g * m / (4 * M + m), 0.0),
        (0.0, 0.0, 0.0, 1.0),
        (0.0, 3 * b / (l * (4 * M + m)), 3 * g * (M + m) / (l * (4 * M + m)), 0.0),
    )
    B = (
        (0.0,),
        (4 / (4 * M + m),),
        (0.0,),
        (-3 / (l * (4 * M + m)),),
    )
    return A, B


def hanging_matrices(M, m, l, g, b):
    """(A, B) of the linearisation around the hanging equilibrium, as nested tuples of floats."""
    A = (
        (0.0, 1.0, 0.0, 0.0),
        (0.0, -4 * b / (4 * M + m), -3 * g * m / (4 * M + m), 0.0),
        (0.0, 0.0, 0.0, 1.0),
        (0.0, -3 * b / (l * (4 * M + m)), -3 * g * (M + m) / (l * (4 * M + m)), 0.0),
    )
    B = (
        (0.0,),
        (4 / (4 * M + m),),
        (0.0,),
        (3 / (l * (4 * M + m)),),
    )
    return A, B


def energy(M, m, l, g, v, phi, omega, cos=math.cos):
    """Kinetic plus potential energy of cart and rod, zero potential at the pivot's height.

    From the Lagrangian of equation (10); floats, or arrays with ``numpy.cos``.
    """
    co = cos(phi)
    return (
        (1 / 2) * M * v**2
        + co * g * l * m
        + co * l * m * omega * v
        + (2 / 3) * l**2 * m * omega**2
        + (1 / 2) * m * v**2
    )
