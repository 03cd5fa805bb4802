"""The bicycle-rider model (``models/bicycle_rider.urdf``) generated from named bike-fit parameters.

``bicycle_rider_urdf(BikeFit(...))`` writes the URDF text; ``BikeFit()`` (the defaults) gives the
shipped file byte for byte. ``check_fit`` loads a generated model and checks it the way the shipped
one is checked (tests/test_bicycle_model.py): the feet follow the pedaling problem's reference pedal
angles over a whole crank revolution on one branch, and every leg coordinate stays within its joint
range, the range the muscle paths were fitted on (OpenSim's coordinate ranges; the quadriceps'
moving points are polynomials fitted on the knee's range). ``make_bicycle_rider`` does both.

Fit parameters (m, or a dimensionless factor); the model's frames: x anterior, y up, origin at the
crank axis (bottom bracket):

==================  ========  =====================================================================
``seat_height``     0.6664    height of the hip joint centres above the crank axis (m)
``seat_setback``    0.2038    horizontal distance of the hip joint centres behind the crank axis (m);
                              with seat_height, the effective seat-tube angle atan(height / setback)
``crank_length``    0.17      crank arm length (m)
``cleat_x``         0         pedal spindle on the foot: anterior offset from the MTP joint centre,
                              in the foot frame (m; < 0 = towards the heel)
``cleat_y``         0         the same, upward offset (m)
``thigh_scale``     1         length factor of the thigh: knee position, centre of mass and muscle
                              points on the thigh; mass kept, inertia times the factor squared
``shank_scale``     1         the same for the shank (ankle position, quadriceps' moving points)
``foot_scale``      1         the same for the foot (heel, MTP joint centre, foot muscle points)
==================  ========  =====================================================================

When a segment is scaled, each muscle's optimal fibre length and tendon slack length are scaled by
the ratio of its musculotendon lengths (scaled / default) at the upright pose (all coordinates 0),
as OpenSim's scale tool does, so that the muscles keep their operating range.

The data are the 2D_gait rows of the reference tables, vendored in ``pinped/data/bicycle_rider/``
(see its README.md for the source and license); ``tools/make_bicycle_rider.py`` regenerates the
shipped file and compares its paths with OpenSim's.
"""
from __future__ import annotations

import csv
import dataclasses
import logging
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ..bike_fit import PARAMETERS, BikeFit  # the fit's names and ranges (light, for the CLI)
from ..errors import InputError

log = logging.getLogger(__name__)

DATA = Path(__file__).resolve().parent.parent / "data" / "bicycle_rider"
MODEL = "2D_gait"
#: knee geometry of the muscle paths: "gait10dof18musc" (default) puts the points on the shank of the
#: muscles that cross the knee where gait10dof18musc's moving knee centre (Yamaguchi & Zajac 1989,
#: ``knee_translation_splines.csv``) puts them relative to the thigh; "2D_gait" keeps 2D_gait's
#: fixed knee centre for them (the paths of ``models/bicycle_rider_2dgait_knee.urdf``)
KNEES = ("gait10dof18musc", "2D_gait")
KNEE = "gait10dof18musc"
#: degree of the knee-angle polynomials of the shank points with the gait10dof18musc knee, and the
#: range they are fitted on: the knee's range (-120 .. 10 deg) plus RANGE_MARGIN_DEG on the flexed
#: side (OpenSim extrapolates its splines linearly past their last knot, and so does the fit)
KNEE_DEGREE = 9

CRANK_MASS, CRANK_IZZ = 1.0, 0.01  # kg, kg m^2: not in the reference data (as simple_pedal.urdf)
MOVING_DEGREE = 5            # degree of the knee-angle polynomials of the quadriceps insertions
VIA_WIDTH = 0.1              # rad, width of the smooth step of every smooth via point
POSE = {"crank": 0.0, "hip_r": 1.2, "knee_r": -1.8, "ankle_r": 0.0,
        "hip_l": 0.5, "knee_l": -0.6, "ankle_l": 0.0}  # near the branch solved at crank 0
COORD = {"hip_flexion_r": "hip", "knee_angle_r": "knee", "ankle_angle_r": "ankle"}
#: crank steps of the validation over one revolution
CHECK_SAMPLES = 180
#: how far (deg) a leg coordinate may go past its joint range over the revolution: the shipped model's
#: right knee reaches -121.3 deg (range -120 deg) with the feet at the reference pedal angles, and the
#: degree-5 knee polynomials stay within 1 mm of OpenSim's spline knots a few degrees past the range
RANGE_MARGIN_DEG = 5.0

def defaults() -> dict:
    """{parameter: default value} of the fit."""
    return {f.name: f.default for f in fields(BikeFit)}


def fit_from(**values) -> BikeFit:
    """A BikeFit from keyword values, naming an unknown key in the error."""
    for k in values:
        if k not in PARAMETERS:
            raise InputError(f"bicycle-rider: unknown fit parameter '{k}'; known: {', '.join(PARAMETERS)}")
    return BikeFit(**values)


