"""Inverse dynamics of the 2D_gait skeleton with its contact spheres, computed with OpenSim.

Usage (in an environment with OpenSim's Python package, ``pip install opensim``; it cannot share a
process with casadi, so this script imports nothing of pinped)::

    python tools/make_walker_check.py [--out tests/data/reference/walker_inverse_dynamics_check.csv]

It builds the 2D_gait skeleton in OpenSim from the same tables ``tools/make_walker.py`` reads
(``segments.csv``, 2D_gait rows: pelvis on a PlanarJoint, hip, knee, ankle and lumbar PinJoints,
subtalar and mtp WeldJoints, the talus, calcn and toes bodies kept separate; the left leg mirrors
the right one, z -> -z) and the four SmoothSphereHalfSpaceForce spheres of
``contact_spheres_2D_gait.csv`` against the floor (ground origin, orientation (0, 0, -pi/2)). At
sampled states (q, qdot, qddot), the pelvis height chosen so that some spheres are in contact, it
records OpenSim's ``InverseDynamicsSolver`` generalized forces: M qddot + C - gravity - contact.
``tests/test_walker_model.py`` compares ``models/walker_2d.urdf`` (Pinocchio's RNEA minus pinped's
contact loads) with them: a check of the lumped feet, the pelvis joint convention and the contact
points together.
"""
from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "tests" / "data" / "reference"
OUT = REFERENCE / "walker_inverse_dynamics_check.csv"
MODEL = "2D_gait"
#: coordinates in the order of the CSV columns (OpenSim names; pinped's: hip_r for hip_flexion_r ...)
COORDS = ("pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r", "ankle_angle_r",
          "hip_flexion_l", "knee_angle_l", "ankle_angle_l", "lumbar")
SAMPLES = 60
SEED = 23


def _rows(name):
    with open(REFERENCE / name, newline="") as f:
        return [r for r in csv.DictReader(f) if r.get("model", MODEL) == MODEL]


def build(osim):
    """The OpenSim model, its coordinates by name."""
    seg = {r["body"]: r for r in _rows("segments.csv")}
    m = osim.Model()
    m.setName("walker_check")
    m.setGravity(osim.Vec3(0, -9.81, 0))
    bodies = {}

    def body(name, side):
        r = seg[name if name in ("pelvis", "torso") else f"{name}_r"]
        z = 1.0 if side != "l" else -1.0
        com = osim.Vec3(float(r["com_x_m"]), float(r["com_y_m"]), z * float(r["com_z_m"]))
        I = osim.Inertia(float(r["Ixx"]), float(r["Iyy"]), float(r["Izz"]), float(r["Ixy"]),
                         z * float(r["Ixz"]), z * float(r["Iyz"]))
        full = name if side is None else f"{name}_{side}"
        b = osim.Body(full, float(r["mass_kg"]), com, I)
        m.addBody(b)
        bodies[full] = b
        return b, r, z

    def offset(r, z):
        return osim.Vec3(float(r["joint_in_parent_x_m"]), float(r["joint_in_parent_y_m"]),
                         z * float(r["joint_in_parent_z_m"]))

    pelvis, _, _ = body("pelvis", None)
    m.addJoint(osim.PlanarJoint("groundPelvis", m.getGround(), osim.Vec3(0), osim.Vec3(0), pelvis,
                                osim.Vec3(0), osim.Vec3(0)))
    names = {"groundPelvis": ("pelvis_tilt", "pelvis_tx", "pelvis_ty")}
    for side in "rl":
        parent = pelvis
        for child, joint, coord, kind in (("femur", "hip", "hip_flexion", "pin"), ("tibia", "knee", "knee_angle", "pin"),
                                          ("talus", "ankle", "ankle_angle", "pin"), ("calcn", "subtalar", None, "weld"),
                                          ("toes", "mtp", None, "weld")):
            b, r, z = body(child, side)
            args = (f"{joint}_{side}", parent, offset(r, z), osim.Vec3(0), b, osim.Vec3(0), osim.Vec3(0))
            j = osim.PinJoint(*args) if kind == "pin" else osim.WeldJoint(*args)
            m.addJoint(j)
            if coord:
                names[j.getName()] = (f"{coord}_{side}",)
            parent = b
    torso, r, z = body("torso", None)
    m.addJoint(osim.PinJoint("lumbar", pelvis, offset(r, z), osim.Vec3(0), torso, osim.Vec3(0), osim.Vec3(0)))
    names["lumbar"] = ("lumbar",)
    floor = osim.ContactHalfSpace(osim.Vec3(0), osim.Vec3(0, 0, -math.pi / 2), m.getGround(), "floor")
    m.addContactGeometry(floor)
    for sp in _rows("contact_spheres_2D_gait.csv"):
        loc = [float(t) for t in sp["location_m"].split()]
        sphere = osim.ContactSphere(float(sp["radius_m"]), osim.Vec3(*loc), bodies[sp["body"]], sp["sphere"])
        m.addContactGeometry(sphere)
        f = osim.SmoothSphereHalfSpaceForce(sp["force"], sphere, floor)
        for p, setter in (("stiffness", f.set_stiffness), ("dissipation", f.set_dissipation),
                          ("static_friction", f.set_static_friction), ("dynamic_friction", f.set_dynamic_friction),
                          ("viscous_friction", f.set_viscous_friction),
                          ("transition_velocity", f.set_transition_velocity),
                          ("derivative_smoothing", f.set_constant_contact_force),
                          ("hertz_smoothing", f.set_hertz_smoothing),
                          ("hunt_crossley_smoothing", f.set_hunt_crossley_smoothing)):
            setter(float(sp[p]))
        m.addForce(f)
    state = m.initSystem()
    coords = {}
    for jname, cnames in names.items():
        j = m.getJointSet().get(jname)
        for i, cn in enumerate(cnames):
            coords[cn] = j.get_coordinates(i)
    return m, state, coords


