"""pinped's contact spheres and walker against OpenSim's check tables (docs/models.md).

Usage: ``python tools/compare_contact_opensim.py``. Prints, for the shipped smooth friction
(``friction_smoothing`` default) and for OpenSim's sharp min (``friction_smoothing="0"``):

* the contact force on a one-body model against ``contact_force_check.csv`` (4 spheres x 120
  states, OpenSim's SmoothSphereHalfSpaceForce; from ``tools/make_contact_check.py``);
* the whole walker's inverse dynamics with contact against ``walker_inverse_dynamics_check.csv``
  (60 states, OpenSim's InverseDynamicsSolver; from ``tools/make_walker_check.py``).

``tests/test_contact.py`` and ``tests/test_walker_model.py`` assert on the same functions.
"""
from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
REFERENCE = ROOT / "tests" / "data" / "reference"  # vendored, see its README.md
WALKER = ROOT / "pinped" / "models" / "walker_2d.urdf"
PARAMS = ("stiffness", "dissipation", "static_friction", "dynamic_friction", "viscous_friction",
          "transition_velocity", "derivative_smoothing", "hertz_smoothing", "hunt_crossley_smoothing")
SHARP = 'friction_smoothing="0"'
OPENSIM_NAMES = {"hip_flexion_r": "hip_r", "knee_angle_r": "knee_r", "ankle_angle_r": "ankle_r",
                 "hip_flexion_l": "hip_l", "knee_angle_l": "knee_l", "ankle_angle_l": "ankle_l"}


def _csv(name, ref=REFERENCE):
    with open(Path(ref) / name, newline="") as f:
        return list(csv.DictReader(f))


def spheres(ref=REFERENCE) -> dict:
    return {r["sphere"]: r for r in _csv("contact_spheres_2D_gait.csv", ref)}


def one_body(sphere, extra="", ref=REFERENCE) -> str:
    """URDF text: a body on x, y slides and a z rotation (OpenSim's PlanarJoint) carrying the sphere
    ``sphere`` of contact_spheres_2D_gait.csv against the floor y = 0; ``extra`` more attributes."""
    s = spheres(ref)[sphere]
    params = " ".join(f'{p}="{s[p]}"' for p in PARAMS)
    return f"""<robot name="one_body" xmlns:pinped="urn:pinped">
  <pinped:gravity xyz="0 -9.81 0"/>
  <link name="ground"/><link name="slide_x"/><link name="slide_y"/>
  <link name="body"><inertial><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tx" type="prismatic"><parent link="ground"/><child link="slide_x"/><axis xyz="1 0 0"/>
    <limit lower="-5" upper="5" effort="0" velocity="0"/></joint>
  <joint name="ty" type="prismatic"><parent link="slide_x"/><child link="slide_y"/><axis xyz="0 1 0"/>
    <limit lower="-5" upper="5" effort="0" velocity="0"/></joint>
  <joint name="rz" type="revolute"><parent link="slide_y"/><child link="body"/><axis xyz="0 0 1"/>
    <limit lower="-5" upper="5" effort="0" velocity="0"/></joint>
  <pinped:contact name="{sphere}" link="body" xyz="{s['location_m']}" radius="{s['radius_m']}" {params}
                  normal="0 1 0" point="0 0 0" {extra}/>
</robot>"""


def contact_errors(extra="", ref=REFERENCE) -> np.ndarray:
    """(480, 5): per state of contact_force_check.csv |F - F_osim| / |F_osim|, |Mz - Mz_osim| /
    (|F_osim| lever), the indentation (m), |F_osim| (N) and |J^T F on the slides - F| (N): pinped's
    generalized forces on tx, ty, rz against OpenSim's force and torque about the body origin."""
    from pinped.model.contact import contact_function
    from pinped.model import load_model

    rows = _csv("contact_force_check.csv", ref)
    out = []
    for name in spheres(ref):
        model = load_model(None, text=one_body(name, extra, ref))
        fun = contact_function(model)
        ix = [model.coordinate_index(c) for c in ("tx", "ty", "rz")]
        for r in (r for r in rows if r["sphere"] == name):
            q, v = np.zeros(3), np.zeros(3)
            q[ix] = [float(r["tx_m"]), float(r["ty_m"]), float(r["angle_rad"])]
            v[ix] = [float(r["tx_speed_m_s"]), float(r["ty_speed_m_s"]), float(r["angle_speed_rad_s"])]
            F, P, tau = (np.asarray(x) for x in fun(q, v))
            tau = tau.ravel()[ix]
            ref_f = np.array([float(r["force_x_N"]), float(r["force_y_N"])])
            lever = np.hypot(*(P[:2, 0] - q[ix[:2]]))
            scale = np.linalg.norm(ref_f)
            out.append((np.linalg.norm(tau[:2] - ref_f) / scale,
                        abs(tau[2] - float(r["torque_z_Nm"])) / (scale * lever),
                        float(r["indentation_m"]), scale, np.max(np.abs(tau[:2] - F[:2, 0]))))
    return np.array(out)


def inverse_dynamics_errors(model, ref=REFERENCE):
    """(|RNEA - contact - OpenSim| (60, 10) per state and coordinate, N or N m; the sum of the
    contact force magnitudes per state, N) on walker_inverse_dynamics_check.csv."""
    import pinocchio as pin

    from pinped.model.contact import contact_function

    rows = _csv("walker_inverse_dynamics_check.csv", ref)
    names = [c[2:] for c in rows[0] if c.startswith("q_")]
    ix = [model.coordinate_index(OPENSIM_NAMES.get(n, n)) for n in names]
    data = model.pin.createData()
    fun = contact_function(model)
    err, force = [], []
    for r in rows:
        q, v, a = (np.zeros(model.nq) for _ in range(3))
        for arr, pre in ((q, "q_"), (v, "qdot_"), (a, "qddot_")):
            arr[ix] = [float(r[pre + n]) for n in names]
        F, _, tau_c = (np.asarray(x) for x in fun(q, v))
        tau = pin.rnea(model.pin, data, q, v, a) - tau_c.ravel()
        err.append(np.abs(tau[ix] - [float(r["tau_" + n]) for n in names]))
        force.append(np.linalg.norm(F, axis=0).sum())
    return np.array(err), np.array(force)


def sharp_walker():
    """models/walker_2d.urdf with OpenSim's sharp friction min (friction_smoothing 0)."""
    from pinped.model import load_model

    return load_model(None, text=WALKER.read_text().replace('normal="0 1 0"', f'{SHARP} normal="0 1 0"'))


def main():
    from pinped.model import load_model

    for label, extra, walker in (("smooth friction (shipped)", "", load_model(WALKER)),
                                 ("OpenSim's sharp min", SHARP, sharp_walker())):
        e = contact_errors(extra)
        err, force = inverse_dynamics_errors(walker)
        print(f"{label}:")
        print(f"  contact force, {len(e)} states: max |F - F_OpenSim| / |F_OpenSim| = {e[:, 0].max():.2e}, "
              f"max torque error / (|F| lever) = {e[:, 1].max():.2e}")
        print(f"  walker inverse dynamics with contact, {len(err)} states: max abs error {err.max():.2e} N or N m, "
              f"max relative to the contact force {np.max(err.max(axis=1)[force > 1] / force[force > 1]):.2e} "
              f"over the {np.sum(force > 1)} states with more than 1 N (median contact force {np.median(force):.0f} N)")


if __name__ == "__main__":
    main()