# --- the reference tables ------------------------------------------------------------------------

def _rows(ref, name):
    with open(Path(ref) / name, newline="") as f:
        return [r for r in csv.DictReader(f) if r["model"] == MODEL]


def _vec(r, *cols):
    return np.array([float(r[c]) for c in cols])


def _range(text):
    lo, hi = (float(t) for t in text.strip("[]").split(","))
    return lo, hi


def _fmt(x):
    return f"{x:.10g}"


def _xyz(v):
    return " ".join(_fmt(float(t)) for t in v)


def _joint_offset(r):
    return _vec(r, "joint_in_parent_x_m", "joint_in_parent_y_m", "joint_in_parent_z_m")


class Reference:
    """The 2D_gait rows of the reference tables, in the frames of the URDF links, segments scaled
    by ``scales`` (thigh, shank, foot length factors)."""

    def __init__(self, ref: Path = DATA, scales=(1.0, 1.0, 1.0), knee: str = KNEE):
        if knee not in KNEES:
            raise InputError(f"bicycle-rider: knee geometry '{knee}'; expected one of {', '.join(KNEES)}")
        self.ref = Path(ref)
        self.knee_model = knee
        self.seg = {r["body"]: r for r in _rows(ref, "segments.csv")}
        self.mus = _rows(ref, "muscles.csv")
        self.pts = _rows(ref, "muscle_path_points.csv")
        self.spl = _rows(ref, "muscle_moving_point_splines.csv")
        self.scales = dict(zip(("thigh", "shank", "foot"), (float(s) for s in scales)))
        ts, ss, fs = (self.scales[k] for k in ("thigh", "shank", "foot"))
        s = self.seg
        self.hip = _joint_offset(s["femur_r"])
        self.knee = _joint_offset(s["tibia_r"]) * ts
        self.ankle = _joint_offset(s["talus_r"]) * ss
        self.subtalar = _joint_offset(s["calcn_r"]) * fs
        self.mtp = (_joint_offset(s["calcn_r"]) + _joint_offset(s["toes_r"])) * fs
        self.ranges = {c: _range(s[b]["coordinate_range_rad"])
                       for c, b in (("hip", "femur_r"), ("knee", "tibia_r"), ("ankle", "talus_r"))}
        if knee == "gait10dof18musc":
            self._translation = self._knee_translation()

    def _knee_translation(self):
        """(x(q), y(q)) of gait10dof18musc's tibia origin in the femur frame (SimmSplines of the
        knee angle, ``knee_translation_splines.csv``)."""
        from .spline import simm_spline

        path = self.ref / "knee_translation_splines.csv"
        with open(path, newline="") as f:
            rows = [r for r in csv.DictReader(f) if r["model"] == "gait10dof18musc"]
        out = []
        for axis in ("translation1", "translation2"):
            kn = sorted((float(r["knee_angle_rad"]), float(r["translation_m"])) for r in rows
                        if r["transform_axis"] == axis)
            if len(kn) < 4:
                raise InputError(f"{path}: fewer than 4 knots of knee_r {axis}")
            out.append(simm_spline(*zip(*kn)))
        return out

    def knee_shift(self, q):
        """(len(q), 3) displacement (m, thigh frame) of the moving knee centre from the model's fixed
        one at knee angles ``q`` (rad): gait10dof18musc's translation scaled to 2D_gait's femur (the
        factor that maps its value at q = 0 onto 2D_gait's fixed centre) and by the thigh scale;
        zero at q = 0."""
        tx, ty = self._translation
        t0 = np.array([float(tx(0.0)), float(ty(0.0))])
        c = self.knee[:2] / self.scales["thigh"]  # 2D_gait's fixed centre, unscaled
        s = float(np.linalg.norm(c) / np.linalg.norm(t0))
        q = np.atleast_1d(np.asarray(q, float))
        t = np.column_stack([tx(q), ty(q)])
        out = np.zeros((len(q), 3))
        out[:, :2] = self.scales["thigh"] * s * (t - t0)
        return out

    def knee_fit_range(self):
        """Knee angles (rad) the shank points of the gait10dof18musc knee are fitted on."""
        lo, hi = self.ranges["knee"]
        return np.linspace(lo - np.radians(RANGE_MARGIN_DEG), hi, 541)

    def crosses_knee(self, muscle):
        """Whether the path of ``muscle`` (OpenSim name) runs from the pelvis or femur to the tibia."""
        bodies = {p["body"] for p in self.pts if p["muscle"] == muscle}
        return "tibia_r" in bodies and bool(bodies & {"pelvis", "femur_r"})

    def shank_point_polynomials(self, local):
        """Ascending coefficients (x, y, z) of the knee-angle polynomials of a shank point that sits
        at ``local(q)`` ((n, 3) m, shank frame) on gait10dof18musc's moving knee, expressed on the
        model's fixed knee: local(q) + R(q)^T shift(q), R the knee rotation about z; and the max fit
        residual (m) on ``knee_fit_range``."""
        q = self.knee_fit_range()
        d = self.knee_shift(q)
        c, s = np.cos(q), np.sin(q)
        p = np.asarray(local(q), float).copy()
        p[:, 0] += c * d[:, 0] + s * d[:, 1]
        p[:, 1] += -s * d[:, 0] + c * d[:, 1]
        coeffs, worst = [], 0.0
        for k in range(3):
            if np.ptp(p[:, k]) < 1e-15:
                coeffs.append(np.array([p[0, k]]))
                continue
            cf = np.polynomial.polynomial.polyfit(q, p[:, k], KNEE_DEGREE)
            worst = max(worst, float(np.max(np.abs(np.polynomial.polynomial.polyval(q, cf) - p[:, k]))))
            coeffs.append(cf)
        return coeffs, worst

    def moving_splines(self, muscle):
        """q -> (n, 3) location (m, unscaled, tibia frame) of ``muscle``'s moving point: OpenSim's
        SimmSplines through the knots (``location_times_scale_m``)."""
        from .spline import simm_spline

        fs = []
        for ax in "xyz":
            kn = sorted((float(r["coordinate_value_rad"]), float(r["location_times_scale_m"]))
                        for r in self.spl if r["muscle"] == muscle and r["axis"] == ax)
            fs.append(simm_spline(*zip(*kn)) if len(kn) > 1 else (lambda q, v=kn[0][1]: np.full_like(q, v)))
        return lambda q: np.column_stack([f(q) for f in fs])

    def body(self, name, scale=1.0):
        """Mass, COM and inertia of an OpenSim body, lengths scaled by ``scale`` (mass kept)."""
        r = self.seg[name]
        I = np.array([[float(r["Ixx"]), float(r["Ixy"]), float(r["Ixz"])],
                      [float(r["Ixy"]), float(r["Iyy"]), float(r["Iyz"])],
                      [float(r["Ixz"]), float(r["Iyz"]), float(r["Izz"])]])
        return float(r["mass_kg"]), _vec(r, "com_x_m", "com_y_m", "com_z_m") * scale, I * scale ** 2

    def foot(self):
        """talus + calcn + toes lumped in the talus frame: mass, COM, inertia about the COM (3D)."""
        fs = self.scales["foot"]
        parts = []
        for name, off in (("talus_r", np.zeros(3)), ("calcn_r", self.subtalar), ("toes_r", self.mtp)):
            m, c, I = self.body(name, fs)
            parts.append((m, c + off, I))
        M = sum(p[0] for p in parts)
        C = sum(p[0] * p[1] for p in parts) / M
        I = sum(Ip + m * ((d @ d) * np.eye(3) - np.outer(d, d)) for m, c, Ip in parts for d in [c - C])
        return M, C, I

    def link_of(self, body):
        """(URDF link stem, offset of the OpenSim body origin in that link's frame, length scale)."""
        sc = self.scales
        return {"pelvis": ("pelvis", np.zeros(3), 1.0), "femur_r": ("thigh", np.zeros(3), sc["thigh"]),
                "tibia_r": ("shank", np.zeros(3), sc["shank"]), "talus_r": ("foot", np.zeros(3), sc["foot"]),
                "calcn_r": ("foot", self.subtalar, sc["foot"]), "toes_r": ("foot", self.mtp, sc["foot"])}[body]

    def moving_polynomials(self, muscle):
        """Ascending coefficients (x, y, z) of the least-squares knee polynomials (unscaled), and
        the max knot residual (m); knots outside the knee range are left out."""
        lo, hi = self.ranges["knee"]
        coeffs, worst = [], 0.0
        for ax in "xyz":
            kn = [r for r in self.spl if r["muscle"] == muscle and r["axis"] == ax]
            x = np.array([float(r["coordinate_value_rad"]) for r in kn])
            y = np.array([float(r["location_times_scale_m"]) for r in kn])
            keep = (x >= lo - 1e-9) & (x <= hi + 1e-9)
            if np.ptp(y) == 0.0:  # a constant (z): one coefficient
                coeffs.append(np.array([y[0]]))
                continue
            c = np.polynomial.polynomial.polyfit(x[keep], y[keep], MOVING_DEGREE)
            worst = max(worst, float(np.max(np.abs(np.polynomial.polynomial.polyval(x[keep], c) - y[keep]))))
            coeffs.append(c)
        return coeffs, worst


