"""Foot-ground contact: smooth sphere / half-space forces as loads of a problem.

The force law is OpenSim's ``SmoothSphereHalfSpaceForce`` (Serrancoli et al. 2019, as implemented in
Simbody's ``SmoothSphereHalfSpaceForce``), written as CasADi expressions of q and v so that its
first and second derivatives are exact. For a sphere of radius r centred at c, against the
half-space through p0 with outward unit normal n (parameters: :mod:`pinped.model.contact`):

* indentation d = r - n.(c - p0) (m, > 0 in contact); contact point P = c - (r - d/2) n, the
  midway point of the two surfaces; v the velocity of the point of the sphere's link at P;
  penetration rate vn = -n.v, tangential velocity vt = v - (n.v) n;
* Hertz: k = stiffness^(2/3) / 2, fH = 4/3 k sqrt(r k) (d^2 + cf)^(3/4) (1/2 + tanh(bd d)/2);
* Hunt-Crossley: fN = fH (1 + 3/2 c vn) (1/2 + tanh(bv (vn + 2/(3 c)))/2) (fN = fH when c = 0);
* friction: vs = sqrt(|vt|^2 + cf), x = vs / vtrans,
  fF = fN (min(x, 1) (ud + 2 (us - ud) / (1 + x^2)) + uv vs), with OpenSim's min(x, 1) replaced by
  the smooth (x + 1 - sqrt((x - 1)^2 + w^2)) / 2 (w = ``friction_smoothing``; w = 0: the sharp min);
* force on the sphere's link at P: F = fN n - fF vt / vs (N, world frame); generalized force
  J_P(q)^T F with J_P the Jacobian of the link point at P.

Every model with ``<pinped:contact>`` elements gets these forces in its problems:
:class:`~pinped.problem.Problem` adds them as loads named ``contact_<coordinate>``
(``Problem(..., contact=False)`` leaves them out), through :meth:`~pinped.problem.Problem.add_load`,
so the transcription treats them as any other load.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

#: name prefix of the loads that carry the contact forces
LOAD_PREFIX = "contact_"


def smooth_min1(x, width):
    """min(x, 1), smoothed over ``width`` (exact ``fmin`` for width 0); at x = 1 it is 1 - width/2."""
    if width == 0:
        return ca.fmin(x, 1.0)
    return 0.5 * (x + 1.0 - ca.sqrt((x - 1.0) ** 2 + width ** 2))


def force_law(s, d, vn, vt):
    """(normal force N, friction force N, slip speed m/s) of sphere ``s`` at indentation ``d`` (m),
    penetration rate ``vn`` (m/s, > 0 into the half-space) and tangential velocity ``vt`` (3,) m/s."""
    cf = s.derivative_smoothing
    k = 0.5 * s.stiffness ** (2.0 / 3.0)
    fh = (4.0 / 3.0) * k * np.sqrt(s.radius * k) * (d ** 2 + cf) ** 0.75
    fh = fh * (0.5 + 0.5 * ca.tanh(s.hertz_smoothing * d))
    c = s.dissipation
    if c > 0:
        fn = fh * (1.0 + 1.5 * c * vn) * (0.5 + 0.5 * ca.tanh(s.hunt_crossley_smoothing * (vn + 2.0 / (3.0 * c))))
    else:
        fn = fh
    vs = ca.sqrt(ca.sumsqr(vt) + cf)
    x = vs / s.transition_velocity
    mu = smooth_min1(x, s.friction_smoothing) * (s.dynamic_friction + 2.0 * (s.static_friction - s.dynamic_friction)
                                                  / (1.0 + x ** 2)) + s.viscous_friction * vs
    return fn, fn * mu, vs


def sphere_force(s, kin, q, v):
    """(F (3,) SX force on the sphere's link, N, world frame; P (3,) SX point of application, m;
    tau (nq,) SX generalized force J_P^T F) of sphere ``s``; ``kin`` the SymbolicKinematics of q."""
    n = ca.SX(np.asarray(s.normal, float))
    c = kin.point(s.link, s.xyz)
    d = s.radius - ca.dot(n, c - ca.SX(np.asarray(s.point, float)))
    P = c - (s.radius - 0.5 * d) * n
    o = kin.point(s.link, (0.0, 0.0, 0.0))
    R = kin.rotation(s.link)
    Rdot = ca.reshape(ca.jtimes(ca.vec(R), q, v), 3, 3)
    vel = ca.jtimes(o, q, v) + Rdot @ (R.T @ (P - o))  # the link's point at P (P held fixed in the link)
    vnorm = ca.dot(n, vel)
    vt = vel - vnorm * n
    fn, ff, vs = force_law(s, d, -vnorm, vt)
    F = fn * n - ff * vt / vs
    tau = ca.jacobian(vel, v).T @ F  # vel is linear in v: its Jacobian is J_P(q)
    return F, P, tau


def contact_forces(model, kin, q, v, spheres=None):
    """Generalized forces (nq,) SX of the model's contact spheres (all, or those named)."""
    tau = ca.SX.zeros(model.nq)
    for s in _select(model, spheres):
        tau += sphere_force(s, kin, q, v)[2]
    return tau


