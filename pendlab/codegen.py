"""Write :mod:`pendlab.kernel` from :mod:`pendlab.derivation`: the model's one numeric source.

Deriving the model with sympy takes seconds, too slow for every import, so its results are
turned into plain Python once and checked in as ``pendlab/kernel.py``. ``python -m
pendlab.codegen`` writes the file again; a test regenerates it and compares, so the kernel
cannot drift from the derivation. Every right-hand side in pendlab and in its graders calls the
kernel; nothing else writes equation (11).

The kernel is arithmetic on floats, or on numpy arrays when the caller passes ``numpy.sin`` and
``numpy.cos``: one text serves the adaptive solvers' one-state-per-call fast path and the
vectorised batches alike. The parameters enter through constants computed once per parameter set
(:func:`pendlab.kernel.coefficients`), so that a right-hand side does no parameter arithmetic.
"""

from __future__ import annotations

import itertools
import re
import subprocess
import sys
from pathlib import Path

import sympy as sp

from . import derivation

__all__ = ["kernel_source", "main"]

PARAMETERS = ("M", "m", "l", "g", "b")
KERNEL_PATH = Path(__file__).with_name("kernel.py")


class _Constants:
    """The parameter expressions the kernel's right-hand sides need, each named once."""

    def __init__(self) -> None:
        self.expressions: list[sp.Expr] = []

    def name(self, expression: sp.Expr) -> str:
        expression = sp.nsimplify(sp.expand(expression))
        for index, known in enumerate(self.expressions):
            if sp.simplify(known - expression) == 0:
                return f"c{index}"
        self.expressions.append(expression)
        return f"c{len(self.expressions) - 1}"


Term = tuple[str, list[str]]  # (a constant's code or "", the factors' names)


def _terms(expression, generators, names, constants: _Constants) -> list[Term]:
    """`expression`, a polynomial in `generators`, as named constants × lists of factors."""
    poly = sp.Poly(sp.expand(expression), *generators)
    terms = []
    for powers, coefficient in sorted(poly.terms(), reverse=True):
        if coefficient == 0:
            continue
        factors = [name for name, power in zip(names, powers, strict=True) for _ in range(power)]
        if coefficient.is_number:
            constant = "" if coefficient == 1 and factors else repr(float(coefficient))
        else:
            constant = constants.name(coefficient)
        terms.append((constant, factors))
    return terms


def _shared_products(polynomials: list[list[Term]]) -> list[tuple[str, str, str]]:
    """Name the products of two factors that several terms share, most shared first, and
    rewrite the terms with them: s·cos φ and ω² are then computed once per call."""
    shared = []
    while True:
        counts: dict[tuple[str, str], int] = {}
        for terms in polynomials:
            for _, factors in terms:
                for pair in itertools.pairwise(factors):
                    counts[pair] = counts.get(pair, 0) + 1
        if not counts or max(counts.values()) < 2:
            return shared
        pair = max(counts, key=lambda key: (counts[key], key))
        name = "_".join(pair)
        shared.append((name, *pair))
        for terms in polynomials:
            for index, (constant, factors) in enumerate(terms):
                rewritten, k = [], 0
                while k < len(factors):
                    if tuple(factors[k : k + 2]) == pair:
                        rewritten.append(name)
                        k += 2
                    else:
                        rewritten.append(factors[k])
                        k += 1
                terms[index] = (constant, rewritten)


def _code(terms: list[Term]) -> str:
    if not terms:
        return "0.0"
    text = " + ".join(" * ".join(part for part in (c, *f) if part) for c, f in terms)
    return text.replace("+ -", "- ")


def _rows(s: derivation.Symbols) -> list[tuple[sp.Expr, sp.Expr, sp.Expr]]:
    """Per state row of ẋ = f(x) + g(x)F: (drift numerator, input numerator, denominator), as
    polynomials in sin φ, cos φ, v, ω once sin 2φ is written out."""
    f, g = derivation.state_space().explicit()
    rows = []
    for f_i, g_i in zip(f, g, strict=True):
        numerator, denominator = sp.fraction(sp.together(sp.expand_trig(f_i + g_i * s.F)))
        numerator = sp.expand(numerator)
        rows.append(
            (numerator.subs(s.F, 0), sp.expand(numerator.diff(s.F)), sp.expand(denominator))
        )
    return rows