# --- the URDF text -------------------------------------------------------------------------------

def _inertial(m, c, I, indent="    "):
    return (f'{indent}<inertial><origin xyz="{_xyz(c)}"/><mass value="{_fmt(m)}"/>\n'
            f'{indent}  <inertia ixx="{_fmt(I[0, 0])}" iyy="{_fmt(I[1, 1])}" izz="{_fmt(I[2, 2])}" '
            f'ixy="{_fmt(I[0, 1])}" ixz="{_fmt(I[0, 2])}" iyz="{_fmt(I[1, 2])}"/></inertial>')


def _mirror_inertia(I):
    S = np.diag([1.0, 1.0, -1.0])
    return S @ I @ S


def _joint(name, parent, child, xyz, lim):
    return (f'  <joint name="{name}" type="revolute">\n    <parent link="{parent}"/><child link="{child}"/>\n'
            f'    <origin xyz="{_xyz(xyz)}"/><axis xyz="0 0 1"/>\n'
            f'    <limit lower="{_fmt(lim[0])}" upper="{_fmt(lim[1])}" effort="0" velocity="0"/>\n  </joint>')


def _box_between(a, b, width, z):
    """Visual box from point a to point b (in-plane), width x width cross section."""
    d = np.asarray(b) - np.asarray(a)
    L = float(np.hypot(d[0], d[1]))
    ang = float(np.arctan2(d[0], -d[1]))  # rotation of the -y axis onto d about z
    mid = (np.asarray(a) + np.asarray(b)) / 2
    return (f'    <visual><origin xyz="{_fmt(mid[0])} {_fmt(mid[1])} {_fmt(z)}" rpy="0 0 {_fmt(ang)}"/>'
            f'<geometry><box size="{_fmt(width)} {_fmt(L)} {_fmt(width)}"/></geometry></visual>')


