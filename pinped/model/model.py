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
``<pinped:contact ...>``
    contact spheres against a ground half-space; parsed by :mod:`pinped.model.contact`, forces in
    :mod:`pinped.contact`.

URDF ``continuous`` joints are read as revolute joints without limits so that every coordinate is a
plain angle (nq == nv); joints with more than one degree of freedom are rejected.

Validation (docs/errors.md): any error urdfdom reports, files over the size limits
(:data:`MAX_COORDINATES` moving joints, :data:`MAX_JOINTS` joints, 64 MiB), zero or non-finite
joint axes, origins farther than :data:`MAX_LENGTH` from their parent, negative masses, inertias that
are not positive semi-definite, reversed joint limits, non-finite dynamics or a mass matrix that is
not positive definite (on the motions the loop closures allow) at the reference pose, closures that
cannot be satisfied or do not determine the dependent coordinates there, and degenerate muscle
paths all raise :class:`ModelError`.

URDF ``<dynamics damping>`` is applied by :class:`pinped.problem.Problem` as a viscous load (switch:
``urdf_damping``), URDF joint limits as bounds only on request (``urdf_limits``); ``<dynamics
friction>`` is not applied. ``Model.notes`` says so, and names missing mesh files, for ``pinped check
model``.
"""
from __future__ import annotations

import dataclasses
import math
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
#: most moving (1-DOF) joints a model may have: Pinocchio's workspace grows as ~72 n^3 bytes
#: (n = 100: 70 MB; n = 1000: 67 GB), measured with pinocchio 4.1 (docs/errors.md)
MAX_COORDINATES = 100
#: most joints (fixed ones included) a model may have
MAX_JOINTS = 1000
#: largest joint or inertial origin offset (m) accepted
MAX_LENGTH = 1e4
#: bytes of Pinocchio's Data per coordinate cubed (measured: 66-72 for n = 100..300)
DATA_BYTES_PER_N3 = 72
_MOVING = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class Loop:
    """A loop closure: point ``xyz`` of ``link`` pinned to point ``to_xyz`` of ``to_link`` (m)."""

    name: str
    link: str
    xyz: tuple
    to_link: str
    to_xyz: tuple


@dataclass(frozen=True, eq=False)
class Model:
    """An immutable description of a multibody model (frozen: no attribute can be set; copies
    with changes by ``dataclasses.replace``); compiled functions and evaluation workspaces live in
    a :class:`~pinped.model.functions.ModelFunctions` made from it.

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
    #: {coordinate: viscous damping} from URDF ``<dynamics damping>`` (N m s/rad or N s/m)
    damping: dict = field(default_factory=dict)
    #: {coordinate: (lower, upper)} from URDF ``<limit>`` of revolute and prismatic joints
    urdf_limits: dict = field(default_factory=dict)
    #: {link: mass (kg)} as the URDF gives it (a link without <inertial>: 0)
    link_masses: dict = field(default_factory=dict)
    #: one-line notes for ``pinped check model`` (what is not applied, missing meshes)
    notes: list = field(default_factory=list)
    #: contact spheres (:class:`pinped.model.contact.ContactSphere`), applied as loads by Problem
    contacts: tuple = ()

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


def _short(text, n=40):
    """``text`` cut to ``n`` characters for a message (a 1 MB name stays one short line)."""
    text = str(text)
    return text if len(text) <= n else f"{text[:n]}... ({len(text)} characters)"


def _check_sizes(root, where):
    """At most MAX_JOINTS joints and MAX_COORDINATES moving ones, checked before Pinocchio
    allocates anything."""
    joints = root.findall("joint")
    moving = sum(j.get("type") in _MOVING for j in joints)
    if len(joints) > MAX_JOINTS:
        raise ModelError(f"{where}: {len(joints)} joints; pinped accepts at most {MAX_JOINTS}")
    if moving > MAX_COORDINATES:
        gb = DATA_BYTES_PER_N3 * moving ** 3 / 1e9
        raise ModelError(f"{where}: {moving} moving joints; pinped accepts at most {MAX_COORDINATES} "
                         f"(Pinocchio's workspace alone would need about {gb:.3g} GB)")


