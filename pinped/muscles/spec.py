"""Parsing and validation of ``<pinped:muscle>`` elements into frozen muscle specs.

Format (direct children of ``<robot>``; lengths m, forces N, angles rad, times s)::

    <pinped:muscle name="VAS_r" f_max="5000" l_opt="0.1077" l_slack="0.1168" pennation="0.0524"
                   v_max="10" tau_rise="0.015" tau_fall="0.06">
      <pinped:point  link="thigh_r" xyz="0.029 -0.193 0.031"/>
      <pinped:via    link="thigh_r" xyz="0.034 -0.404 0.006" coordinate="knee_r" range="-inf -1.42" width="0.1"/>
      <pinped:moving link="shank_r" coordinate="knee_r" x="c0 c1 ..." y="c0 ..." z="c0"/>
    </pinped:muscle>

``f_max`` max isometric force, ``l_opt`` optimal fibre length, ``l_slack`` tendon slack length,
``pennation`` pennation angle at l_opt (0 <= pennation < pi/2), ``v_max`` max contraction velocity in
l_opt/s, ``tau_rise``/``tau_fall`` activation/deactivation time constants. Path elements, in path
order (at least two): ``point`` a fixed point of ``link``; ``moving`` a point of ``link`` whose
coordinates are polynomials of ``coordinate`` (ascending coefficients, rad); ``via`` a smooth via
point, in the path while ``coordinate`` lies in ``range`` (bounds may be ``-inf``/``inf``), faded in
and out over ``width`` rad (see :mod:`pinped.muscles.path`); it needs non-via neighbours.

:func:`check_paths` rejects paths with a zero-length segment (no moment arm) at the reference pose
or anywhere over a crank revolution.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError

NS = "{urn:pinped}"
PARAMETERS = ("f_max", "l_opt", "l_slack", "pennation", "v_max", "tau_rise", "tau_fall")


@dataclass(frozen=True)
class FixedPoint:
    """A path point fixed in ``link`` (xyz in m, link frame)."""

    link: str
    xyz: tuple


@dataclass(frozen=True)
class MovingPoint:
    """A path point of ``link`` at (x(q), y(q), z(q)), polynomials of coordinate ``coordinate``
    (index ``index``) with ascending coefficients ``coeffs`` = (cx, cy, cz) (m, m/rad, ...)."""

    link: str
    coordinate: str
    index: int
    coeffs: tuple


@dataclass(frozen=True)
class ViaPoint:
    """A smooth via point fixed in ``link``: in the path while coordinate ``index`` is within
    [lower, upper] (rad), faded over ``width`` rad at each finite bound."""

    link: str
    xyz: tuple
    coordinate: str
    index: int
    lower: float
    upper: float
    width: float


@dataclass(frozen=True)
class Muscle:
    """A Hill muscle with rigid tendon (SI units, see the module docstring for the attributes)."""

    name: str
    f_max: float
    l_opt: float
    l_slack: float
    pennation: float
    v_max: float
    tau_rise: float
    tau_fall: float
    points: tuple

    @property
    def fiber_width(self) -> float:
        """Constant fibre width (m) of the constant-width pennation model: l_opt sin(pennation)."""
        return self.l_opt * math.sin(self.pennation)


def _number(text, what):
    try:
        x = float(text)
    except (TypeError, ValueError):
        raise ModelError(f"{what}: expected a number, got '{text}'") from None
    return x


def _numbers(text, what, n=None):
    toks = (text or "").split()
    try:
        vals = tuple(float(t) for t in toks)
    except ValueError:
        raise ModelError(f"{what}: expected numbers, got '{text}'") from None
    if (n is not None and len(vals) != n) or not vals or not all(math.isfinite(v) for v in vals):
        raise ModelError(f"{what}: expected {n or 'one or more'} finite numbers, got '{text}'")
    return vals


def _check_attrs(e, allowed, what):
    extra = sorted(set(e.attrib) - set(allowed))
    if extra:
        raise ModelError(f"{what}: unknown attribute '{extra[0]}' (allowed: {', '.join(allowed)})")
    for a in allowed:
        if e.get(a) is None and a not in ("name",):
            raise ModelError(f"{what}: missing attribute '{a}'")


def _point(e, k, model, links, w):
    kind = e.tag[len(NS):] if e.tag.startswith(NS) else e.tag
    what = f"{w} path element {k + 1} <pinped:{kind}>"
    spec = {"point": ("link", "xyz"), "moving": ("link", "coordinate", "x", "y", "z"),
            "via": ("link", "xyz", "coordinate", "range", "width")}
    if kind not in spec:
        raise ModelError(f"{w}: unknown child <{kind}>; expected <pinped:point>, <pinped:moving> or <pinped:via>")
    _check_attrs(e, spec[kind], what)
    link = e.get("link")
    if link not in links:
        raise ModelError(f"{what}: link='{link}' names no link of the model")
    if kind == "point":
        return FixedPoint(link, _numbers(e.get("xyz"), f"{what} xyz", 3))
    coord = e.get("coordinate")
    if coord not in model.coordinate_names:
        raise ModelError(f"{what}: coordinate='{coord}' names no coordinate "
                         f"(coordinates: {', '.join(model.coordinate_names)})")
    idx = model.coordinate_names.index(coord)
    if kind == "moving":
        return MovingPoint(link, coord, idx, tuple(_numbers(e.get(a), f"{what} {a}") for a in "xyz"))
    xyz = _numbers(e.get("xyz"), f"{what} xyz", 3)
    toks = e.get("range").split()
    try:
        lo, hi = (float(t) for t in toks)
    except ValueError:
        raise ModelError(f"{what} range: expected two numbers 'lower upper' (-inf/inf allowed), "
                         f"got '{e.get('range')}'") from None
    if math.isnan(lo) or math.isnan(hi) or not lo < hi or (math.isinf(lo) and math.isinf(hi)):
        raise ModelError(f"{what} range: need lower < upper and at least one finite bound, got '{e.get('range')}'")
    width = _number(e.get("width"), f"{what} width")
    if not (math.isfinite(width) and width > 0):
        raise ModelError(f"{what} width: expected a positive number of rad, got '{e.get('width')}'")
    return ViaPoint(link, xyz, coord, idx, lo, hi, width)


def _muscle(e, model, links, where):
    name = e.get("name")
    w = f"{where}: <pinped:muscle name='{name}'>"
    if not name:
        raise ModelError(f"{where}: <pinped:muscle> without a 'name' attribute")
    _check_attrs(e, ("name",) + PARAMETERS, w)
    vals = {}
    for a in PARAMETERS:
        x = _number(e.get(a), f"{w} {a}")
        ok = 0 <= x < math.pi / 2 if a == "pennation" else (math.isfinite(x) and x > 0)
        if not ok:
            need = "an angle in [0, pi/2) rad" if a == "pennation" else "a positive finite number"
            raise ModelError(f"{w} {a}: expected {need}, got '{e.get(a)}'")
        vals[a] = x
    points = tuple(_point(c, k, model, links, w) for k, c in enumerate(e))
    if len(points) < 2:
        raise ModelError(f"{w}: needs at least 2 path points, has {len(points)}")
    for k, p in enumerate(points):
        if isinstance(p, ViaPoint):
            if k == 0 or k == len(points) - 1:
                raise ModelError(f"{w} path element {k + 1} <pinped:via>: a via point cannot be the first or last point")
            if isinstance(points[k - 1], ViaPoint) or isinstance(points[k + 1], ViaPoint):
                raise ModelError(f"{w} path element {k + 1} <pinped:via>: the neighbours of a via point must be "
                                 "<pinped:point> or <pinped:moving>")
    return Muscle(name=name, points=points, **vals)


def parse_muscles(root, model) -> tuple:
    """The muscles declared in the model file, in file order (a tuple of :class:`Muscle`)."""
    links = set(model.link_names)
    out, seen = [], set()
    for e in root.findall(f"{NS}muscle"):
        m = _muscle(e, model, links, model.where)
        if m.name in seen:
            raise ModelError(f"{model.where}: two <pinped:muscle> elements are named '{m.name}'")
        seen.add(m.name)
        out.append(m)
    return tuple(out)


#: shortest path segment (m): below it the length's derivatives (moment arms) are undefined
MIN_SEGMENT = 1e-6


def _segments(muscle):
    """Index pairs (j, k) of the path points whose distance enters the muscle length."""
    via = [isinstance(p, ViaPoint) for p in muscle.points]
    pairs = [(k, k + 1) for k in range(len(via) - 1) if not (via[k] or via[k + 1])]
    for k, v in enumerate(via):
        if v:
            pairs += [(k - 1, k), (k, k + 1), (k - 1, k + 1)]
    return pairs


def check_paths(model, poses):
    """Raise ModelError if a path point is not finite or a path segment is shorter than
    MIN_SEGMENT (zero length: length and moment arms undefined) at one of the ``poses``
    [(label, q (n,))] (the model loader checks the reference pose and, for a closed chain, poses
    over a revolution of each crank-like coordinate)."""
    if not model.muscles:
        return
    import pinocchio as pin

    pm = model.pin
    data = pm.createData()
    for label, q in poses:
        pin.framesForwardKinematics(pm, data, q)
        for m in model.muscles:
            pts = []
            for p in m.points:
                with np.errstate(all="ignore"):  # huge coefficients: caught as non-finite below
                    local = (np.array([sum(c * q[p.index] ** k for k, c in enumerate(cs)) for cs in p.coeffs])
                             if isinstance(p, MovingPoint) else np.asarray(p.xyz))
                pts.append(data.oMf[model.frame_id(p.link)].act(local))
            w = f"{model.where}: <pinped:muscle name='{m.name}'>"
            for k, x in enumerate(pts):
                if not np.all(np.isfinite(x)):
                    raise ModelError(f"{w} path element {k + 1}: the point is not finite at {label}")
            for j, k in _segments(m):
                with np.errstate(over="ignore"):
                    d = float(np.linalg.norm(pts[k] - pts[j]))
                if not math.isfinite(d):
                    raise ModelError(f"{w}: path elements {j + 1} and {k + 1} are too far apart at {label} "
                                     "(distance overflows); check their coordinates")
                if d < MIN_SEGMENT:
                    raise ModelError(f"{w}: path elements {j + 1} and {k + 1} coincide at {label} (distance "
                                     f"{d:.1e} m): a zero-length path segment has no direction, so the moment "
                                     "arms are undefined there; move the points apart")