def _leg(R: Reference, side: str) -> str:
    sz = 1.0 if side == "r" else -1.0
    S = np.array([1.0, 1.0, sz])
    thigh = R.body("femur_r", R.scales["thigh"])
    shank = R.body("tibia_r", R.scales["shank"])
    foot = R.foot()
    out = [f"  <!-- {side} leg: thigh = 2D_gait femur_r, shank = tibia_r, foot = talus_r + calcn_r + toes_r "
           "lumped (COM, 3D inertia about it) in the talus frame"
           + ("; mirrored z -> -z" if side == "l" else "") + " -->"]
    out.append(_joint(f"hip_{side}", "pelvis", f"thigh_{side}", R.hip * S, R.ranges["hip"]))
    out.append(f'  <link name="thigh_{side}">')
    m, c, I = thigh
    out.append(_inertial(m, c * S, I if sz > 0 else _mirror_inertia(I)))
    out.append(_box_between((0, 0), R.knee[:2], 0.06, 0.0))
    out.append("  </link>")
    out.append(_joint(f"knee_{side}", f"thigh_{side}", f"shank_{side}", R.knee * S, R.ranges["knee"]))
    out.append(f'  <link name="shank_{side}">')
    m, c, I = shank
    out.append(_inertial(m, c * S, I if sz > 0 else _mirror_inertia(I)))
    out.append(_box_between((0, 0), R.ankle[:2], 0.05, 0.0))
    out.append("  </link>")
    out.append(_joint(f"ankle_{side}", f"shank_{side}", f"foot_{side}", R.ankle * S, R.ranges["ankle"]))
    out.append(f'  <link name="foot_{side}">')
    m, c, I = foot
    out.append(_inertial(m, c * S, I if sz > 0 else _mirror_inertia(I)))
    heel = R.subtalar[:2] + np.array([-0.01, -0.02])
    toe = R.mtp[:2] + np.array([0.05, 0.0])
    out.append(_box_between(heel, toe, 0.04, R.mtp[2] * sz))
    out.append("  </link>")
    return "\n".join(out)


