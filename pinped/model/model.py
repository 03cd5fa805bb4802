"""URDF -> Pinocchio model, plus the pinped elements that URDF cannot express.

pinped elements live in the same file under the XML namespace ``urn:pinped`` (prefix ``pinped:``);
URDF parsers ignore them. Recognised elements, all direct children of ``<robot>``:

``<pinped:gravity xyz="0 -9.81 0"/>``
    gravity in the world frame, m/s^2 (default: Pinocchio's, 0 0 -9.81).
``<pinped:plane axes="x y"/>``
    the world axes of the plane of motion; loop closures constrain these components only.
``<pinped:loop name="N" link="A" xyz="..." to_link="B" to_xyz="..."/>``
    point ``xyz`` (m, in link A's frame) coincides with point ``to_xyz`` of link B: a pin joint
    that closes a kinematic loop.
``<pinped:independent joints="j1 j2"/>``
    the coordinates whose trapezoidal defects are collocated (one per degree of freedom); the others
    follow from the loop closures at every node. Chosen automatically when absent.
``<pinped:pose><pinped:joint name="j" value="rad"/>...</pinped:pose>``
    a reference configuration near which loop closures are solved (default: zeros).
``<pinped:muscle ...>``
    Hill muscles with path points; parsed by :mod:`pinped.muscles`.

URDF ``continuous`` joints are read as revolute joints without limits so that every coordinate is a
plain angle (nq == nv); joints with more than one degree of freedom are rejected.
"""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ModelError

NS = "urn:pinped"
_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Loop:
    """A loop closure: point ``xyz`` of ``link`` pinned to point ``to_xyz`` of ``to_link`` (m)."""

    name: str
    link: str
    xyz: tuple
    to_link: str
    to_xyz: tuple


@dataclass
class Model:
    """An immutable description of a multibody model; evaluation workspaces live elsewhere.

    Attributes: ``pin`` the Pinocchio model (nq == nv == n coordinates, SI units);
    ``coordinate_names`` joint names in Pinocchio's q order; ``loops``; ``plane_axes`` world-axis
    indices constrained by each loop; ``independent`` indices of the collocated coordinates;
    ``reference_pose`` (n,) rad; ``muscles`` tuple of muscle specs (empty without muscles);
    ``path`` the file it came from (None when built from a string).
    """

    pin: pin.Model
    coordinate_names: list
    loops: list
    plane_axes: tuple
    independent: list
    reference_pose: np.ndarray
    path: Path | None = None
    muscles: tuple = ()
    urdf_text: str = field(default="", repr=False)

    @property
    def nq(self) -> int:
        return self.pin.nq

    @property
    def n_closure(self) -> int:
        """Number of scalar closure equations (loops x plane axes)."""
        return len(self.loops) * len(self.plane_axes)

    @property
    def dof(self) -> int:
        return self.nq - self.n_closure

    @property
    def link_names(self) -> list:
        return [f.name for f in self.pin.frames if f.type == pin.FrameType.BODY]

    def coordinate_index(self, name: str) -> int:
        try:
            return self.coordinate_names.index(name)
        except ValueError:
            raise ModelError(f"{self.where}: no coordinate named '{name}' (coordinates: "
                             f"{', '.join(self.coordinate_names)})") from None

    @property
    def where(self) -> str:
        return str(self.path) if self.path else "<model>"

    def frame_id(self, link: str) -> int:
        if not self.pin.existFrame(link, pin.FrameType.BODY):
            raise ModelError(f"{self.where}: no link named '{link}' (links: {', '.join(self.link_names)})")
        return self.pin.getFrameId(link, pin.FrameType.BODY)


def _floats(text, n, where):
    try:
        vals = tuple(float(t) for t in (text or "").split())
    except ValueError:
        raise ModelError(f"{where}: expected {n} numbers, got '{text}'") from None
    if len(vals) != n or not all(np.isfinite(vals)):
        raise ModelError(f"{where}: expected {n} finite numbers, got '{text}'")
    return vals


def _continuous_to_revolute(text: str) -> str:
    """Rewrite ``continuous`` joints as unlimited revolute joints (one angle per joint)."""

    def repl(m):
        block = m.group(0).replace('type="continuous"', 'type="revolute"').replace(
            "type='continuous'", "type='revolute'")
        if "<limit" not in block:
            block = block.replace("</joint>", '<limit lower="-1e10" upper="1e10" effort="0" velocity="0"/></joint>')
        return block

    return re.sub(r"<joint\b[^>]*type=[\"']continuous[\"'][^>]*>.*?</joint>", repl, text, flags=re.S)


