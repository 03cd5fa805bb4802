"""Gait figures of a walking solution: ground reaction forces and muscle activations over the gait
cycle (``pinped plot`` on a result of ``pinped solve walking``).

A half-cycle solution with left/right symmetry (x_r(t + T) = x_l(t)) is unfolded into a full
gait cycle of the right leg: its values over the first half, then the left leg's over the same
half. The x axis is % of the gait cycle from the start of the solution.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .emg import leg_muscles


def full_cycle(time, right, left):
    """(% gait cycle (2N - 1,), the right leg's values over the full cycle) from a half cycle."""
    T = float(time[-1] - time[0])
    pct = np.concatenate([time - time[0], T + time[1:] - time[0]]) / (2 * T) * 100.0
    return pct, np.concatenate([right, left[1:]])


def gait_figure(problem, solution, grf) -> Figure:
    """Vertical and horizontal ground reaction (N, per body weight on the right axis) and the right
    leg's muscle activations over the full gait cycle; ``grf`` (N, foot, axis): the ground reactions
    at the nodes (:func:`pinped.problems.walking.ground_reactions`)."""
    model = problem.model
    weight = sum(model.pin.inertias[i].mass for i in range(model.pin.njoints)) * float(np.linalg.norm(model.pin.gravity.linear))
    muscles = leg_muscles(solution.muscle_names, "r")
    rows = 1 + -(-len(muscles) // 3)
    fig = Figure(figsize=(10, 2.4 * rows + 0.6), layout="constrained")
    grid = fig.add_gridspec(rows, 3)
    ax = fig.add_subplot(grid[0, :])
    t = solution.time
    for axis, label, style in ((1, "vertical", "-"), (0, "horizontal", "--")):
        pct, y = full_cycle(t, grf[:, 0, axis], grf[:, 1, axis])
        ax.plot(pct, y / weight, style, color="C0", label=f"{label}, right foot")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlim(0, 100)
    ax.set_ylabel("ground reaction (body weights)")
    ax.set_title(f"{solution.problem}: ground reaction forces (right foot; body weight {weight:.0f} N)")
    ax.legend(loc="upper right", fontsize="small")
    for k, (name, title) in enumerate(muscles):
        a = fig.add_subplot(grid[1 + k // 3, k % 3])
        left = name[:-2] + "_l"
        pct, y = full_cycle(t, solution.activation[:, solution.muscle_names.index(name)],
                            solution.activation[:, solution.muscle_names.index(left)])
        a.plot(pct, y, color="C3", lw=1.8)
        a.set_title(title)
        a.set_xlim(0, 100)
        a.set_ylim(0, 1.05)
        if k // 3 == rows - 2:
            a.set_xlabel("gait cycle (%)")
        if k % 3 == 0:
            a.set_ylabel("activation")
    return fig
