"""The loop composer: the plant (11), a control law, the Saturation block, an observer and noise
composed into one right-hand side ż = F(t, z).

Every simulation of the course integrates a :class:`Loop`: :func:`pendlab.simulate` and the
reference runs with the adaptive engine (:mod:`~pendlab.simulation.engine`); batches, the
digital loop and the grader's observed loop with the fixed-step Runge–Kutta method
(:mod:`~pendlab.simulation.fixed_step`). The signal path is the one of
:func:`pendlab.simulate`::

    u_cmd = law(t, x̂)                       (x̂ = x without an observer; or a held force)
    u     = sat(u_cmd + actuator noise)     → the plant ẋ = f(x) + g(x) u, kernel.rates
    y     = (r, φ) + sensor noise           → the observer, with sat(u_cmd)

A state z = (r, v, φ, ω[, x̂₁ … x̂₄]) is handed over as its rows: plain floats for one run (the
fastest for the adaptive engine's one state at a time), or arrays for a batch of runs as
columns (one array operation per row for all of them). The arithmetic is the same for both, and
the coefficients, the gain and the observer's matrices may be per-column arrays too.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernel
from .laws import ControlLaw, clip

__all__ = ["LinearObserver", "Loop"]


class LinearObserver:
    """dx̂/dt = F x̂ + b u + L y with F = A − LC, as rows of floats (or of per-column arrays).

    Build it from a :class:`pendlab.observer.LuenbergerObserver` with :meth:`of`.
    """

    def __init__(self, F, b, L):
        self.rows = [
            (f[0], f[1], f[2], f[3], g, l_r[0], l_r[1]) for f, g, l_r in zip(F, b, L, strict=True)
        ]

    @classmethod
    def of(cls, observer) -> LinearObserver:
        """The rows of an observer with ``linear_parts()``, such as
        :class:`pendlab.observer.LuenbergerObserver`."""
        F, b, L = observer.linear_parts()
        return cls(F.tolist(), b.tolist(), L.tolist())

    def derivative(self, t, xhat, u, y):
        h0, h1, h2, h3 = xhat
        y0, y1 = y
        return [
            f0 * h0 + f1 * h1 + f2 * h2 + f3 * h3 + g * u + l0 * y0 + l1 * y1
            for f0, f1, f2, f3, g, l0, l1 in self.rows
        ]


class _ObserverObject:
    """Any continuous-time observer with ``derivative(t, xhat, u, y)`` on arrays, for one run."""

    def __init__(self, observer):
        self.observer = observer

    def derivative(self, t, xhat, u, y):
        rates = self.observer.derivative(t, np.array(xhat), u, np.array(y))
        return np.asarray(rates, dtype=float).reshape(4).tolist()


class Loop:
    """The right-hand side of one loop: the plant with coefficients `c`
    (``pendlab.model.coefficients``), the force of `law` clipped at `limit` (:attr:`rates`)
    or a force held between two samples (:meth:`held`), and optionally an observer whose
    estimate the law is fed.

    Parameters
    ----------
    c : tuple
        The kernel's coefficients, floats or per-column arrays.
    law : ControlLaw, optional
        The law of :attr:`rates`; without it, only :meth:`held` forces.
    limit : float, default math.inf
        The Saturation block's limit [N].
    observer : optional
        A :class:`pendlab.observer.LuenbergerObserver`, a :class:`LinearObserver`, or any
        object with ``derivative(t, xhat, u, y)`` (one run only).
    """

    def __init__(self, c, law: ControlLaw | None = None, limit: float = math.inf, observer=None):
        self.c = c
        self.law = law
        self.limit = limit
        if observer is None or isinstance(observer, LinearObserver):
            self.observer = observer
        elif hasattr(observer, "linear_parts"):
            self.observer = LinearObserver.of(observer)
        else:
            self.observer = _ObserverObject(observer)
        #: ``rates(t, z, n_a=0.0, n_s=(0.0, 0.0))``: ż at time t for the rows z, with actuator
        #: noise `n_a` and sensor noise `n_s` = (on r, on φ).
        self.rates = self._composed()

    def _composed(self):
        """The loop's ``rates(t, z, n_a=0.0, n_s=(0.0, 0.0))``, its parts bound once: the
        right-hand side is called some ten thousand times a run."""
        c, observer, limit = self.c, self.observer, self.limit
        force = None if self.law is None else self.law.force
        plant = kernel.rates
        trig = (np.sin, np.cos)  # for array rows

        def rates(t, z, n_a=0.0, n_s=(0.0, 0.0)):
            r, v, phi, w = z[0], z[1], z[2], z[3]
            estimate = z if observer is None else z[4:]
            u_cmd = force(t, estimate)
            u = u_cmd + n_a if limit == math.inf else clip(u_cmd + n_a, limit)
            moved = plant(c, v, phi, w, u) if type(phi) is float else plant(c, v, phi, w, u, *trig)
            if observer is None:
                return moved
            measured = (r + n_s[0], phi + n_s[1])
            return [*moved, *observer.derivative(t, estimate, clip(u_cmd, limit), measured)]

        return rates

    def held(self, u: float):
        """``rates(t, z)`` of the plant alone with the force u held through the Saturation
        block: the loop between two samples of a digital controller."""
        c, plant = self.c, kernel.rates
        u = clip(u, self.limit)

        def rates(t, z):
            return plant(c, z[1], z[2], z[3], u)

        return rates

    def applied(self, t, z, n_a=0.0):
        """The force that reaches the plant, sat(law(t, x̂) + n_a), for the rows z (or an array
        whose rows they are)."""
        estimate = z if self.observer is None else z[4:]
        return clip(self.law.force(t, estimate) + n_a, self.limit)

    def scalar(self, n_a=0.0, n_s=(0.0, 0.0), *, held: float | None = None):
        """ż = F(t, z) for one state as an array, as scipy's solvers call it: :attr:`rates`
        with the noise given, or :meth:`held` of the force `held`."""
        if held is not None:
            rates = self.held(held)

            def rhs(t, y):
                return rates(t, y.tolist())

            return rhs
        rates = self.rates
        n_s = tuple(float(value) for value in n_s)

        def rhs(t, y):
            return rates(t, y.tolist(), n_a, n_s)

        return rhs