def _check_joints(root, where):
    """Joint axes (finite, non-zero), origins (finite, within MAX_LENGTH m) and <dynamics> (finite,
    >= 0) in the XML, before Pinocchio reads them. Returns ({joint: damping}, {joint: friction})."""
    damping, friction = {}, {}
    for j in root.findall("joint"):
        name = _short(j.get("name"))
        w = f"{where}: joint '{name}'"
        e = j.find("origin")
        if e is not None:
            xyz = _floats(e.get("xyz", "0 0 0"), 3, f"{w} <origin> xyz")
            _floats(e.get("rpy", "0 0 0"), 3, f"{w} <origin> rpy")
            if max(abs(x) for x in xyz) > MAX_LENGTH:
                raise ModelError(f"{w} <origin> xyz='{_short(e.get('xyz'))}': beyond {MAX_LENGTH:g} m "
                                 "from the parent joint; expected lengths in m")
        if j.get("type") not in _MOVING:
            continue
        ax = j.find("axis")
        xyz = _floats(ax.get("xyz") if ax is not None else "1 0 0", 3, f"{w} <axis> xyz")
        size = max(abs(x) for x in xyz)
        if size < 1e-9:
            raise ModelError(f"{w} <axis xyz='{_short(ax.get('xyz'))}'>: a zero axis has no direction; "
                             "expected e.g. xyz='0 0 1'")
        if size > 1e9:
            raise ModelError(f"{w} <axis xyz='{_short(ax.get('xyz'))}'>: components beyond 1e9; "
                             "expected a direction such as xyz='0 0 1'")
        dyn = j.find("dynamics")
        if dyn is not None:
            for attr, store in (("damping", damping), ("friction", friction)):
                if dyn.get(attr) is not None:
                    val = _floats(dyn.get(attr), 1, f"{w} <dynamics> {attr}")[0]
                    if val < 0:
                        raise ModelError(f"{w} <dynamics> {attr}='{_short(dyn.get(attr))}': expected a number >= 0")
                    if val > 0:
                        store[j.get("name")] = val
    for link in root.findall("link"):
        e = link.find("inertial/origin")
        if e is not None:
            w = f"{where}: <link name='{_short(link.get('name'))}'> <inertial> <origin>"
            xyz = _floats(e.get("xyz", "0 0 0"), 3, f"{w} xyz")
            _floats(e.get("rpy", "0 0 0"), 3, f"{w} rpy")
            if max(abs(x) for x in xyz) > MAX_LENGTH:
                raise ModelError(f"{w} xyz='{_short(e.get('xyz'))}': beyond {MAX_LENGTH:g} m from the link frame")
    return damping, friction


def _urdf_limits(root):
    """{joint: (lower, upper)} of revolute and prismatic joints with a <limit> element."""
    out = {}
    for j in root.findall("joint"):
        lim = j.find("limit")
        if j.get("type") in ("revolute", "prismatic") and lim is not None:
            try:
                lo, hi = float(lim.get("lower", 0)), float(lim.get("upper", 0))
            except ValueError:
                continue  # urdfdom reports it
            if max(abs(lo), abs(hi)) < 1e9:
                out[j.get("name")] = (lo, hi)
    return out


def _link_masses(root):
    out = {}
    for link in root.findall("link"):
        mass = link.find("inertial/mass")
        try:
            out[link.get("name")] = float(mass.get("value")) if mass is not None else 0.0
        except (TypeError, ValueError):
            out[link.get("name")] = float("nan")
    return out


def _check_inertials(root, where):
    """Masses >= 0 kg and positive semi-definite inertia matrices (kg m^2) in every <inertial>."""
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        w = f"{where}: <link name='{_short(link.get('name'))}'> <inertial>"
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


def _check_placements(pm, where):
    """Finite joint placements (before any kinematics is evaluated)."""
    for i in range(1, pm.njoints):
        if not np.all(np.isfinite(pm.jointPlacements[i].homogeneous)):
            raise ModelError(f"{where}: joint '{_short(pm.names[i])}': <origin> is not finite")


