"""Build pinped/data/pedal_angle_reference.csv, the default pedal-angle profile of the pedaling
problem (docs/pedaling.md, "Reference pedal angle").

No tabulated pedal-angle profile was found (reference/pedaling.md section 2c). The profile is built
from the two ankle key points of Cavanagh & Sanderson quoted by Wozniak Timmer 1991
(reference/joint_kinematics_keypoints.csv): the ankle is most dorsiflexed, +13 deg, at crank 90 deg
and most plantarflexed, -37 deg, at crank 285 deg. Between them the ankle angle follows half cosine
waves (a C1 periodic curve with exactly those two extrema and no others):

    ankle(theta) = -12 + 25 cos(pi (theta - 90) / 195)     for theta in [90, 285] deg
    ankle(theta) = -12 - 25 cos(pi (theta - 285) / 165)    for theta in [285, 450] deg

The pedal (foot) angle is what the problem tracks: at each crank angle (1 deg steps) the right leg of
models/bicycle_rider.urdf is put at that ankle angle, the loop closure is solved for hip and knee,
and the foot's absolute angle hip + knee + ankle (the pelvis is level, all joints turn about +z;
0 = foot frame level, positive toe up) is written out in degrees, every 5 deg of crank angle.

    python tools/make_pedal_reference.py [--out FILE]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from pinped.io import atomic
from pinped.model import load_model
from pinped.model.kinematics import solve_closure
from pinped.problems import model_path

ROOT = Path(__file__).resolve().parent.parent
#: (crank angle, ankle angle) deg of the two key points
DORSI = (90.0, 13.0)
PLANTAR = (285.0, -37.0)


def ankle_profile(theta_deg):
    """Ankle angle (deg, dorsiflexion > 0) at crank angles theta (deg), from the two key points."""
    th = (np.asarray(theta_deg, float) - DORSI[0]) % 360.0 + DORSI[0]
    mid, amp = (DORSI[1] + PLANTAR[1]) / 2, (DORSI[1] - PLANTAR[1]) / 2
    down = PLANTAR[0] - DORSI[0]
    up = 360.0 - down
    return np.where(th <= PLANTAR[0], mid + amp * np.cos(np.pi * (th - DORSI[0]) / down),
                    mid - amp * np.cos(np.pi * (th - PLANTAR[0]) / up))


def pedal_profile(model, theta_deg):
    """Right foot angle (deg) at the crank angles theta (deg, increasing), ankle from
    :func:`ankle_profile`, hip and knee from the loop closure (continued from the reference pose)."""
    ix = model.coordinate_index
    q = model.reference_pose.copy()
    out = []
    for th, an in zip(theta_deg, ankle_profile(theta_deg)):
        q[ix("crank")], q[ix("ankle_r")] = np.radians(th), np.radians(an)
        q, res = solve_closure(model, q)
        if res > 1e-10:
            raise RuntimeError(f"closure not solved at crank {th} deg (residual {res:.1e} m)")
        out.append(np.degrees(q[ix("hip_r")] + q[ix("knee_r")] + q[ix("ankle_r")]))
    return np.array(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(ROOT / "pinped" / "data" / "pedal_angle_reference.csv"))
    args = ap.parse_args()
    model = load_model(model_path("bicycle_rider.urdf"))
    fine = np.arange(0.0, 360.0, 1.0)  # 1 deg continuation steps keep the closure on its branch
    beta = pedal_profile(model, fine)
    keep = fine % 5 == 0
    lines = ["# Reference pedal (right foot) angle vs right crank angle; made by tools/make_pedal_reference.py",
             "# crank_angle_deg: 0 = right pedal at top dead centre, forward pedaling positive",
             "# pedal_angle_deg: absolute foot angle hip + knee + ankle, 0 = foot frame level, toe up > 0",
             "# source: ankle key points +13 deg at crank 90, -37 deg at crank 285 (Cavanagh & Sanderson via",
             "#   Wozniak Timmer 1991; reference/joint_kinematics_keypoints.csv), half-cosine ankle between them,",
             "#   hip and knee of models/bicycle_rider.urdf from the loop closure",
             "crank_angle_deg,pedal_angle_deg,ankle_angle_deg"]
    lines += [f"{t:.0f},{b:.4f},{a:.4f}" for t, b, a in zip(fine[keep], beta[keep], ankle_profile(fine[keep]))]
    atomic.write_text(args.out, "\n".join(lines) + "\n")
    print(f"wrote {args.out}: pedal angle {beta.min():.1f} .. {beta.max():.1f} deg")


if __name__ == "__main__":
    main()
