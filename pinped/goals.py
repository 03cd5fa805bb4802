"""Goals: weighted terms of the cost, written as CasADi expressions of one node's variables.

Each goal gives an *integrand* L(node) (integrated over time by the problem's quadrature) and/or a
*final* term phi(last node). ``node`` is a :class:`NodeSymbols`: ``node.q("crank")``,
``node.v(...)``, ``node.qdd(...)``, ``node.u("tau_crank")``, ``node.a("vasti_r")`` (activation),
``node.t`` (time, s) return CasADi SX scalars and ``node.point("hand")`` the world position (3,) of a
point fixed in a link, so any goal has exact first and second derivatives.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .errors import ProblemError
from .model.kinematics import SymbolicKinematics


class NodeSymbols:
    """Named access to the symbols of one node (built by the transcription). ``kinematics``: the
    :class:`~pinped.model.kinematics.SymbolicKinematics` of ``w[layout.q]`` if already built (else
    built on the first :meth:`point`)."""

    def __init__(self, layout, w: ca.SX, t: ca.SX, kinematics=None):
        self._layout = layout
        self._kin = kinematics
        self.w = w
        self.t = t

    def var(self, name: str) -> ca.SX:
        return self.w[self._layout.index(name)]

    def q(self, coordinate): return self.var(f"q:{coordinate}")
    def v(self, coordinate): return self.var(f"v:{coordinate}")
    def qdd(self, coordinate): return self.var(f"qdd:{coordinate}")
    def u(self, control): return self.var(f"u:{control}")
    def a(self, muscle): return self.var(f"a:{muscle}")

    @property
    def kinematics(self) -> SymbolicKinematics:
        """The node's :class:`~pinped.model.kinematics.SymbolicKinematics` (built on first use)."""
        if self._kin is None:
            self._kin = SymbolicKinematics(self._layout.model, self.w[self._layout.q])
        return self._kin

    def point(self, link: str, offset=(0.0, 0.0, 0.0)) -> ca.SX:
        """World position (3,) SX, m, of the point at ``offset`` (m) in ``link``'s frame."""
        return self.kinematics.point(link, offset)

    @property
    def controls(self) -> ca.SX:
        return ca.vertcat(*[self.w[i] for i in self._layout.control_indices]) if self._layout.control_indices else ca.SX(0, 1)


class Goal:
    """Base class. Override :meth:`integrand` and/or :meth:`final` (return SX scalars or None)."""

    name = "goal"

    def integrand(self, node: NodeSymbols):
        return None

    def final(self, node: NodeSymbols):
        return None

    def check(self, problem):
        """Raise ProblemError if the goal names something the problem lacks."""


class Effort(Goal):
    """Sum of controls (all, or the named ones) to the power ``exponent``: integral of sum |u_i|^p.

    ``exponent`` p >= 2 (default 2, squared controls); p > 2 is written |u|^p with ``fabs``, twice
    continuously differentiable for p >= 2 (e.g. p = 3 as OpenSim Moco's MocoControlGoal exponent 3)."""

    def __init__(self, controls=None, name="effort", exponent=2):
        if not (isinstance(exponent, (int, float)) and np.isfinite(exponent) and exponent >= 2):
            raise ProblemError(f"goal '{name}': exponent {exponent!r}: need a number >= 2 (the cost must be "
                               "twice differentiable at u = 0)")
        self.controls, self.name, self.exponent = controls, name, float(exponent)

    def check(self, problem):
        for c in self.controls or []:
            problem.layout.index(f"u:{c}")

    def _power(self, u):
        return u ** 2 if self.exponent == 2 else ca.fabs(u) ** self.exponent

    def integrand(self, node):
        if self.controls is None:
            u = node.controls
            return ca.sumsqr(u) if self.exponent == 2 else ca.sum1(self._power(u))
        return sum(self._power(node.u(c)) for c in self.controls)


class TargetSpeed(Goal):
    """Integral of (v_coordinate - value)^2, value in rad/s (or m/s)."""

    def __init__(self, coordinate, value, name=None):
        self.coordinate, self.value = coordinate, float(value)
        self.name = name or f"target_speed_{coordinate}"

    def check(self, problem):
        problem.layout.index(f"v:{self.coordinate}")

    def integrand(self, node):
        return (node.v(self.coordinate) - self.value) ** 2


class Track(Goal):
    """Integral of (variable - reference)^2.

    ``variable`` is a layout name such as ``"q:hip_r"``. ``reference`` is a number, a function of
    time ``f(t)``, or with ``of="q:crank"`` a function of that variable; functions receive and must
    return CasADi expressions (use ``casadi.sin`` etc.) so the derivatives stay exact.
    """

    def __init__(self, variable, reference, of=None, name=None):
        self.variable, self.reference, self.of = variable, reference, of
        self.name = name or f"track_{variable}"

    def check(self, problem):
        problem.layout.index(self.variable)
        if self.of is not None:
            problem.layout.index(self.of)

    def integrand(self, node):
        ref = self.reference
        if callable(ref):
            ref = ref(node.var(self.of) if self.of is not None else node.t)
        return (node.var(self.variable) - ref) ** 2


class Final(Goal):
    """A final-state term phi(last node) = fn(node) (fn returns an SX scalar)."""

    def __init__(self, fn, name="final"):
        self.fn, self.name = fn, name

    def final(self, node):
        return self.fn(node)


class Custom(Goal):
    """A user-defined integrand L(node) = fn(node) (fn returns an SX scalar)."""

    def __init__(self, fn, name="custom"):
        self.fn, self.name = fn, name

    def integrand(self, node):
        return self.fn(node)


def fourier(coefficients):
    """A smooth 2*pi-periodic function of an angle from Fourier coefficients
    ``[a0, a1, b1, a2, b2, ...]``: a0 + sum_k a_k cos(k x) + b_k sin(k x). Accepts SX or floats."""
    c = np.asarray(coefficients, float)
    if c.ndim != 1 or len(c) % 2 != 1:
        raise ProblemError("Fourier coefficients must be [a0, a1, b1, ..., aK, bK] (odd length)")

    def f(x):
        out = c[0]
        for k in range(1, (len(c) - 1) // 2 + 1):
            out = out + c[2 * k - 1] * ca.cos(k * x) + c[2 * k] * ca.sin(k * x)
        return out

    return f