#: smallest eigenvalue of the mass matrix, relative to its largest, accepted as positive definite
MASS_MATRIX_RTOL = 1e-10


def _check_mass_matrix(model, M, where):
    """M positive definite on the motions the loop closures allow (the null space of the closure
    Jacobian) at the reference pose; else a ModelError naming the coordinate that carries no mass."""
    Z = np.eye(model.nq)
    if model.loops:
        import scipy.linalg as sla

        from .kinematics import closure_function

        _, J = closure_function(model)(model.reference_pose)
        Z = sla.null_space(np.asarray(J))
    Ms = np.triu(M) + np.triu(M, 1).T
    eig, vec = np.linalg.eigh(Z.T @ Ms @ Z)
    if eig[0] <= MASS_MATRIX_RTOL * max(1e-300, abs(eig[-1])):
        mode = Z @ vec[:, 0]
        name = model.coordinate_names[int(np.argmax(np.abs(mode)))]
        raise ModelError(f"{where}: the mass matrix is not positive definite at the reference pose (smallest "
                         f"eigenvalue {eig[0]:.3g}, largest {eig[-1]:.3g}, mostly along joint '{_short(name)}'): "
                         "a moving joint carries no mass or inertia about its axis; give its child link an "
                         "<inertial>, or make the joint fixed")


def _check_numbers(model, where):
    """Ordered joint limits, finite dynamics and a positive definite mass matrix at the reference pose."""
    pm = model.pin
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
    _check_mass_matrix(model, M, where)


def load_model(path, text: str | None = None) -> Model:
    """Load a URDF file (with optional pinped elements) into a :class:`Model`.

    Raises :class:`ModelError` with a one-line message naming the file and element on any problem.
    """
    from ..io.read import MAX_INPUT_BYTES, read_bytes

    p = Path(path) if path is not None else None
    where = str(p) if p else "<model>"
    if text is None:  # bytes: the XML parser decodes them by the file's encoding declaration
        text = read_bytes(p, "model file", ModelError)
    elif len(text) > MAX_INPUT_BYTES:
        raise ModelError(f"{where}: {len(text)} characters; pinped's limit for a model is "
                         f"{MAX_INPUT_BYTES // 2 ** 20} MiB")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        hint = "" if isinstance(text, str) or "invalid token" not in str(e) else \
            "; a file that is not UTF-8 must declare its encoding, e.g. <?xml version='1.0' encoding='ISO-8859-1'?>"
        raise ModelError(f"{where}: malformed XML ({e}{hint})") from None
    except (ValueError, LookupError) as e:  # e.g. an unknown or multi-byte encoding declared
        raise ModelError(f"{where}: cannot decode the XML ({e})") from None
    text = ET.tostring(root, encoding="unicode") if isinstance(text, bytes) else text
    if root.tag != "robot":
        raise ModelError(f"{where}: root element is <{_short(root.tag)}>, expected <robot>")
    for j in root.findall("joint"):
        if j.get("type") in ("floating", "planar"):
            raise ModelError(f"{where}: joint '{_short(j.get('name'))}' is {j.get('type')}; pinped supports "
                             "1-DOF joints (revolute, continuous, prismatic) and fixed joints")
    _check_sizes(root, where)
    damping, friction = _check_joints(root, where)
    pmodel = _build_pinocchio(root, where)
    _check_inertials(root, where)
    _check_placements(pmodel, where)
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
                  reference_pose=np.zeros(pmodel.nq), path=p, urdf_text=text, damping=damping,
                  urdf_limits={k: v for k, v in _urdf_limits(root).items() if k in names},
                  link_masses=_link_masses(root))
    model = dataclasses.replace(model, notes=_notes(model, friction, root))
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
        model = dataclasses.replace(model, independent=[names.index(t) for t in toks])
    from .kinematics import choose_independent, closure_function, solve_closure

    closure = closure_function(model)  # depends on the joints and loops only, fixed from here on
    if not model.independent:
        model = dataclasses.replace(model, independent=choose_independent(model, model.reference_pose, closure))
    if model.loops:
        try:
            with np.errstate(all="ignore"):
                q, res = solve_closure(model, model.reference_pose, closure=closure)
        except (np.linalg.LinAlgError, ValueError) as e:
            raise ModelError(f"{where}: the loop closures cannot be solved near the reference pose ({e}); "
                             "check the origins and loop points for huge values") from None
        if not np.isfinite(res):
            res = np.inf
        if res > 1e-8:
            raise ModelError(f"{where}: the loop closures cannot be satisfied near the reference pose "
                             f"(residual {res:.2e} m); check the loop points and <pinped:pose>")
        model = dataclasses.replace(model, reference_pose=q)
        _check_dependent_jacobian(model, where, ind is not None, closure)
    _check_numbers(model, where)
    from ..muscles.spec import check_paths, parse_muscles

    model = dataclasses.replace(model, muscles=parse_muscles(root, model))
    check_paths(model, _path_check_poses(model, closure))
    model.reference_pose.flags.writeable = False
    from .contact import parse_contacts

    contacts = parse_contacts(root, model)
    if contacts:
        model = dataclasses.replace(model, contacts=contacts)
        model.notes.append(f"contact spheres ({len(contacts)}) are applied as loads by Problem (smooth sphere/half-space "
                           "forces, pinped.contact); Problem(..., contact=False) leaves them out")
    return model


