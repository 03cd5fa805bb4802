"""Reaching against viscous joint friction (loads -friction * v, N m s) with a final goal on the hand
point (``node.point``, weight 1/m^2). Run ``python examples/reach_with_friction.py``."""
import casadi as ca
import pinped
from pinped import goals
from pinped.problems import model_path

TARGET = ca.DM([0.17, 0.62])  # m, world x y


def build(nodes=51, duration=0.5, friction=0.8, weight=1e4) -> pinped.Problem:
    model = pinped.load_model(model_path("two_link_arm.urdf"))
    problem = pinped.Problem(model, duration=duration, nodes=nodes, name="reach-with-friction")
    for i, (joint, start) in enumerate((("shoulder", 0.0), ("elbow", 0.6))):
        problem.add_torque(joint, -20.0, 20.0)                                   # N m
        problem.add_load(joint, lambda node, j=joint: -friction * node.v(j), name=f"friction_{joint}")
        problem.bound(f"q:{joint}", model.pin.lowerPositionLimit[i], model.pin.upperPositionLimit[i])
        problem.initial(f"q:{joint}", start)                                     # rad, from rest
        problem.initial(f"v:{joint}", 0.0)
        problem.final(f"v:{joint}", 0.0)                                         # to rest
    problem.add_goal(goals.Effort())                                             # N^2 m^2 s
    problem.add_goal(goals.Final(lambda node: ca.sumsqr(node.point("hand")[:2] - TARGET), name="miss"), weight)
    return problem


if __name__ == "__main__":
    solution = pinped.solve(build())
    print(solution.status, solution.goal_values, sep="\n")