def _muscles(R: Reference, side: str, via_width: float, fibre_scale=None) -> tuple[str, list]:
    sz = 1.0 if side == "r" else -1.0
    S = np.array([1.0, 1.0, sz])
    out, notes = [], []
    for m in R.mus:
        name = f"{m['pedal_label']}_{side}"
        k = 1.0 if fibre_scale is None else fibre_scale[m["pedal_label"]]
        attrs = (f'name="{name}" f_max="{_fmt(float(m["max_isometric_force_N"]))}" '
                 f'l_opt="{_fmt(float(m["optimal_fiber_length_m"]) * k)}" '
                 f'l_slack="{_fmt(float(m["tendon_slack_length_m"]) * k)}" '
                 f'pennation="{_fmt(float(m["pennation_angle_at_optimal_rad"]))}" '
                 f'v_max="{_fmt(float(m["max_contraction_velocity_Lopt_per_s"]))}" '
                 f'tau_rise="{_fmt(float(m["activation_time_constant_s"]))}" '
                 f'tau_fall="{_fmt(float(m["deactivation_time_constant_s"]))}"')
        moving_knee = R.knee_model == "gait10dof18musc" and R.crosses_knee(m["muscle"])
        out.append(f"  <!-- {name}: 2D_gait {m['muscle']}"
                   + ("; shank points on gait10dof18musc's moving knee centre" if moving_knee else "") + " -->")
        out.append(f"  <pinped:muscle {attrs}>")
        for p in (r for r in R.pts if r["muscle"] == m["muscle"]):
            stem, off, scale = R.link_of(p["body"])
            link = f"{stem}_{side}" if stem != "pelvis" else "pelvis"
            kind = p["point_type"]
            if moving_knee and p["body"] == "tibia_r":
                if kind == "moving":
                    spl = R.moving_splines(m["muscle"])
                    local = (lambda q, spl=spl, scale=scale: spl(q) * scale)
                elif kind == "fixed":
                    xyz0 = _vec(p, "x_m", "y_m", "z_m") * scale
                    local = (lambda q, xyz0=xyz0: np.tile(xyz0, (len(q), 1)))
                else:
                    raise InputError(f"{R.ref}: muscle_path_points.csv: a {kind} point on the tibia "
                                     f"({p['point_name']}) is not supported with the moving knee")
                (x, y, z), worst = R.shank_point_polynomials(local)
                out.append(f'    <pinped:moving link="{link}" coordinate="knee_{side}" x="{_xyz(x)}" '
                           f'y="{_xyz(y)}" z="{_xyz(z * sz)}"/>  <!-- {p["point_name"]}, moving knee -->')
                notes.append((name, p["point_name"], worst))
                continue
            if kind == "moving":
                coeffs, worst = R.moving_polynomials(m["muscle"])
                coeffs = [c * scale for c in coeffs] if scale != 1.0 else coeffs
                coeffs = [c + o for c, o in zip(coeffs, off)] if np.any(off) else coeffs
                x, y, z = coeffs
                z = z * sz
                out.append(f'    <pinped:moving link="{link}" coordinate="knee_{side}" x="{_xyz(x)}" '
                           f'y="{_xyz(y)}" z="{_xyz(z)}"/>  <!-- {p["point_name"]} -->')
                notes.append((name, p["point_name"], worst))
                continue
            xyz = (_vec(p, "x_m", "y_m", "z_m") * scale + off) * S
            if kind == "fixed":
                out.append(f'    <pinped:point link="{link}" xyz="{_xyz(xyz)}"/>  <!-- {p["point_name"]} -->')
            elif kind == "conditional":
                coord = COORD[p["coordinate"]]
                lo, hi = float(p["active_range_min_rad"]), float(p["active_range_max_rad"])
                rlo, rhi = R.ranges[coord]
                lo = lo if lo > rlo else -np.inf
                hi = hi if hi < rhi else np.inf
                out.append(f'    <pinped:via link="{link}" xyz="{_xyz(xyz)}" coordinate="{coord}_{side}" '
                           f'range="{_fmt(lo)} {_fmt(hi)}" width="{_fmt(via_width)}"/>  <!-- {p["point_name"]} -->')
            else:
                raise InputError(f"{R.ref}: muscle_path_points.csv: unknown point type '{kind}' "
                                 f"({p['point_name']})")
        out.append("  </pinped:muscle>")
    return "\n".join(out), notes


