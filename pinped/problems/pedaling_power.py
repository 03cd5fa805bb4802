"""Joint powers and the work split per joint of a pedaling solution.

The muscle moment at a joint is the generalized force the muscles put on that coordinate,
tau_j(q, v, a) (``ModelFunctions.muscle_torques``, :mod:`pinped.model.functions`, N m); its power is
P_j = tau_j v_j (W). Over a window of nodes the work is the trapezoid of P_j in time (J), split into
its positive and negative parts (trapezoid of max(P_j, 0) and min(P_j, 0) at the nodes, per leg).
The positive work is also split by the direction of the moment: extensor (hip: tau < 0, the hip
coordinate is flexion; knee: tau > 0, the knee coordinate is 0 straight and negative flexed;
ankle: plantarflexor, tau < 0, the ankle coordinate is dorsiflexion) or flexor. The sum over the six
leg joints is the muscles' work on the skeleton: the load's work plus the change of kinetic and
potential energy over the window.
"""
from __future__ import annotations

import numpy as np

JOINTS = ("hip", "knee", "ankle")
SIDES = ("r", "l")
#: sign of an extensor (ankle: plantarflexor) moment in the model's coordinates
EXTENSOR_SIGN = {"hip": -1.0, "knee": 1.0, "ankle": -1.0}


def joint_moments(model, solution) -> dict:
    """{'hip_r': (moment (N,) N m, angular velocity (N,) rad/s), ...} of the muscles at each leg joint."""
    from ..model.functions import ModelFunctions

    f = ModelFunctions(model).muscle_torques
    q, v = np.asarray(solution.q, float), np.asarray(solution.v, float)
    a = np.asarray(solution.activation, float)
    tau = np.asarray(f.map(len(q))(q.T, v.T, a.T)).T  # (N, n)
    names = list(model.coordinate_names)
    return {f"{j}_{s}": (tau[:, names.index(f"{j}_{s}")], v[:, names.index(f"{j}_{s}")])
            for j in JOINTS for s in SIDES}


def joint_powers(model, solution) -> dict:
    """{'hip_r': (N,) W, ...}: muscle power tau_j v_j at each leg joint at every node."""
    return {k: tau * v for k, (tau, v) in joint_moments(model, solution).items()}


def work_split(time, moments, revolutions) -> dict:
    """Work per revolution (J), both legs summed, over nodes ``time`` (s) with ``moments``
    {'hip_r': (moment, velocity), ...} sampled there while the crank turns ``revolutions`` times:
    {'hip': {'net_J', 'positive_J', 'negative_J', 'positive_extensor_J', 'positive_flexor_J',
    'share_net', 'share_positive'}, ..., 'total_net_J', 'total_positive_J'}. Shares are of the sums
    over the three joints (net, positive)."""
    t = np.asarray(time, float)
    trap = lambda y: float(np.trapezoid(y, t)) / revolutions  # noqa: E731
    out = {}
    for j in JOINTS:
        rec = dict(net_J=0.0, positive_J=0.0, negative_J=0.0, positive_extensor_J=0.0, positive_flexor_J=0.0)
        for s in SIDES:
            tau, v = (np.asarray(x, float) for x in moments[f"{j}_{s}"])
            p = tau * v
            pos = np.maximum(p, 0.0)
            ext = np.sign(tau) == EXTENSOR_SIGN[j]
            rec["net_J"] += trap(p)
            rec["positive_J"] += trap(pos)
            rec["negative_J"] += trap(np.minimum(p, 0.0))
            rec["positive_extensor_J"] += trap(np.where(ext, pos, 0.0))
            rec["positive_flexor_J"] += trap(np.where(ext, 0.0, pos))
        out[j] = rec
    net = sum(out[j]["net_J"] for j in JOINTS)
    pos = sum(out[j]["positive_J"] for j in JOINTS)
    for j in JOINTS:
        out[j]["share_net"] = out[j]["net_J"] / net if net else float("nan")
        out[j]["share_positive"] = out[j]["positive_J"] / pos if pos else float("nan")
    out["total_net_J"], out["total_positive_J"] = float(net), float(pos)
    return out
