"""Minimum-effort reaching with a planar two-link arm, with joint and torque bounds.

The model ``models/two_link_arm.urdf`` is a plain URDF in the horizontal plane. Both joints carry a
torque actuator bounded by the URDF's ``effort`` limits (N m), and each joint angle stays within the
URDF's position limits (rad) at every node. The goal is the control effort (N^2 m^2 s). The arm
starts at rest in ``start`` (rad) and ends at rest with its hand point (the origin of link
``hand``) on ``target`` (m, world x y): the final joint angles are the inverse kinematics of the
target (solved on the same CasADi kinematics the transcription uses), so the reach is an exact
endpoint condition, not a penalty.

Run ``python examples/reaching_two_link_arm.py [--nodes 51] [--duration 0.4]``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.optimize

import pinped
from pinped import goals
from pinped.model.kinematics import SymbolicKinematics

MODEL = Path(__file__).resolve().parent.parent / "models" / "two_link_arm.urdf"
JOINTS = ("shoulder", "elbow")
HAND = "hand"


def hand_position(model) -> ca.Function:
    """CasADi Function q (2,) rad -> world position (3,) m of the hand point."""
    q = ca.SX.sym("q", model.nq)
    return ca.Function("hand", [q], [SymbolicKinematics(model, q).point(HAND, (0, 0, 0))])


def inverse_kinematics(model, target, q_start):
    """Joint angles (rad) within the URDF limits that put the hand on ``target`` (x, y) m,
    found from ``q_start``; raises ProblemError if the target is out of reach."""
    f = hand_position(model)
    lo, hi = model.pin.lowerPositionLimit, model.pin.upperPositionLimit
    res = scipy.optimize.least_squares(lambda q: np.asarray(f(q)).ravel()[:2] - target, q_start,
                                       bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    if np.max(np.abs(res.fun)) > 1e-10:
        raise pinped.ProblemError(f"target {tuple(target)} m is out of reach of the arm within its joint limits")
    return res.x


def build(nodes=51, duration=0.4, start=(0.0, 0.2), target=(0.17, 0.62)) -> pinped.Problem:
    """The reaching problem: from ``start`` (rad) at rest to the hand on ``target`` (m) at rest."""
    model = pinped.load_model(MODEL)
    problem = pinped.Problem(model, duration=duration, nodes=nodes, name="reaching-two-link-arm")
    q_end = inverse_kinematics(model, np.asarray(target, float), np.asarray(start, float))
    for j, joint in enumerate(JOINTS):
        i = model.coordinate_index(joint)
        effort = model.pin.effortLimit[i]
        problem.add_torque(joint, -effort, effort)
        problem.bound(f"q:{joint}", model.pin.lowerPositionLimit[i], model.pin.upperPositionLimit[i])
        problem.initial(f"q:{joint}", start[j])
        problem.initial(f"v:{joint}", 0.0)
        problem.final(f"q:{joint}", q_end[j])
        problem.final(f"v:{joint}", 0.0)
    problem.add_goal(goals.Effort())
    return problem


def main(nodes=51, duration=0.4, start=(0.0, 0.2), target=(0.17, 0.62), solver="newton", options=None,
         verbose=True) -> pinped.Solution:
    """Build and solve the reaching problem; print a short report when ``verbose``."""
    problem = build(nodes, duration, start, target)
    if options is None and solver == "newton":
        from pinped.solvers.newton import NewtonOptions

        options = NewtonOptions(verbose=verbose)
    solution = pinped.solve(problem, solver=solver, options=options)
    if verbose:
        hand = np.asarray(hand_position(problem.model)(solution.q[-1])).ravel()
        print(solution.status)
        print(f"effort = {solution.objective:.6g} N^2 m^2 s; hand at {hand[:2].round(6)} m; "
              f"peak torques {np.max(np.abs(solution.controls), axis=0).round(3)} N m")
    return solution


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=51)
    ap.add_argument("--duration", type=float, default=0.4)
    ap.add_argument("--solver", default="newton", choices=["newton", "ipopt"])
    a = ap.parse_args()
    main(a.nodes, a.duration, solver=a.solver)