def _text(R: Reference, fit: BikeFit, via_width: float, fibre_scale=None) -> tuple[str, list]:
    pose = POSE if not fit.changed() else start_pose(R, fit)
    seat = (-fit.seat_setback, fit.seat_height)
    crank = fit.crank_length
    pelvis_origin = np.array([seat[0], seat[1], 0.0]) - np.array([R.hip[0], R.hip[1], 0.0])
    mtp_z = R.hip[2] + R.mtp[2]
    m, c, I = R.body("pelvis")
    seat_tube = np.degrees(np.arctan2(seat[1], -seat[0]))
    changed = fit.changed()
    fitline = ""
    if changed:
        fitline = ("\n<!-- bike fit (pinped.model.bicycle, `pinped model bicycle-rider`): "
                   + ", ".join(f"{k}={_fmt(v)}" for k, v in changed.items())
                   + "; the other parameters at their defaults"
                   + ("; muscle l_opt and l_slack scaled with the musculotendon lengths at the upright pose"
                      if fibre_scale else "") + " -->")
    knee_note = (f"knee geometry gait10dof18musc: the shank points of the muscles crossing the knee\n"
                 f"     where its moving knee centre (knee_translation_splines.csv, Yamaguchi & Zajac 1989) puts\n"
                 f"     them, as degree-{KNEE_DEGREE} polynomials of the knee angle"
                 if R.knee_model == "gait10dof18musc" else
                 f"knee geometry 2D_gait (fixed knee centre): moving points as\n"
                 f"     degree-{MOVING_DEGREE} polynomials of the knee angle")
    parts = [f"""<?xml version="1.0"?>{fitline}
<!-- GENERATED by tools/make_bicycle_rider.py from tests/data/reference (model {MODEL}); edit the
     generator, or edit this file by hand and keep docs/models.md true.
     Bicycle-rider of Kaplan & Heegaard 2001, Fig. 3: crank + per leg thigh, shank and foot; the pelvis is
     welded to the ground at the seat; each foot pinned to its pedal spindle at the MTP joint centre.
     Frames as in OpenSim (x anterior, y up, z to the right); all joints rotate about +z except the crank
     (axis -z: crank angle 0 = right pedal at top dead center, positive = forward pedaling).
     Seat: right hip joint centre at x={_fmt(seat[0])} m, y={_fmt(seat[1])} m from the crank axis
     (seat tube angle {seat_tube:.1f} deg, as models/simple_pedal.urdf); pelvis axes parallel to the ground.
     Crank length {_fmt(crank)} m (pedaling.md 2b); crank inertia is not in the reference data.
     Muscles: 2D_gait parameters and path points (muscles.csv, muscle_path_points.csv); {knee_note};
     conditional points as smooth via points (width {via_width} rad); see docs/models.md. -->
<robot name="bicycle_rider" xmlns:pinped="urn:pinped">
  <pinped:gravity xyz="0 -9.81 0"/>
  <pinped:plane axes="x y"/>
  <link name="ground"/>
  <joint name="crank" type="revolute">
    <parent link="ground"/><child link="crank"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-1e10" upper="1e10" effort="0" velocity="0"/>
  </joint>
  <link name="crank">
    <inertial><origin xyz="0 0 0"/><mass value="{_fmt(CRANK_MASS)}"/>
      <inertia ixx="{_fmt(CRANK_IZZ)}" iyy="{_fmt(CRANK_IZZ)}" izz="{_fmt(CRANK_IZZ)}" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 {_fmt(mtp_z)}"/><geometry><box size="0.03 {_fmt(2 * crank)} 0.01"/></geometry></visual>
  </link>
  <!-- pelvis: 2D_gait pelvis row (its inertia does not act: welded to the ground) -->
  <joint name="seat" type="fixed">
    <parent link="ground"/><child link="pelvis"/>
    <origin xyz="{_xyz(pelvis_origin)}"/>
  </joint>
  <link name="pelvis">
{_inertial(m, c, I)}
    <visual><origin xyz="{_xyz(c)}"/><geometry><box size="0.15 0.12 0.2"/></geometry></visual>
  </link>"""]
    parts.append(_leg(R, "r"))
    parts.append(_leg(R, "l"))
    notes = []
    for side in "rl":
        text, n = _muscles(R, side, via_width, fibre_scale)
        parts.append(text)
        notes += n if side == "r" else []
    pin_foot = R.mtp + np.array([fit.cleat_x, fit.cleat_y, 0.0])
    where = "the foot's MTP joint centre" if not (fit.cleat_x or fit.cleat_y) else \
        f"the foot's MTP joint centre + ({_fmt(fit.cleat_x)}, {_fmt(fit.cleat_y)}) m"
    parts.append(f"""  <!-- pedal pins: crank spindle (0, +-{_fmt(crank)}) m == {where} (2D_gait, talus frame) -->
  <pinped:loop name="pedal_r" link="crank" xyz="0 {_fmt(crank)} {_fmt(mtp_z)}" to_link="foot_r" to_xyz="{_xyz(pin_foot)}"/>
  <pinped:loop name="pedal_l" link="crank" xyz="0 {_fmt(-crank)} {_fmt(-mtp_z)}" to_link="foot_l" to_xyz="{_xyz(pin_foot * [1, 1, -1])}"/>
  <pinped:independent joints="crank ankle_r ankle_l"/>
  <pinped:pose>
    {" ".join(f'<pinped:joint name="{k}" value="{_fmt(v)}"/>' for k, v in pose.items())}
  </pinped:pose>
</robot>
""")
    return "\n".join(parts), notes


def _rz(a, v):
    c, s = np.cos(a), np.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def start_pose(R: Reference, fit: BikeFit) -> dict:
    """The configuration at crank angle 0 with each foot at the pedaling problem's reference pedal
    angle (rad; planar two-link inverse kinematics, knees flexed): the ``<pinped:pose>`` of a
    generated model. Raises InputError when a foot cannot reach its pedal."""
    from ..goals import fourier
    from ..problems.pedaling import fit_reference, read_reference

    ref = fourier(fit_reference(*read_reference()))
    hip = np.array([-fit.seat_setback, fit.seat_height])
    pin_foot = R.mtp[:2] + np.array([fit.cleat_x, fit.cleat_y])
    a, b = R.knee[:2], R.ankle[:2]
    l1, l2 = np.hypot(*a), np.hypot(*b)
    pose = {"crank": 0.0}
    for side, pedal, beta in (("r", (0.0, fit.crank_length), float(ref(0.0))),
                              ("l", (0.0, -fit.crank_length), float(ref(np.pi)))):
        d = np.asarray(pedal) - _rz(beta, pin_foot) - hip  # hip -> ankle
        c = (d @ d - l1 ** 2 - l2 ** 2) / (2 * l1 * l2)
        if not -1.0 <= c <= 1.0:
            raise InputError(f"bicycle-rider ({_describe(fit)}): the {side} foot cannot reach its pedal at crank "
                             f"{0 if side == 'r' else 180} deg (hip to ankle {np.hypot(*d):.3f} m, thigh + shank "
                             f"{l1 + l2:.3f} m)" if c > 1 else
                             f"bicycle-rider ({_describe(fit)}): the {side} hip is too close to its pedal at crank "
                             f"{0 if side == 'r' else 180} deg (hip to ankle {np.hypot(*d):.3f} m)")
        phi = np.arctan2(a[1], a[0]) - np.arctan2(b[1], b[0])
        knee = -np.arccos(c) + phi  # the flexed branch (knee < 0)
        knee = (knee + np.pi) % (2 * np.pi) - np.pi
        if knee > 0:
            knee = np.arccos(c) + phi
        v = a + _rz(knee, b)
        h = np.arctan2(d[1], d[0]) - np.arctan2(v[1], v[0])
        h = (h + np.pi) % (2 * np.pi) - np.pi
        pose.update({f"hip_{side}": float(h), f"knee_{side}": float(knee), f"ankle_{side}": float(beta - h - knee)})
    return {k: pose[k] for k in POSE}


