"""Parsing and validation of ``<pinped:contact>`` elements: contact spheres against a ground half-space.

Format (direct children of ``<robot>``; SI units)::

    <pinped:contact name="heel_r" link="foot_r" xyz="-0.0133 -0.0279 0.0072" radius="0.035"
                    stiffness="3067776" dissipation="2" static_friction="0.8" dynamic_friction="0.8"
                    viscous_friction="0.5" transition_velocity="0.2"/>

A sphere of ``radius`` (m) centred at ``xyz`` (m, in ``link``'s frame) touches the half-space fixed
in the world through ``point`` (m, default ``0 0 0``) with outward ``normal`` (default: opposite to
gravity). The force law is OpenSim's ``SmoothSphereHalfSpaceForce`` (Serrancoli et al. 2019,
:mod:`pinped.contact`); its parameters, with OpenSim's defaults where optional:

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
"""
from __future__ import annotations

import math
from dataclasses import dataclass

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
