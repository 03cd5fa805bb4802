"""``<pinped:contact>`` elements: contact spheres against a ground half-space, their parsing and
validation, and their force law.

Format (direct children of ``<robot>``; SI units)::

    <pinped:contact name="heel_r" link="foot_r" xyz="-0.0133 -0.0279 0.0072" radius="0.035"
                    stiffness="3067776" dissipation="2" static_friction="0.8" dynamic_friction="0.8"
                    viscous_friction="0.5" transition_velocity="0.2"/>

A sphere of ``radius`` (m) centred at ``xyz`` (m, in ``link``'s frame) touches the half-space fixed
in the world through ``point`` (m, default ``0 0 0``) with outward ``normal`` (default: opposite to
gravity). The force law is OpenSim's ``SmoothSphereHalfSpaceForce`` (Serrancoli et al. 2019,
below); its parameters, with OpenSim's defaults where optional:

=========================  ==========  ==========================================================
``stiffness``              required    plane-strain modulus, N/m^2
``dissipation``            0           Hunt-Crossley dissipation, s/m
``static_friction``        0           static friction coefficient
``dynamic_friction``       0           dynamic friction coefficient
``viscous_friction``       0           viscous friction coefficient, s/m
``transition_velocity``    0.01        slip speed where the friction coefficient peaks, m/s
``derivative_smoothing``   1e-5        OpenSim's ``constant_contact_force``: added under the square
                                       roots of indentation and slip speed (m^2, m^2/s^2)
``hertz_smoothing``        300         steepness of the tanh switching the Hertz force on, 1/m
``hunt_crossley_smoothing``  50        steepness of the tanh of the Hunt-Crossley factor, s/m
``friction_smoothing``     0.01        width of the smooth min(v_slip / transition_velocity, 1) of
                                       the friction coefficient (pinped's; 0: OpenSim's sharp min,
                                       whose derivative jumps at the transition velocity)
=========================  ==========  ==========================================================

An unknown attribute is an error, so a typo does not pass silently.

The force law is OpenSim's ``SmoothSphereHalfSpaceForce`` (Serrancoli et al. 2019, as implemented in
Simbody's ``SmoothSphereHalfSpaceForce``), written as CasADi expressions of q and v so that its
first and second derivatives are exact. For a sphere of radius r centred at c, against the
half-space through p0 with outward unit normal n (parameters above):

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
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ModelError

NS = "{urn:pinped}"
#: optional parameters and their defaults (OpenSim's SmoothSphereHalfSpaceForce, friction_smoothing pinped's)
DEFAULTS = {"dissipation": 0.0, "static_friction": 0.0, "dynamic_friction": 0.0, "viscous_friction": 0.0,
            "transition_velocity": 0.01, "derivative_smoothing": 1e-5, "hertz_smoothing": 300.0,
            "hunt_crossley_smoothing": 50.0, "friction_smoothing": 0.01}
_POSITIVE = ("radius", "stiffness", "transition_velocity", "derivative_smoothing", "hertz_smoothing",
             "hunt_crossley_smoothing")
_ATTRS = ("name", "link", "xyz", "radius", "stiffness", "normal", "point") + tuple(DEFAULTS)


@dataclass(frozen=True)
class ContactSphere:
    """A contact sphere of ``link`` against the world half-space (``point``, unit ``normal``);
    parameters as in the module docstring (SI units)."""

    name: str
    link: str
    xyz: tuple
    radius: float
    stiffness: float
    normal: tuple
    point: tuple
    dissipation: float
    static_friction: float
    dynamic_friction: float
    viscous_friction: float
    transition_velocity: float
    derivative_smoothing: float
    hertz_smoothing: float
    hunt_crossley_smoothing: float
    friction_smoothing: float


def _vector(e, attr, w, default=None):
    text = e.get(attr)
    if text is None:
        return default
    try:
        vals = tuple(float(t) for t in text.split())
    except ValueError:
        vals = ()
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise ModelError(f"{w} {attr}: expected 3 finite numbers, got '{text}'")
    return vals


def _contact(e, model, links, where):
    name = e.get("name")
    if not name:
        raise ModelError(f"{where}: <pinped:contact> without a 'name' attribute")
    w = f"{where}: <pinped:contact name='{name}'>"
    extra = sorted(set(e.attrib) - set(_ATTRS))
    if extra:
        raise ModelError(f"{w}: unknown attribute '{extra[0]}' (allowed: {', '.join(_ATTRS)})")
    for a in ("link", "xyz", "radius", "stiffness"):
        if e.get(a) is None:
            raise ModelError(f"{w}: missing attribute '{a}'")
    if e.get("link") not in links:
        raise ModelError(f"{w}: link='{e.get('link')}' names no link of the model")
    vals = {}
    for a in ("radius", "stiffness") + tuple(DEFAULTS):
        text = e.get(a)
        if text is None:
            vals[a] = DEFAULTS[a]
            continue
        try:
            x = float(text)
        except ValueError:
            raise ModelError(f"{w} {a}: expected a number, got '{text}'") from None
        ok = math.isfinite(x) and (x > 0 if a in _POSITIVE else x >= 0)
        if not ok:
            raise ModelError(f"{w} {a}: expected a {'positive' if a in _POSITIVE else 'non-negative'} "
                             f"finite number, got '{text}'")
        vals[a] = x
    g = np.asarray(model.pin.gravity.linear, float)
    up = tuple(-g / np.linalg.norm(g)) if np.linalg.norm(g) > 0 else None
    normal = _vector(e, "normal", w, up)
    if normal is None:
        raise ModelError(f"{w}: no 'normal' and no gravity to take the ground's normal from; give normal='0 1 0'")
    size = float(np.linalg.norm(normal))
    if size < 1e-9:
        raise ModelError(f"{w} normal='{e.get('normal')}': a zero vector has no direction")
    return ContactSphere(name=name, link=e.get("link"), xyz=_vector(e, "xyz", w),
                         normal=tuple(float(x) / size for x in normal),
                         point=_vector(e, "point", w, (0.0, 0.0, 0.0)), **vals)


def parse_contacts(root, model) -> tuple:
    """The contact spheres declared in the model file, in file order (a tuple of :class:`ContactSphere`)."""
    links = set(model.link_names)
    out, seen = [], set()
    for e in root.findall(f"{NS}contact"):
        c = _contact(e, model, links, model.where)
        if c.name in seen:
            raise ModelError(f"{model.where}: two <pinped:contact> elements are named '{c.name}'")
        seen.add(c.name)
        out.append(c)
    return tuple(out)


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
    for s in select_spheres(model, spheres):
        tau += sphere_force(s, kin, q, v)[2]
    return tau


def select_spheres(model, spheres):
    """The model's contact spheres (all, or those named; ModelError for an unknown name)."""
    allc = getattr(model, "contacts", ())
    if spheres is None:
        return allc
    names = {s.name for s in allc}
    from ..errors import ModelError

    for nm in spheres:
        if nm not in names:
            raise ModelError(f"{model.where}: no contact sphere named '{nm}' "
                               f"(contact spheres: {', '.join(sorted(names)) or 'none'})")
    return tuple(s for s in allc if s.name in set(spheres))


def contact_function(model) -> ca.Function:
    """CasADi Function (q, v) -> (F (3, n_spheres) forces on the links, N, world frame;
    P (3, n_spheres) points of application, m; tau (nq,) generalized forces); built anew each call
    (the Model is immutable: nothing is cached on it)."""
    from .kinematics import SymbolicKinematics

    q, v = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nq)
    kin = SymbolicKinematics(model, q)
    out = [sphere_force(s, kin, q, v) for s in model.contacts]
    F = ca.horzcat(*[o[0] for o in out]) if out else ca.SX(3, 0)
    P = ca.horzcat(*[o[1] for o in out]) if out else ca.SX(3, 0)
    tau = sum((o[2] for o in out), ca.SX.zeros(model.nq))
    return ca.Function("contact", [q, v], [F, P, tau], ["q", "v"], ["F", "P", "tau"])

