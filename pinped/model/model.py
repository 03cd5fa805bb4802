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

Validation (docs/errors.md): any error urdfdom reports, negative masses, inertias that are not
positive semi-definite, reversed joint limits, non-finite dynamics at the reference pose, closures
that cannot be satisfied or do not determine the dependent coordinates there, and degenerate muscle
paths all raise :class:`ModelError`.
"""
from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from contextlib import contextmanager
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


def _continuous_to_revolute(root) -> str:
    """The URDF text given to Pinocchio: ``continuous`` joints rewritten as unlimited revolute
    joints (one angle per joint). Edits a copy of the parsed tree, so comments cannot confuse it."""
    for j in root.findall("joint"):
        if j.get("type") == "continuous":
            j.set("type", "revolute")
            if j.find("limit") is None:
                ET.SubElement(j, "limit", lower="-1e10", upper="1e10", effort="0", velocity="0")
    return ET.tostring(root, encoding="unicode")


@contextmanager
def _captured_stderr(lines: list):
    """Capture what C++ code writes to file descriptor 2 (urdfdom reports problems there, and
    sometimes goes on with a wrong model) into ``lines``. Process-wide while it lasts (a few ms);
    without a file descriptor 2 nothing is captured."""
    with tempfile.TemporaryFile() as tmp:
        try:
            saved = os.dup(2)
        except OSError:
            yield lines
            return
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode("utf-8", "replace").splitlines())


def _build_pinocchio(root, where) -> pin.Model:
    """Pinocchio model of the URDF tree; ModelError if urdfdom or Pinocchio report any error."""
    urdf = _continuous_to_revolute(ET.fromstring(ET.tostring(root)))
    out = []
    pmodel, msg = None, ""
    with _captured_stderr(out):
        try:
            pmodel = pin.buildModelFromXML(urdf)
        except Exception as e:  # Pinocchio raises RuntimeError/ValueError with its own text
            msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
    errors = [ln.split(":", 1)[1].strip() for ln in out if ln.lstrip().startswith("Error:")]
    if errors or pmodel is None:
        detail = "; ".join(errors[:2]) or msg
        raise ModelError(f"{where}: Pinocchio rejected the URDF ({detail})")
    return pmodel


def _check_inertials(root, where):
    """Masses >= 0 kg and positive semi-definite inertia matrices (kg m^2) in every <inertial>."""
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        w = f"{where}: <link name='{link.get('name')}'> <inertial>"
        mass = inertial.find("mass")
        m = _floats(mass.get("value") if mass is not None else None, 1, f"{w} <mass> value")[0]
        if m < 0:
            raise ModelError(f"{w} <mass> value='{mass.get('value')}': expected a mass >= 0 kg")
        e = inertial.find("inertia")
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        ixx, ixy, ixz, iyy, iyz, izz = (_floats(e.get(k) if e is not None else None, 1, f"{w} <inertia> {k}")[0]
                                        for k in keys)
        eig = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
        if eig[0] < -1e-12 * max(1.0, abs(eig[-1])):
            raise ModelError(f"{w} <inertia>: not positive semi-definite (eigenvalues "
                             f"{', '.join(f'{x:.3g}' for x in eig)} kg m^2); expected a physical inertia")


def _check_numbers(model, where):
    """Finite joint placements, ordered joint limits, and finite dynamics at the reference pose."""
    pm = model.pin
    for i in range(1, pm.njoints):
        if not np.all(np.isfinite(pm.jointPlacements[i].homogeneous)):
            raise ModelError(f"{where}: joint '{pm.names[i]}': <origin> is not finite")
    for i, name in enumerate(model.coordinate_names):
        lo, hi = pm.lowerPositionLimit[i], pm.upperPositionLimit[i]
        if not lo <= hi:
            raise ModelError(f"{where}: joint '{name}' <limit> lower={lo:g} > upper={hi:g}; expected lower <= upper")
    data = pm.createData()
    q = model.reference_pose
    with np.errstate(all="ignore"):
        M = pin.crba(pm, data, q)
        g = pin.rnea(pm, data, q, np.zeros(pm.nv), np.zeros(pm.nv))
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(g))):
        raise ModelError(f"{where}: the mass matrix or gravity torques are not finite at the reference pose; "
                         "check the masses, inertias, origins and <pinped:gravity> for huge values")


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
    pmodel = _build_pinocchio(root, where)
    _check_inertials(root, where)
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
            raise ModelError(f"{where}: <pinped:plane> axes='{plane.get('axes')}', expected distinct axes among x y z")
        axes = tuple(_AXES[t] for t in toks)

    model = Model(pin=pmodel, coordinate_names=names, loops=[], plane_axes=axes, independent=[],
                  reference_pose=np.zeros(pmodel.nq), path=p, urdf_text=text)
    links = set(model.link_names)
    for k, e in enumerate(root.findall(tag("loop"))):
        name = e.get("name") or f"loop{k}"
        w = f"{where}: <pinped:loop name='{name}'>"
        if any(lp.name == name for lp in model.loops):
            raise ModelError(f"{where}: two <pinped:loop> elements are named '{name}'")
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
    if model.n_closure >= model.nq:
        raise ModelError(f"{where}: {model.n_closure} closure equations for {model.nq} coordinates leave "
                         "no degree of freedom")
    if ind is not None:
        toks = (ind.get("joints") or "").split()
        for t in toks:
            if t not in names:
                raise ModelError(f"{where}: <pinped:independent> joint '{t}' names no coordinate")
        if len(set(toks)) != len(toks):
            raise ModelError(f"{where}: <pinped:independent> joints='{ind.get('joints')}' lists a joint twice")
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
        _check_dependent_jacobian(model, where, ind is not None)
    _check_numbers(model, where)
    from ..muscles.spec import check_paths, parse_muscles

    model.muscles = parse_muscles(root, model)
    check_paths(model)
    return model


def _check_dependent_jacobian(model, where, declared):
    """The closures must determine the dependent coordinates at the reference pose: the closure
    Jacobian restricted to them must be well conditioned."""
    from .kinematics import closure_function

    _, J = closure_function(model)(model.reference_pose)
    dep = [i for i in range(model.nq) if i not in model.independent]
    Jd = np.asarray(J)[:, dep]
    if np.linalg.cond(Jd) > 1e10:
        chosen = " ".join(model.coordinate_names[i] for i in model.independent)
        hint = "choose other <pinped:independent> joints" if declared else "check the loop points and <pinped:pose>"
        raise ModelError(f"{where}: with independent joints '{chosen}' the loop closures do not determine the "
                         f"other coordinates at the reference pose (singular closure Jacobian); {hint}")
