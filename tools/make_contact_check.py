"""Compute OpenSim's SmoothSphereHalfSpaceForce on the 2D_gait contact spheres at sampled states.

Usage (in an environment with OpenSim's Python package, ``pip install opensim``; it cannot share a
process with casadi, so this script imports nothing of pinped)::

    python tools/make_contact_check.py [--out tests/data/reference/contact_force_check.csv]

For each sphere of ``tests/data/reference/contact_spheres_2D_gait.csv`` it builds a one-body OpenSim
model: the sphere's body on a PlanarJoint (coordinates rotation z, translation x, y) to ground,
the ContactSphere at the CSV location, the ContactHalfSpace ``floor`` on ground at the origin with
orientation (0, 0, -pi/2) as in 2D_gait.osim, and the SmoothSphereHalfSpaceForce with the CSV
parameters. On a grid of indentations (the body height set so that the sphere indents the floor
by that much), slip and normal speeds and body angles/angular speeds, it records the force and
torque on the sphere's body (ground frame; torque about the body origin, OpenSim's
``getRecordValues``). pinped's test (tests/test_contact.py) rebuilds the same one-body model as a
URDF and compares its contact loads with these rows.
"""
from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "tests" / "data" / "reference"
OUT = REFERENCE / "contact_force_check.csv"
#: target indentations (m): out of contact, at the surface, and into it
INDENTATIONS = (-0.002, 0.0, 0.0005, 0.001, 0.003, 0.006, 0.01, 0.02)
#: body speeds (x, y in m/s); the contact point's slip is vx plus the rotation's share
SPEEDS_X = (0.0, 0.1, 0.2, -0.35, 1.0)
SPEEDS_Y = (-0.2, 0.0, 0.15)
ANGLES = (-0.3, 0.0, 0.25)       # rad, body rotation about z
RATES = (0.0, 2.0, -1.5)         # rad/s, body angular speed about z
COLUMNS = ["sphere", "body", "location_m", "radius_m", "angle_rad", "tx_m", "ty_m", "angle_speed_rad_s",
           "tx_speed_m_s", "ty_speed_m_s", "indentation_m", "force_x_N", "force_y_N", "force_z_N",
           "torque_x_Nm", "torque_y_Nm", "torque_z_Nm", "computed_with", "source"]


def spheres(ref=REFERENCE):
    with open(ref / "contact_spheres_2D_gait.csv", newline="") as f:
        return list(csv.DictReader(f))


def one_body_model(osim, row):
    """OpenSim model: ground -> PlanarJoint -> body carrying the sphere of ``row``; the floor."""
    m = osim.Model()
    m.setGravity(osim.Vec3(0, -9.81, 0))
    body = osim.Body(row["body"], 1.0, osim.Vec3(0), osim.Inertia(0.01))
    m.addBody(body)
    joint = osim.PlanarJoint("planar", m.getGround(), body)
    m.addJoint(joint)
    loc = [float(t) for t in row["location_m"].split()]
    sphere = osim.ContactSphere(float(row["radius_m"]), osim.Vec3(*loc), body, row["sphere"])
    m.addContactGeometry(sphere)
    floor = osim.ContactHalfSpace(osim.Vec3(0), osim.Vec3(0, 0, -math.pi / 2), m.getGround(), "floor")
    m.addContactGeometry(floor)
    force = osim.SmoothSphereHalfSpaceForce(row["force"], sphere, floor)
    force.set_stiffness(float(row["stiffness"]))
    force.set_dissipation(float(row["dissipation"]))
    force.set_static_friction(float(row["static_friction"]))
    force.set_dynamic_friction(float(row["dynamic_friction"]))
    force.set_viscous_friction(float(row["viscous_friction"]))
    force.set_transition_velocity(float(row["transition_velocity"]))
    force.set_constant_contact_force(float(row["derivative_smoothing"]))
    force.set_hertz_smoothing(float(row["hertz_smoothing"]))
    force.set_hunt_crossley_smoothing(float(row["hunt_crossley_smoothing"]))
    m.addForce(force)
    return m, joint, force, loc


def rows(osim):
    out = []
    version = f"opensim {osim.__version__} (PyPI)"
    for sp in spheres():
        m, joint, force, loc = one_body_model(osim, sp)
        state = m.initSystem()
        rz, tx, ty = (joint.get_coordinates(i) for i in range(3))
        r = float(sp["radius_m"])
        k = 0
        for d in INDENTATIONS:
            for vx in SPEEDS_X:
                for vy in SPEEDS_Y:
                    a, w = ANGLES[k % 3], RATES[(k // 3) % 3]
                    k += 1
                    # sphere centre height = r - d: y_c = ty + sin(a) lx + cos(a) ly
                    y = r - d - (math.sin(a) * loc[0] + math.cos(a) * loc[1])
                    for c, val, spd in ((rz, a, w), (tx, 0.1, vx), (ty, y, vy)):
                        c.setValue(state, val, False)
                        c.setSpeedValue(state, spd)
                    m.realizeDynamics(state)
                    vals = force.getRecordValues(state)
                    f = [vals.get(i) for i in range(6)]
                    out.append([sp["sphere"], sp["body"], sp["location_m"], sp["radius_m"], f"{a:.17g}", "0.1",
                                f"{y:.17g}", f"{w:.17g}", f"{vx:.17g}", f"{vy:.17g}", f"{d:.17g}",
                                *(f"{x:.17g}" for x in f), version, sp["source"]])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    import opensim as osim

    data = rows(osim)
    tmp = args.out.with_suffix(".tmp")
    with open(tmp, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(COLUMNS)
        wr.writerows(data)
    tmp.replace(args.out)
    print(f"wrote {args.out} ({len(data)} rows, {data[0][-2]})")


if __name__ == "__main__":
    main()
