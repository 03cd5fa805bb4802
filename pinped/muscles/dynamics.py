"""Muscle forces, their generalized forces, and activation dynamics (Kaplan & Heegaard 2001, eq. 26-29).

Muscle-tendon unit with a rigid tendon (length l_slack) and the constant-width pennation model:
fibre width w = l_opt sin(alpha_opt), fibre length l_M = sqrt((l - l_slack)^2 + w^2),
cos(alpha) = (l - l_slack) / l_M, fibre lengthening velocity v_M = ldot cos(alpha). Tendon force
(eq. 26): ``F = F_max (a f_L(l_M/l_opt) f_V(v_M/(v_max l_opt)) + f_PE(l_M/l_opt)) cos(alpha)`` (N).
Generalized forces: tau = R^T F with R = -dl/dq the moment arms (N m).

Activation (eq. 27-29): adot = (u - a)(c1 u + c2) for u >= a, (u - a) c2 otherwise, with
c1 = 1/tau_rise - 1/tau_fall and c2 = 1/tau_fall. Eq. 27 is continuous at u = a but its derivatives
jump; we blend the two branches with H(u - a) ~ S(u - a) = (1 + tanh((u - a)/ACTIVATION_BLEND))/2:
``adot = (u - a)(c2 + c1 u S(u - a))``. The deviation from eq. 27 is (u - a) c1 u (S - H), largest
near |u - a| = 0.64 ACTIVATION_BLEND; see docs/models.md for the measured effect.
"""
from __future__ import annotations

import casadi as ca

from . import curves
from .path import path_kinematics

#: width (in activation units) of the tanh blend of the two branches of eq. 27
ACTIVATION_BLEND = 0.01


def fiber_kinematics(muscle, l, ldot):
    """(normalised fibre length, normalised fibre velocity, cos(pennation)) of one muscle from its
    muscle-tendon length l (m) and lengthening velocity ldot (m/s)."""
    lf = l - muscle.l_slack
    w = muscle.fiber_width
    if w > 0:
        lm = ca.sqrt(lf * lf + w * w)
        cos_a = lf / lm
    else:  # parallel-fibred: no pennation term (and no |.| kink at l = l_slack)
        lm, cos_a = lf, 1.0
    return lm / muscle.l_opt, ldot * cos_a / (muscle.v_max * muscle.l_opt), cos_a


def tendon_force(muscle, l, ldot, a):
    """Eq. 26 along the tendon (N) for activation a (SX scalars)."""
    ln, vn, cos_a = fiber_kinematics(muscle, l, ldot)
    fl = curves.active_force_length(ln)
    fv = curves.force_velocity(vn)
    return muscle.f_max * (a * fl * fv + curves.passive_force_length(ln)) * cos_a


def muscle_torques(model, kin, q, v, a) -> ca.SX:
    """Generalized forces (n,) of all muscles of ``model`` (``model.muscles`` order) at
    coordinates q (= ``kin.q``), velocities v and activations a (n_muscles,)."""
    del q  # kin already holds q; kept in the signature used by the transcription
    l, ldot, R = path_kinematics(model, kin, v)
    F = ca.vertcat(*[tendon_force(m, l[i], ldot[i], a[i]) for i, m in enumerate(model.muscles)])
    return R.T @ F


def activation_rate(model, u, a) -> ca.SX:
    """da/dt (n_muscles,) (1/s) of eq. 27-29, branches blended at u = a (see module docstring)."""
    rows = []
    for i, m in enumerate(model.muscles):
        c1 = 1.0 / m.tau_rise - 1.0 / m.tau_fall
        c2 = 1.0 / m.tau_fall
        d = u[i] - a[i]
        S = 0.5 * (1.0 + ca.tanh(d / ACTIVATION_BLEND))
        rows.append(d * (c2 + c1 * u[i] * S))
    return ca.vertcat(*rows)