def rows(osim):
    m, state, coords = build(osim)
    nu = state.getNU()
    uindex = {}
    for name, c in coords.items():  # which entry of u each coordinate's speed is
        for other in coords.values():
            other.setSpeedValue(state, 0.0)
        c.setSpeedValue(state, 1.0)
        u = np.array([state.getU().get(i) for i in range(nu)])
        uindex[name] = int(np.argmax(np.abs(u)))
    rng = np.random.default_rng(SEED)
    solver = osim.InverseDynamicsSolver(m)
    cg = m.getContactGeometrySet()
    spheres = [osim.ContactSphere.safeDownCast(cg.get(i)) for i in range(cg.getSize()) if cg.get(i).getName() != "floor"]
    out = []
    lo = {"pelvis_tilt": -0.35, "pelvis_tx": -0.5, "hip_flexion": -0.5, "knee_angle": -1.2, "ankle_angle": -0.5,
          "lumbar": -0.3}
    hi = {"pelvis_tilt": 0.2, "pelvis_tx": 0.5, "hip_flexion": 0.9, "knee_angle": 0.0, "ankle_angle": 0.4,
          "lumbar": 0.3}
    for k in range(SAMPLES):
        q = {}
        for name in COORDS:
            key = name[:-2] if name[-2:] in ("_r", "_l") else name
            q[name] = rng.uniform(lo[key], hi[key]) if key in lo else 0.0
        qd = {name: rng.uniform(-2.0, 2.0) for name in COORDS}
        qdd = {name: rng.uniform(-10.0, 10.0) for name in COORDS}
        for name in COORDS:
            coords[name].setValue(state, q[name] if name != "pelvis_ty" else 1.0, False)
        m.realizePosition(state)
        # pelvis height: the lowest sphere 0..15 mm into the floor
        low = min(sp.getFrame().findStationLocationInGround(state, sp.get_location()).get(1) - sp.getRadius()
                  for sp in spheres)
        q["pelvis_ty"] = 1.0 - low - rng.uniform(0.0, 0.015)
        for name in COORDS:
            coords[name].setValue(state, q[name], False)
            coords[name].setSpeedValue(state, qd[name])
        m.realizeDynamics(state)
        udot = osim.Vector(nu, 0.0)
        for name in COORDS:
            udot.set(uindex[name], qdd[name])
        tau = solver.solve(state, udot)
        out.append([k] + [f"{q[n]:.17g}" for n in COORDS] + [f"{qd[n]:.17g}" for n in COORDS]
                   + [f"{qdd[n]:.17g}" for n in COORDS] + [f"{tau.get(uindex[n]):.17g}" for n in COORDS]
                   + [f"opensim {osim.__version__} (PyPI)"])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    import opensim as osim

    data = rows(osim)
    head = (["sample"] + [f"q_{n}" for n in COORDS] + [f"qdot_{n}" for n in COORDS] + [f"qddot_{n}" for n in COORDS]
            + [f"tau_{n}" for n in COORDS] + ["computed_with"])
    tmp = args.out.with_suffix(".tmp")
    with open(tmp, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(head)
        wr.writerows(data)
    tmp.replace(args.out)
    print(f"wrote {args.out} ({len(data)} rows, {data[0][-1]})")


if __name__ == "__main__":
    main()