def _upright_lengths(text) -> dict:
    """Musculotendon length (m) of each right-leg muscle group at the upright pose (q = 0)."""
    from .functions import ModelFunctions
    from .model import load_model

    model = load_model(None, text=text)
    lengths = np.asarray(ModelFunctions(model).muscle_paths(np.zeros(model.nq))[0]).ravel()
    return {m.name[:-2]: float(lengths[i]) for i, m in enumerate(model.muscles) if m.name.endswith("_r")}


def bicycle_rider_urdf(fit: BikeFit | None = None, ref=DATA, via_width: float = VIA_WIDTH,
                       knee: str = KNEE) -> tuple[str, list]:
    """The URDF text of the bicycle-rider with ``fit`` (default: the shipped model) and
    [(muscle, moving point, max fit residual m)] of the right leg; ``knee``: the knee geometry of the
    muscle paths (:data:`KNEES`; "2D_gait" gives ``models/bicycle_rider_2dgait_knee.urdf``)."""
    fit = fit or BikeFit()
    scales = (fit.thigh_scale, fit.shank_scale, fit.foot_scale)
    R = Reference(ref, scales, knee)
    fibre = None
    if any(s != 1.0 for s in scales):
        plain = dataclasses.replace(fit, thigh_scale=1.0, shank_scale=1.0, foot_scale=1.0)
        before = _upright_lengths(_text(Reference(ref, knee=knee), plain, via_width)[0])
        after = _upright_lengths(_text(R, fit, via_width)[0])
        fibre = {g: after[g] / before[g] for g in before}
    return _text(R, fit, via_width, fibre)


# --- validation ----------------------------------------------------------------------------------

@dataclass
class FitReport:
    """What ``check_fit`` measured over one crank revolution (angles in deg)."""

    fit: BikeFit
    closure_residual: float                # max over the revolution, m
    knee_flexion_bdc_deg: float            # right knee flexion (> 0) at bottom dead centre
    ranges_deg: dict                       # coordinate -> (min, max) over the revolution
    limits_deg: dict                       # coordinate -> (lower, upper) joint range
    mtu_ratio: dict                        # muscle -> (min, max) MTU length / (l_opt + l_slack)

    def lines(self) -> list:
        f = self.fit
        out = [f"seat: hip joint centre {f.seat_height:.4f} m above and {f.seat_setback:.4f} m behind the crank "
               f"axis (seat-tube angle {f.seat_tube_angle_deg:.1f} deg, "
               f"{np.hypot(f.seat_height, f.seat_setback):.4f} m "
               f"from it); crank {f.crank_length:.4f} m",
               f"closure over the revolution (feet at the reference pedal angles): max residual "
               f"{self.closure_residual:.1e} m; knee flexion at bottom dead centre {self.knee_flexion_bdc_deg:.1f} deg"]
        for c, (lo, hi) in self.ranges_deg.items():
            a, b = self.limits_deg[c]
            out.append(f"  {c:8s} {lo:7.1f} .. {hi:6.1f} deg   (joint range {a:.0f} .. {b:.0f} deg)")
        lo = min(v[0] for v in self.mtu_ratio.values())
        hi = max(v[1] for v in self.mtu_ratio.values())
        out.append(f"musculotendon lengths / (l_opt + l_slack) over the revolution: {lo:.2f} .. {hi:.2f}")
        return out


