"""Work the muscles do at each joint: W_j = integral of tau_j v_j dt (J), tau the muscles'
generalized force on coordinate j (``ModelFunctions.muscle_torques``: sum of moment arm x tendon force) and
v_j its velocity, by the trapezoid rule over the chosen nodes of a solution."""
from __future__ import annotations

import numpy as np

#: joint groups of the split (both legs summed)
GROUPS = ("hip", "knee", "ankle")


def joint_work(functions, solution, nodes=None) -> dict:
    """{coordinate: muscle work (J) at that coordinate} over ``nodes`` (indices, default all) of a
    solution with activations; coordinates without a muscle moment are left out. ``functions``:
    the model's :class:`~pinped.model.functions.ModelFunctions` (e.g. ``problem.functions``)."""
    model = functions.model
    k = np.arange(len(solution.time)) if nodes is None else np.asarray(nodes)
    q, v = np.asarray(solution.q, float)[k], np.asarray(solution.v, float)[k]
    names = list(solution.muscle_names)
    act = np.asarray(solution.activation, float)[k]
    a = act[:, [names.index(m.name) for m in model.muscles]]
    tau = np.asarray(functions.muscle_torques.map(len(k))(q.T, v.T, a.T)).T  # (N, n)
    t = np.asarray(solution.time, float)[k]
    power = tau * v
    work = np.trapezoid(power, t, axis=0)
    return {c: float(work[i]) for i, c in enumerate(model.coordinate_names) if np.any(tau[:, i] != 0)}


def work_split(work: dict) -> dict:
    """Per joint group (hip, knee, ankle; both legs): its work (J) and its share of their sum:
    {joint_work_<g>_J, joint_work_share_<g>}."""
    out = {}
    sums = {g: sum(w for c, w in work.items() if c.split("_")[0] == g) for g in GROUPS}
    total = sum(sums.values())
    for g, w in sums.items():
        out[f"joint_work_{g}_J"] = w
    for g, w in sums.items():
        out[f"joint_work_share_{g}"] = w / total if total else float("nan")
    return out