def _select(model, spheres):
    allc = getattr(model, "contacts", ())
    if spheres is None:
        return allc
    names = {s.name for s in allc}
    from .errors import ProblemError

    for nm in spheres:
        if nm not in names:
            raise ProblemError(f"{model.where}: no contact sphere named '{nm}' "
                               f"(contact spheres: {', '.join(sorted(names)) or 'none'})")
    return tuple(s for s in allc if s.name in set(spheres))


def add_contact_loads(problem, spheres=None):
    """Add the contact forces of the model's spheres (all, or those named) to ``problem`` as loads
    ``contact_<coordinate>`` on every coordinate they act on; returns the loads. The expression is
    built once per node and shared by the loads of that node."""
    from .goals import NodeSymbols

    model = problem.model
    chosen = _select(model, spheres)
    if not chosen:
        return []
    key = ("pinped.contact", tuple(s.name for s in chosen))

    def generalized(node):
        cache = node.__dict__.setdefault("_pinped_cache", {})
        if key not in cache:
            lay = node._layout
            q, v = node.w[lay.q], node.w[lay.v]
            cache[key] = contact_forces(model, node.kinematics, q, v, [s.name for s in chosen])
        return cache[key]

    lay = problem.layout
    probe = generalized(NodeSymbols(lay, ca.SX.sym("w", lay.size), ca.SX.sym("t")))
    loads = []
    for i, c in enumerate(model.coordinate_names):
        if probe[i].is_zero():
            continue  # the spheres exert no force along this coordinate (another branch of the tree)
        loads.append(problem.add_load(c, lambda node, i=i: generalized(node)[i], name=f"{LOAD_PREFIX}{c}"))
    return loads


def contact_function(model) -> ca.Function:
    """CasADi Function (q, v) -> (F (3, n_spheres) forces on the links, N, world frame;
    P (3, n_spheres) points of application, m; tau (nq,) generalized forces), cached on the model."""
    fun = getattr(model, "_contact_fun", None)
    if fun is None:
        from .model.kinematics import SymbolicKinematics

        q, v = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nq)
        kin = SymbolicKinematics(model, q)
        out = [sphere_force(s, kin, q, v) for s in model.contacts]
        F = ca.horzcat(*[o[0] for o in out]) if out else ca.SX(3, 0)
        P = ca.horzcat(*[o[1] for o in out]) if out else ca.SX(3, 0)
        tau = sum((o[2] for o in out), ca.SX.zeros(model.nq))
        fun = ca.Function("contact", [q, v], [F, P, tau], ["q", "v"], ["F", "P", "tau"])
        model._contact_fun = fun
    return fun
