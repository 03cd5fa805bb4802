"""Muscle-tendon paths: length, lengthening velocity and moment arms as CasADi expressions of q, v.

A path is the polyline through its points (straight segments, 3D lengths; the planar kinematics keep
the out-of-plane offsets constant). Point kinds (:mod:`pinped.muscles.spec`):

* fixed point: ``SymbolicKinematics.point(link, xyz)``;
* moving point: a point of ``link`` whose link-frame coordinates are polynomials of one coordinate
  (used for the quadriceps insertions, which OpenSim gives as splines);
* smooth via point (replaces OpenSim's conditional points, whose on/off switch makes length and
  moment arm jump): with s(q) = sig((q - lower)/width) sig((upper - q)/width), sig the logistic
  function (a factor is 1 for an infinite bound), the point used is
  ``X = (1 - s) M + s P``, P its location and M the midpoint of its two neighbours. With s = 0 the
  point lies on the chord of its neighbours and the path has the length it has without it; with
  s = 1 it is OpenSim's path; in between the length rises monotonically (|AX| + |XB| is convex along
  the segment M-P and minimal at M). Every expression is C-infinity, so Newton sees continuous
  derivatives of all orders.

Moment arm r_j = -dl/dq_j (m, or dimensionless on a prismatic joint): positive when tension produces
a positive generalized force, as OpenSim's ``computeMomentArm``.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .spec import MovingPoint, ViaPoint


def _logistic(x):
    return 1.0 / (1.0 + ca.exp(-x))


def via_weight(p: ViaPoint, q) -> ca.SX:
    """s(q) in (0, 1): how much of the via point is in the path."""
    s = ca.SX(1.0)
    qi = q[p.index]
    if np.isfinite(p.lower):
        s = s * _logistic((qi - p.lower) / p.width)
    if np.isfinite(p.upper):
        s = s * _logistic((p.upper - qi) / p.width)
    return s


def _located(kin, p):
    if isinstance(p, MovingPoint):
        qi = kin.q[p.index]
        local = ca.vertcat(*[sum(c * qi ** k for k, c in enumerate(cs)) for cs in p.coeffs])
        return kin.point(p.link, (0.0, 0.0, 0.0)) + kin.rotation(p.link) @ local
    return kin.point(p.link, p.xyz)


def path_points(kin, muscle) -> list:
    """World positions (3,) SX of the points of ``muscle``'s path, via points blended in."""
    pts = [_located(kin, p) for p in muscle.points]
    out = list(pts)
    for k, p in enumerate(muscle.points):
        if isinstance(p, ViaPoint):
            s = via_weight(p, kin.q)
            mid = 0.5 * (pts[k - 1] + pts[k + 1])
            out[k] = (1 - s) * mid + s * pts[k]
    return out


def mtu_length(kin, muscle) -> ca.SX:
    """Muscle-tendon length (m): the sum of the segment lengths of the path."""
    pts = path_points(kin, muscle)
    return sum(ca.norm_2(pts[i + 1] - pts[i]) for i in range(len(pts) - 1))


def mtu_lengths(model, kin) -> ca.SX:
    """Lengths (n_muscles,) of all muscles of ``model`` in ``model.muscles`` order."""
    return ca.vertcat(*[mtu_length(kin, m) for m in model.muscles])


def path_kinematics(model, kin, v):
    """(l (n_m,), ldot (n_m,), R (n_m, n)): lengths, lengthening velocities (m/s) and moment arms
    R = -dl/dq at ``kin.q`` with coordinate velocities ``v``; ldot = -R v."""
    l = mtu_lengths(model, kin)
    J = ca.jacobian(l, kin.q)
    return l, J @ v, -J


def path_function(model) -> ca.Function:
    """CasADi Function q (n,) -> (l (n_m,), R (n_m, n)), cached on the model."""
    fun = getattr(model, "_muscle_path_fun", None)
    if fun is None:
        from ..model.kinematics import SymbolicKinematics

        q = ca.SX.sym("q", model.nq)
        kin = SymbolicKinematics(model, q)
        l, _, R = path_kinematics(model, kin, ca.SX.zeros(model.nq))
        fun = ca.Function("muscle_paths", [q], [l, R], ["q"], ["length", "moment_arms"])
        model._muscle_path_fun = fun
    return fun