def _body(rows) -> tuple[list[str], list[str]]:
    """The statements and the returned entries of a kernel function of `rows`, each a
    (terms, denominator terms or None) pair; the statements compute only what the entries use."""
    rows = [(list(terms), list(d) if d is not None else None) for terms, d in rows]
    shared = _shared_products([part for row in rows for part in (row[0], row[1] or [])])
    used = {f for terms, d in rows for _, fs in [*terms, *(d or [])] for f in fs}
    used |= {f for _, a, b in shared for f in (a, b)}
    lines = [
        line for name, line in (("s", "s = sin(phi)"), ("co", "co = cos(phi)")) if name in used
    ]
    lines += [f"{name} = {a} * {b}" for name, a, b in shared]
    scales: dict[str, str] = {}
    for _, denominator in rows:
        if denominator is not None:
            scales.setdefault(_code(denominator), f"inv{len(scales)}")
    lines += [f"{name} = 1.0 / ({text})" for text, name in scales.items()]
    entries = []
    for terms, denominator in rows:
        scale = None if denominator is None else scales[_code(denominator)]
        if not terms:
            entries.append("0.0")
        elif scale is None:
            entries.append(_code(terms))
        elif len(terms) == 1:
            entries.append(f"{_code(terms)} * {scale}")
        else:
            entries.append(f"({_code(terms)}) * {scale}")
    return lines, entries


def _kernel_functions(constants: _Constants) -> str:
    s = derivation.symbols()
    sin, cos = sp.Dummy("sin"), sp.Dummy("cos")
    trig = {sp.sin(s.phi): sin, sp.cos(s.phi): cos}
    generators = (sin, cos, s.v, s.omega)
    names = ("s", "co", "v", "omega")
    rows = []
    for numerator_f, numerator_g, denominator in _rows(s):
        numerator_f, numerator_g, denominator = (
            sp.expand(e.subs(trig)) for e in (numerator_f, numerator_g, denominator)
        )
        rows.append(
            (
                _terms(numerator_f, generators, names, constants),
                _terms(numerator_g, generators, names, constants),
                None if denominator == 1 else _terms(denominator, generators, names, constants),
            )
        )
    count = len(constants.expressions)

    def function(rows) -> tuple[str, str]:
        lines, entries = _body(rows)
        text = "\n".join([*lines, *entries])
        used = [i for i in range(count) if re.search(rf"\bc{i}\b", text)]
        if len(used) == count:
            unpack = ", ".join(f"c{i}" for i in used) + " = c"
        else:
            unpack = ", ".join(f"c{i}" for i in used) + " = " + ", ".join(f"c[{i}]" for i in used)
        body = "\n".join(f"    {line}" for line in [unpack, *lines])
        return body, "(\n" + "".join(f"        {e},\n" for e in entries) + "    )"

    rates_body, rates_return = function(
        [(f + [(c, [*fs, "u"]) for c, fs in g], d) for f, g, d in rows]
    )
    input_body, input_return = function([(g, d) for _, g, d in rows])
    return f'''

def rates(c, v, phi, omega, u, sin=math.sin, cos=math.cos):
    """ẋ = f(x) + g(x) u, equation (11), for the state (r, v, φ, ω) and the force u.

    `c` is :func:`coefficients` of the parameters; the cart's position r does not enter. With the
    default ``math`` functions every argument is a float; with ``numpy.sin`` and ``numpy.cos``
    they may be arrays of one shape (a batch of states as columns).
    """
{rates_body}
    return {rates_return}


def input_vector(c, v, phi, omega, sin=math.sin, cos=math.cos):
    """g(x) of ẋ = f(x) + g(x) u, equation (1)/(12); the drift f(x) is
    ``rates(c, v, phi, omega, 0.0)``. See :func:`rates`; an entry that does not depend on the
    state is a float even for array arguments.
    """
{input_body}
    return {input_return}
'''