def check_fit(model, fit: BikeFit | None = None, samples=CHECK_SAMPLES, where=None) -> FitReport:
    """Check a (generated) bicycle-rider: the feet follow the pedaling problem's reference pedal
    angles over one crank revolution on one branch (continuation in 360/samples deg steps, closure
    residual <= 1e-8 m, back to the start after the revolution), and the hip, knee and ankle of
    both legs stay within their joint ranges. Raises InputError (one line, naming the model, the
    coordinate and the crank angle) otherwise; returns the FitReport."""
    from ..goals import fourier
    from ..problems.pedaling import fit_reference, read_reference
    from ..problems.pedaling_guess import pose_from_pedal_angles
    from .functions import ModelFunctions

    fit = fit or BikeFit()
    where = where or model.where
    ref = fourier(fit_reference(*read_reference()))
    ix = model.coordinate_index
    legs = [f"{j}_{s}" for s in "rl" for j in ("hip", "knee", "ankle")]
    cols = [ix(c) for c in legs]
    lo = model.pin.lowerPositionLimit[cols] - np.radians(RANGE_MARGIN_DEG)
    hi = model.pin.upperPositionLimit[cols] + np.radians(RANGE_MARGIN_DEG)
    th = np.linspace(0.0, 2 * np.pi, samples + 1)
    q, worst, Q = None, 0.0, []
    fns = ModelFunctions(model)
    for k, t in enumerate(th):
        q, res = pose_from_pedal_angles(model, t, float(ref(t)), float(ref(t + np.pi)), q, closure=fns.closure)
        if not res <= 1e-8:
            raise InputError(f"{where}: the feet cannot stay on the pedals at crank {np.degrees(t):.0f} deg "
                             f"with the feet at the reference pedal angles (closure residual {res:.1e} m): "
                             "a leg cannot reach "
                             "its pedal there")
        if Q and np.max(np.abs(q[cols] - Q[-1][cols])) > 0.3:
            raise InputError(f"{where}: the legs jump to another branch at crank {np.degrees(t):.0f} deg; "
                             "the fit is outside what the model can pedal")
        worst = max(worst, res)
        Q.append(q.copy())
    Q = np.array(Q)
    if np.max(np.abs(Q[-1, cols] - Q[0, cols])) > 1e-6:
        raise InputError(f"{where}: the legs do not return to their start after a crank revolution")
    for j, c in enumerate(legs):
        for bound, bad in ((lo[j], Q[:, cols[j]] < lo[j] - 1e-9), (hi[j], Q[:, cols[j]] > hi[j] + 1e-9)):
            if bad.any():
                k = int(np.flatnonzero(bad)[np.argmax(np.abs(Q[bad, cols[j]] - bound))])
                raise InputError(f"{where}: {c} reaches {np.degrees(Q[k, cols[j]]):.1f} deg at crank "
                                 f"{np.degrees(th[k]):.0f} deg, more than {RANGE_MARGIN_DEG:g} deg outside its "
                                 f"range {np.degrees(lo[j]) + RANGE_MARGIN_DEG:.0f} .. "
                                 f"{np.degrees(hi[j]) - RANGE_MARGIN_DEG:.0f} "
                                 "deg (the range the muscle paths were fitted on)")
    fun = fns.muscle_paths.map(len(Q))
    L = np.asarray(fun(Q.T)[0])
    ratio = {}
    for i, m in enumerate(model.muscles):
        r = L[i] / (m.l_opt + m.l_slack)
        ratio[m.name] = (float(r.min()), float(r.max()))
    bdc = int(np.argmin(np.abs(th - np.pi)))
    return FitReport(fit, worst, float(-np.degrees(Q[bdc, ix("knee_r")])),
                     {c: (float(np.degrees(Q[:, cols[j]].min())), float(np.degrees(Q[:, cols[j]].max())))
                      for j, c in enumerate(legs)},
                     {c: (float(np.degrees(lo[j])) + RANGE_MARGIN_DEG, float(np.degrees(hi[j])) - RANGE_MARGIN_DEG)
                      for j, c in enumerate(legs)},
                     ratio)


def _describe(fit):
    ch = fit.changed()
    return ", ".join(f"{k} {v:g}" for k, v in ch.items()) if ch else "the default fit"


def make_bicycle_rider(fit: BikeFit | None = None, out=None, check=True):
    """Generate (and by default check) the bicycle-rider with ``fit``; write it to ``out``
    (atomically) if given. Returns (Model, FitReport or None); raises InputError for a fit the
    model cannot pedal. The Model's ``path`` is ``out`` (None without it)."""
    from ..io.atomic import write_text
    from .model import load_model

    fit = fit or BikeFit()
    text, _ = bicycle_rider_urdf(fit)
    label = f"{out if out is not None else 'bicycle-rider'} ({_describe(fit)})"
    try:
        model = load_model(None, text=text)
    except Exception as e:  # noqa: BLE001 -- a ModelError of a generated file: say which fit
        raise InputError(f"{label}: the generated model does not load ({e})") from None
    report = check_fit(model, fit, where=label) if check else None
    if out is not None:
        write_text(out, text)
        model = load_model(Path(out).resolve())  # results name it from anywhere
    log.info("bicycle-rider %s: %s", label, "checked" if check else "not checked")
    return model, report


def sweep_model(**values):
    """(Model, URDF text) of the bicycle-rider with the fit parameters ``values``, checked: what a
    sweep point with model parameters builds its problem on (pinped.sweep.run)."""
    fit = fit_from(**values)
    model, _ = make_bicycle_rider(fit)
    return model, bicycle_rider_urdf(fit)[0]
