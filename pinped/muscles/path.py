"""Muscle-tendon paths: length, lengthening velocity and moment arms as CasADi expressions of q, v.

A path is the polyline through its points (straight segments, 3D lengths; the planar kinematics keep
the out-of-plane offsets constant). Point kinds (:mod:`pinped.muscles.spec`):

* fixed point: ``SymbolicKinematics.point(link, xyz)``;
* moving point: a point of ``link`` whose link-frame coordinates are polynomials of one coordinate
  (used for the quadriceps insertions, which OpenSim gives as splines);
* smooth via point (replaces OpenSim's conditional points, whose on/off switch makes length and
  moment arm jump): with s(q) = sig((q - lower)/width) sig((upper - q)/width), sig the logistic
  function (a factor is 1 for an infinite bound), the two segments A-P-B through the via point P
  count as ``s (|AP| + |PB|) + (1 - s) |AB|``: the length without the point for s = 0, OpenSim's
  with it for s = 1, C-infinity in between. Neighbours of a via point are never via points, so the
  contributions of several via points add up. (Blending the point's position instead, from the
  chord of A and B to P, was tried and rejected: its moment arm deviates by dl/dX (P - M) s', up to
  12 mm for RF, against Delta s' here, Delta = |AP| + |PB| - |AB|, about 3 mm.)

Moment arm r_j = -dl/dq_j (m, or dimensionless on a prismatic joint): positive when tension produces
a positive generalized force, as OpenSim's ``computeMomentArm``.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .spec import MovingPoint, ViaPoint


def _logistic(x):
    """1 / (1 + exp(-x)), written with tanh so that neither it nor its derivatives overflow."""
    return 0.5 * (1.0 + ca.tanh(0.5 * x))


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


def _points(kin, muscle) -> list:
    return [_located(kin, p) for p in muscle.points]


def path_points(kin, muscle) -> list:
    """World positions (3,) SX of the points of ``muscle``'s path, for drawing: a via point is shown
    at (1 - s) M + s P (M the midpoint of its neighbours), on the chord when out of the path."""
    pts = _points(kin, muscle)
    out = list(pts)
    for k, p in enumerate(muscle.points):
        if isinstance(p, ViaPoint):
            s = via_weight(p, kin.q)
            out[k] = (1 - s) * 0.5 * (pts[k - 1] + pts[k + 1]) + s * pts[k]
    return out


def mtu_length(kin, muscle) -> ca.SX:
    """Muscle-tendon length (m): segment lengths summed, via points blended in (module docstring)."""
    pts = _points(kin, muscle)
    via = [isinstance(p, ViaPoint) for p in muscle.points]
    total = ca.SX(0.0)
    for k in range(len(pts) - 1):
        if not (via[k] or via[k + 1]):
            total += ca.norm_2(pts[k + 1] - pts[k])
    for k, p in enumerate(muscle.points):
        if via[k]:
            A, P, B = pts[k - 1], pts[k], pts[k + 1]
            s = via_weight(p, kin.q)
            total += s * (ca.norm_2(P - A) + ca.norm_2(B - P)) + (1 - s) * ca.norm_2(B - A)
    return total


def mtu_lengths(model, kin) -> ca.SX:
    """Lengths (n_muscles,) of all muscles of ``model`` in ``model.muscles`` order."""
    return ca.vertcat(*[mtu_length(kin, m) for m in model.muscles])


def path_kinematics(model, kin, v):
    """(l (n_m,), ldot (n_m,), R (n_m, n)): lengths, lengthening velocities (m/s) and moment arms
    R = -dl/dq at ``kin.q`` with coordinate velocities ``v``; ldot = -R v."""
    l = mtu_lengths(model, kin)
    J = ca.jacobian(l, kin.q)
    return l, J @ v, -J
