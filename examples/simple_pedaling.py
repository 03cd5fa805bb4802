"""The simplified pedaling problem (Kaplan & Heegaard 2001, eq. 25), written step by step with the
public API. It defines the same problem as :func:`pinped.problems.simple_pedaling.simple_pedaling`.

One crank cycle at 60 rpm (1 s) on ``models/simple_pedal.urdf`` (crank and two legs, feet pinned to
the pedals by two loop closures). The only control is the net crank torque, bounded by +-15 N m.
Minimize the integral of (crank speed - 60 rpm)^2 ((rad/s)^2 s), plus a small torque-effort term
(weight 3e-5 per (N m)^2) that removes the odd-even torque mode trapezoidal defects cannot see. The
crank starts at 0 rad (right pedal at top dead center) turning at 60 rpm. The initial guess turns the
crank at constant speed; the legs follow by closed-chain kinematics, the torque by inverse dynamics.

Run ``python examples/simple_pedaling.py [--nodes 101]``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import pinped
from pinped import goals
from pinped.guess import kinematic_guess

MODEL = Path(__file__).resolve().parent.parent / "models" / "simple_pedal.urdf"
CADENCE_RPM = 60.0
TORQUE_BOUND = 15.0  # N m
REGULARIZATION = 3e-5  # weight of the torque effort, 1/(N m)^2


def build(nodes=101) -> pinped.Problem:
    """Eq. 25 on ``nodes`` nodes."""
    model = pinped.load_model(MODEL)                      # URDF + loop closures + independent crank
    omega = CADENCE_RPM * 2 * np.pi / 60                  # rad/s
    problem = pinped.Problem(model, duration=2 * np.pi / omega, nodes=nodes, name="simple-pedaling")
    problem.add_torque("crank", -TORQUE_BOUND, TORQUE_BOUND)  # control u:tau_crank, N m
    problem.add_goal(goals.TargetSpeed("crank", omega, name="crank_speed_variation"))
    problem.add_goal(goals.Effort(name="torque_regularization"), REGULARIZATION)
    problem.initial("q:crank", 0.0)                       # right pedal at top dead center
    problem.initial("v:crank", omega)
    return problem


def constant_speed(problem) -> np.ndarray:
    """Initial guess x0: the crank turning at the target speed."""
    omega = 2 * np.pi / problem.duration
    t = problem.times[:, None]
    return kinematic_guess(problem, omega * t, np.full_like(t, omega), np.zeros_like(t))


def main(nodes=101, solver="newton", options=None, verbose=True) -> pinped.Solution:
    """Build and solve eq. 25; print a short report when ``verbose``; return the Solution."""
    problem = build(nodes)
    if options is None and solver == "newton":
        from pinped.solvers.newton import NewtonOptions

        options = NewtonOptions(verbose=verbose)
    solution = pinped.solve(problem, solver=solver, initial_guess=constant_speed(problem), options=options)
    if verbose:
        rpm = solution.v[:, 0] * 60 / (2 * np.pi)
        print(solution.status)
        print(f"J = {solution.objective:.6g}; goals {solution.goal_values}; "
              f"crank speed {rpm.min():.2f} .. {rpm.max():.2f} rpm")
    return solution


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=101)
    ap.add_argument("--solver", default="newton", choices=["newton", "ipopt"])
    a = ap.parse_args()
    main(a.nodes, a.solver)
