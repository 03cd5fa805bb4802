"""Warm starts: a saved Solution as the initial guess of a problem, on the same or another grid."""
from __future__ import annotations

import numpy as np

from .errors import InputError


def interpolate_solution(solution, problem):
    """Node-major x0 for ``problem`` from ``solution`` (linear interpolation in normalized time of
    every node variable). The variable layouts must match (same model and actuators)."""
    lay = problem.layout
    old = np.asarray(solution.x, float)
    if old.size % lay.size or old.size // lay.size != solution.nodes:
        raise InputError(f"warm start: the saved solution has {old.size} values for {solution.nodes} nodes; "
                         f"this problem has {lay.size} variables per node (different model or actuators?)")
    W = old.reshape(solution.nodes, lay.size)
    if solution.nodes == problem.nodes:
        return W.ravel().copy()
    s_old = np.linspace(0.0, 1.0, solution.nodes)
    s_new = np.linspace(0.0, 1.0, problem.nodes)
    return np.column_stack([np.interp(s_new, s_old, W[:, j]) for j in range(lay.size)]).ravel()
