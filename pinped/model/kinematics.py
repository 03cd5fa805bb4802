"""Symbolic (CasADi) forward kinematics built from a Pinocchio model.

Why not Pinocchio here: the pip wheel of Pinocchio has neither CasADi scalars nor second-order
kinematic derivatives, and loop closures and muscle paths need exact Hessians (muscle moment arms
need third derivatives of path length). So we rebuild the joint tree of the *Pinocchio-parsed* model
(joint placements, axes, frame placements) as CasADi expressions; the tests check them against
Pinocchio's ``framesForwardKinematics`` and ``getFrameJacobian`` to machine precision.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from ..errors import ModelError


def _rot(axis, angle):
    """Rotation matrix (3x3 SX) about a unit axis by ``angle`` (Rodrigues)."""
    ax = np.asarray(axis, float)
    K = ca.SX(np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]]))
    return ca.SX.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def joint_axis(jmodel):
    """("R" revolute or "P" prismatic, unit axis (3,)) of a 1-DOF Pinocchio joint model."""
    short = jmodel.shortname()
    for key, ax in (("RX", (1, 0, 0)), ("RY", (0, 1, 0)), ("RZ", (0, 0, 1))):
        if short == f"JointModel{key}":
            return "R", np.array(ax, float)
    for key, ax in (("PX", (1, 0, 0)), ("PY", (0, 1, 0)), ("PZ", (0, 0, 1))):
        if short == f"JointModel{key}":
            return "P", np.array(ax, float)
    if short == "JointModelRevoluteUnaligned":
        return "R", np.array(jmodel.extract().axis, float)
    if short == "JointModelPrismaticUnaligned":
        return "P", np.array(jmodel.extract().axis, float)
    raise ModelError(f"unsupported joint type {short}")


class SymbolicKinematics:
    """World placements of every joint as CasADi expressions of the symbol ``q`` (n,)."""

    def __init__(self, model, q: ca.SX):
        pm = model.pin
        self.model = model
        self.q = q
        self.R = [ca.SX.eye(3)]
        self.p = [ca.SX.zeros(3)]
        for i in range(1, pm.njoints):
            kind, axis = joint_axis(pm.joints[i])
            par = pm.parents[i]
            M = pm.jointPlacements[i]
            R = self.R[par] @ ca.SX(M.rotation)
            p = self.p[par] + self.R[par] @ ca.SX(M.translation)
            qi = q[pm.joints[i].idx_q]
            if kind == "R":
                R = R @ _rot(axis, qi)
            else:
                p = p + R @ ca.SX(axis) * qi
            self.R.append(R)
            self.p.append(p)

    def point(self, link: str, xyz) -> ca.SX:
        """World position (3,) of a point given in ``link``'s frame (m)."""
        f = self.model.pin.frames[self.model.frame_id(link)]
        R, p = self.R[f.parentJoint], self.p[f.parentJoint]
        local = f.placement.act(np.asarray(xyz, float))
        return p + R @ ca.SX(local)

    def rotation(self, link: str) -> ca.SX:
        f = self.model.pin.frames[self.model.frame_id(link)]
        return self.R[f.parentJoint] @ ca.SX(f.placement.rotation)

    def closure(self) -> ca.SX:
        """Loop-closure residual phi(q) (n_closure,): in-plane components of point - to_point."""
        rows = []
        for lp in self.model.loops:
            d = self.point(lp.link, lp.xyz) - self.point(lp.to_link, lp.to_xyz)
            rows += [d[a] for a in self.model.plane_axes]
        return ca.vertcat(*rows) if rows else ca.SX(0, 1)


def closure_function(model) -> ca.Function:
    """A new CasADi Function phi(q) -> (phi (n_closure,), its Jacobian); a
    :class:`~pinped.model.functions.ModelFunctions` keeps one per model."""
    q = ca.SX.sym("q", model.nq)
    phi = SymbolicKinematics(model, q).closure()
    return ca.Function("closure", [q], [phi, ca.jacobian(phi, q)])


def choose_independent(model, q0, closure=None) -> list:
    """Pick one coordinate per degree of freedom whose complement makes the closure Jacobian
    invertible at ``q0`` (column-pivoted QR on the closure Jacobian; first coordinates preferred).
    ``closure``: the model's :func:`closure_function` (built here if None)."""
    if not model.loops:
        return list(range(model.nq))
    import scipy.linalg as sla

    _, J = (closure or closure_function(model))(q0)
    J = np.asarray(J)
    _, _, piv = sla.qr(J, pivoting=True)
    dependent = set(piv[: model.n_closure].tolist())
    return [i for i in range(model.nq) if i not in dependent]


def solve_closure(model, q_guess, fixed=None, tol=1e-12, max_iter=50, closure=None):
    """Newton solve of phi(q) = 0 for the dependent coordinates, the ``fixed`` (default:
    independent) coordinates held at their values in ``q_guess``. Returns (q, |phi|_inf).
    ``closure``: the model's :func:`closure_function` (built here if None; pass
    ``ModelFunctions.closure`` when solving often)."""
    q = np.array(q_guess, float)
    if not model.loops:
        return q, 0.0
    fixed = model.independent if fixed is None else fixed
    dep = [i for i in range(model.nq) if i not in set(fixed)]
    fun = closure or closure_function(model)
    res = np.inf
    for _ in range(max_iter):
        phi, J = fun(q)
        phi = np.asarray(phi).ravel()
        res = float(np.max(np.abs(phi)))
        if res <= tol:
            break
        Jd = np.asarray(J)[:, dep]
        step = np.linalg.lstsq(Jd, -phi, rcond=None)[0]
        lim = np.max(np.abs(step))
        if lim > 0.5:  # keep Newton steps small so the branch near q_guess is kept
            step *= 0.5 / lim
        q[dep] += step
    return q, res


def closure_rates_function(model) -> ca.Function:
    """A new CasADi Function (q, v, qdd) -> (phi, Jphi, Jphi v, Jphi qdd + dJphi v); a
    :class:`~pinped.model.functions.ModelFunctions` keeps one per model."""
    q, v, a = (ca.SX.sym(s, model.nq) for s in ("q", "v", "a"))
    phi = SymbolicKinematics(model, q).closure()
    J = ca.jacobian(phi, q)
    vel = J @ v
    return ca.Function("closure_rates", [q, v, a], [phi, J, vel, ca.jtimes(vel, q, v) + J @ a])