def _coefficients_function(constants: _Constants) -> str:
    entries = "".join(f"        {sp.pycode(e)},\n" for e in constants.expressions)
    listing = "\n".join(f"        c{i} = {sp.sstr(e)}" for i, e in enumerate(constants.expressions))
    return f'''

def coefficients(M, m, l, g, b):
    """The constants of :func:`rates` for one parameter set.

    Each is a float::

{listing}
    """
    return (
{entries}    )
'''


def _linearisation_functions() -> str:
    out = []
    for at in derivation._EQUILIBRIA:
        lin = derivation.linearization(at)
        rows_a = "".join(
            "        (" + ", ".join(_float(e) for e in lin.A.row(i)) + "),\n"
            for i in range(lin.A.rows)
        )
        rows_b = "".join(f"        ({_float(e)},),\n" for e in lin.B)
        out.append(f'''

def {at}_matrices(M, m, l, g, b):
    """(A, B) of the linearisation around the {at} equilibrium, as nested tuples of floats."""
    A = (
{rows_a}    )
    B = (
{rows_b}    )
    return A, B
''')
    return "".join(out)


def _float(expression: sp.Expr) -> str:
    """A Python expression that is a float for float parameters, and 0.0 for an exact zero."""
    if expression == 0:
        return "0.0"
    if expression.is_number:
        return repr(float(expression))
    return sp.pycode(expression)


def _energy_function() -> str:
    s = derivation.symbols()
    eom = derivation.equations_of_motion()
    t = s.t
    to_state = {
        eom.r.diff(t): s.v,
        eom.phi.diff(t): s.omega,
    }
    total = (eom.kinetic + eom.potential).subs(to_state).subs({eom.phi: s.phi, eom.r: s.r})
    total = sp.expand(total).subs(sp.cos(s.phi), sp.Symbol("co"))
    return f'''

def energy(M, m, l, g, v, phi, omega, cos=math.cos):
    """Kinetic plus potential energy of cart and rod, zero potential at the pivot's height.

    From the Lagrangian of equation (10); floats, or arrays with ``numpy.cos``.
    """
    co = cos(phi)
    return {sp.pycode(total)}
'''


def kernel_source() -> str:
    """The text of ``pendlab/kernel.py``, derived afresh."""
    constants = _Constants()
    kernels = _kernel_functions(constants)
    header = '''"""The cart–pendulum's equations in plain arithmetic, made from pendlab.derivation.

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
'''
    source = (
        header
        + _coefficients_function(constants)
        + kernels
        + _linearisation_functions()
        + _energy_function()
    )
    return _formatted(source)


def _formatted(source: str) -> str:
    """`source` as ``ruff format`` writes it, the project's one formatting (ruff is a test and
    development dependency; the generated file is checked in, so users never run this)."""
    try:
        done = subprocess.run(
            [sys.executable, "-m", "ruff", "format", "--stdin-filename", str(KERNEL_PATH), "-"],
            input=source,
            capture_output=True,
            text=True,
            check=False,
        )
    except OSError as error:  # pragma: no cover - no Python to run
        raise RuntimeError(f"cannot run ruff to format the kernel: {error}") from None
    if done.returncode != 0:
        raise RuntimeError(
            "ruff format failed on the generated kernel (install the test extra, "
            f"pip install -e '.[test]'): {done.stderr.strip()}"
        )
    return done.stdout


def main(argv: list[str] | None = None) -> int:
    """Write the kernel; with ``--check`` only report whether the checked-in file is current."""
    argv = sys.argv[1:] if argv is None else argv
    source = kernel_source()
    if "--check" in argv:
        current = KERNEL_PATH.read_text(encoding="utf-8") == source
        print("pendlab/kernel.py is current" if current else "pendlab/kernel.py is stale")
        return 0 if current else 1
    KERNEL_PATH.write_text(source, encoding="utf-8")
    print(f"wrote {KERNEL_PATH.name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