def _path_check_poses(model, closure):
    """(label, q) poses at which paths are checked: the reference pose and, for a closed chain,
    36 poses over a revolution of each independent revolute coordinate whose limits allow a full
    turn (a crank), the others held at the reference pose and the closures followed by
    continuation from it (up to where they first fail)."""
    poses = [("the reference pose", model.reference_pose)]
    if not model.loops:
        return poses
    from .kinematics import solve_closure

    pm = model.pin
    for i in model.independent:
        if not (pm.joints[i + 1].shortname().startswith("JointModelR")
                and pm.upperPositionLimit[i] - pm.lowerPositionLimit[i] >= 2 * math.pi):
            continue
        q = model.reference_pose.copy()
        for angle in model.reference_pose[i] + np.linspace(0.0, 2 * math.pi, 37)[1:-1]:
            q[i] = angle
            q, res = solve_closure(model, q, closure=closure)
            if res > 1e-8:
                break
            poses.append((f"{model.coordinate_names[i]} = {angle:.3f} rad", q.copy()))
    return poses


def _notes(model, friction, root):
    """What ``pinped check model`` should tell about this file beyond its contents."""
    from .meshes import missing_meshes

    notes = []
    for name, d in model.damping.items():
        notes.append(f"joint '{_short(name)}': <dynamics damping='{d:g}'> is applied as a viscous load "
                     f"-{d:g} * v (Problem(..., urdf_damping=False) leaves it out)")
    for name, f in friction.items():
        notes.append(f"joint '{_short(name)}': <dynamics friction='{f:g}'> is NOT applied (Coulomb friction is "
                     "not smooth); add a smooth friction load with Problem.add_load if it matters")
    if model.urdf_limits:
        n = len(model.urdf_limits)
        notes.append(f"URDF joint limits ({n} joint{'s' if n > 1 else ''}) are NOT applied as bounds by default; "
                     "Problem(..., urdf_limits=True) applies them")
    for link, filename in missing_meshes(root, model.path):
        notes.append(f"link '{_short(link)}': mesh file '{_short(filename, 120)}' not found; playback draws a box "
                     "in its place")
    return notes


def _check_dependent_jacobian(model, where, declared, closure):
    """The closures must determine the dependent coordinates at the reference pose: the closure
    Jacobian restricted to them must be well conditioned."""
    _, J = closure(model.reference_pose)
    dep = [i for i in range(model.nq) if i not in model.independent]
    Jd = np.asarray(J)[:, dep]
    if np.linalg.cond(Jd) > 1e10:
        chosen = " ".join(model.coordinate_names[i] for i in model.independent)
        hint = "choose other <pinped:independent> joints" if declared else "check the loop points and <pinped:pose>"
        raise ModelError(f"{where}: with independent joints '{chosen}' the loop closures do not determine the "
                         f"other coordinates at the reference pose (singular closure Jacobian); {hint}")