def load_model(path, text: str | None = None) -> Model:
    """Load a URDF file (with optional pinped elements) into a :class:`Model`.

    Raises :class:`ModelError` with a one-line message naming the file and element on any problem.
    """
    p = Path(path) if path is not None else None
    where = str(p) if p else "<model>"
    if text is None:
        try:
            text = p.read_text()
        except OSError as e:
            raise ModelError(f"{where}: cannot read file ({e.strerror})") from None
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise ModelError(f"{where}: malformed XML ({e})") from None
    if root.tag != "robot":
        raise ModelError(f"{where}: root element is <{root.tag}>, expected <robot>")
    for j in root.findall("joint"):
        if j.get("type") in ("floating", "planar"):
            raise ModelError(f"{where}: joint '{j.get('name')}' is {j.get('type')}; pinped supports "
                             "1-DOF joints (revolute, continuous, prismatic) and fixed joints")
    urdf = _continuous_to_revolute(text)
    try:
        pmodel = pin.buildModelFromXML(urdf)
    except Exception as e:  # Pinocchio raises RuntimeError/ValueError with its own text
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ModelError(f"{where}: Pinocchio rejected the URDF ({msg})") from None
    if pmodel.nq != pmodel.nv:
        raise ModelError(f"{where}: a joint has nq != nv; pinped supports 1-DOF joints only")
    if pmodel.nq == 0:
        raise ModelError(f"{where}: the model has no moving joint")
    names = [pmodel.names[i] for i in range(1, pmodel.njoints)]

    def tag(name):
        return f"{{{NS}}}{name}"

    g = root.find(tag("gravity"))
    if g is not None:
        pmodel.gravity = pin.Motion(np.array(_floats(g.get("xyz"), 3, f"{where}: <pinped:gravity> xyz")), np.zeros(3))
    plane = root.find(tag("plane"))
    if plane is None:
        axes = (0, 1, 2)
    else:
        toks = (plane.get("axes") or "").split()
        if not toks or any(t not in _AXES for t in toks) or len(set(toks)) != len(toks):
            raise ModelError(f"{where}: <pinped:plane> axes='{plane.get('axes')}', expected two or three of x y z")
        axes = tuple(_AXES[t] for t in toks)

    model = Model(pin=pmodel, coordinate_names=names, loops=[], plane_axes=axes, independent=[],
                  reference_pose=np.zeros(pmodel.nq), path=p, urdf_text=text)
    links = set(model.link_names)
    for k, e in enumerate(root.findall(tag("loop"))):
        name = e.get("name") or f"loop{k}"
        w = f"{where}: <pinped:loop name='{name}'>"
        for attr in ("link", "to_link"):
            if e.get(attr) is None:
                raise ModelError(f"{w}: missing attribute '{attr}'")
            if e.get(attr) not in links:
                raise ModelError(f"{w}: {attr}='{e.get(attr)}' names no link of the model")
        model.loops.append(Loop(name, e.get("link"), _floats(e.get("xyz", "0 0 0"), 3, f"{w} xyz"),
                                e.get("to_link"), _floats(e.get("to_xyz", "0 0 0"), 3, f"{w} to_xyz")))
    pose = root.find(tag("pose"))
    if pose is not None:
        for j in pose.findall(tag("joint")):
            jn = j.get("name")
            if jn not in names:
                raise ModelError(f"{where}: <pinped:pose> joint '{jn}' names no coordinate")
            model.reference_pose[names.index(jn)] = _floats(j.get("value"), 1, f"{where}: <pinped:pose> joint '{jn}' value")[0]
    ind = root.find(tag("independent"))
    if model.n_closure > model.nq:
        raise ModelError(f"{where}: {model.n_closure} closure equations for {model.nq} coordinates")
    if ind is not None:
        toks = (ind.get("joints") or "").split()
        for t in toks:
            if t not in names:
                raise ModelError(f"{where}: <pinped:independent> joint '{t}' names no coordinate")
        if len(toks) != model.dof:
            raise ModelError(f"{where}: <pinped:independent> lists {len(toks)} joints, the model has "
                             f"{model.dof} degrees of freedom")
        model.independent = [names.index(t) for t in toks]
    from .kinematics import choose_independent, solve_closure  # local: kinematics needs a Model

    if not model.independent:
        model.independent = choose_independent(model, model.reference_pose)
    if model.loops:
        q, res = solve_closure(model, model.reference_pose)
        if res > 1e-8:
            raise ModelError(f"{where}: the loop closures cannot be satisfied near the reference pose "
                             f"(residual {res:.2e} m); check the loop points and <pinped:pose>")
        model.reference_pose = q
    from ..muscles.spec import parse_muscles

    model.muscles = parse_muscles(root, model)
    return model
