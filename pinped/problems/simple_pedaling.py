"""The simplified pedaling problem of Kaplan & Heegaard 2001, section 5, eq. 25.

One crank cycle at 60 rpm (1 s); the only control is the net crank torque; minimize
J = integral of (crank speed - initial crank speed)^2 dt with the initial crank angle (0, right pedal
at top dead center) and speed (60 rpm) fixed. The torque is bounded by +-TORQUE_BOUND N m: the
legs' gravity and inertia need more than that near the dead centres, so the bound is active there and
the crank speed must vary a little, which gives the problem a non-trivial optimum (J* > 0).

Regularization: trapezoidal defects see accelerations only through the sums qdd_k + qdd_{k+1}, so
an odd-even alternating torque/acceleration pattern leaves the trajectory unchanged. Eq. 25 alone does
not penalize it, the optimum is then not unique and Newton's matrix is singular along that mode.
An effort term REGULARIZATION * integral of tau^2 damps the mode. Measured at 101 nodes: with a
weight of 1e-6 the torque increment changes sign at 63% of the nodes away from the bound (amplitude
10 N m); with 3e-5, at 8%, and the crank-speed term changes by 0.7% (0.002417 -> 0.002435).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..goals import Effort, TargetSpeed
from ..guess import kinematic_guess
from ..model import load_model
from ..errors import ProblemError
from ..problem import Problem
from . import model_path

#: crank torque bound (N m)
TORQUE_BOUND = 15.0
#: weight of the torque-effort regularization, 1/(N m)^2 (cost units (rad/s)^2 s per (N m)^2 s)
REGULARIZATION = 3e-5


@dataclass(frozen=True)
class SimplePedalingSetup:
    """What the simplified pedaling problem records about itself (``Problem.setup``)."""

    omega: float  #: crank speed of the target and the initial condition, rad/s


def simple_pedaling(nodes=101, cadence_rpm=60.0, torque_bound=TORQUE_BOUND, quadrature="trapezoid",
                    regularization=REGULARIZATION, model=None) -> Problem:
    """Build the eq. 25 problem on ``models/simple_pedal.urdf`` (or ``model``)."""
    for what, v, lo in (("cadence_rpm", cadence_rpm, 0.0), ("torque_bound", torque_bound, 0.0)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (np.isfinite(v) and v > lo):
            raise ProblemError(f"{what} = {v!r}: need a positive finite number")
    if isinstance(regularization, bool) or not isinstance(regularization, (int, float)) \
            or not (np.isfinite(regularization) and regularization >= 0):
        raise ProblemError(f"regularization = {regularization!r}: need a finite number >= 0")
    m = model if model is not None else load_model(model_path("simple_pedal.urdf"))
    omega = cadence_rpm * 2 * np.pi / 60.0
    p = Problem(m, duration=2 * np.pi / omega, nodes=nodes, quadrature=quadrature, name="simple-pedaling")
    p.add_torque("crank", -torque_bound, torque_bound)
    p.add_goal(TargetSpeed("crank", omega, name="crank_speed_variation"))
    if regularization:
        p.add_goal(Effort(name="torque_regularization"), regularization)
    p.initial("q:crank", 0.0)
    p.initial("v:crank", omega)
    p.setup = SimplePedalingSetup(omega)
    return p


def constant_speed_guess(problem):
    """Crank at constant speed; legs by closed-chain kinematics; torque by inverse dynamics."""
    t = problem.times
    w = problem.setup.omega
    return kinematic_guess(problem, (w * t)[:, None], np.full((len(t), 1), w), np.zeros((len(t), 1)))
