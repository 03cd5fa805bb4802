"""Generate ``models/bicycle_rider.urdf`` (every number traceable) and compare it with OpenSim.

Usage: ``python tools/make_bicycle_rider.py [--reference DIR] [--knee {gait10dof18musc,2D_gait}] [--out FILE]
[--validate] [--smoothing]``. ``--knee 2D_gait`` writes ``models/bicycle_rider_2dgait_knee.urdf``, the
paths with 2D_gait's fixed knee centre (the shipped model before the gait10dof18musc knee).

The generator is :mod:`pinped.model.bicycle` (also ``pinped model bicycle-rider`` with bike-fit
parameters); its data are the 2D_gait rows of the OpenSim reference tables (segments.csv, muscles.csv,
muscle_path_points.csv, muscle_moving_point_splines.csv), vendored in ``pinped/data/bicycle_rider/``.
This script writes the default fit (the shipped file) from ``--reference`` (default: the vendored
copy) and, with ``--validate`` / ``--smoothing``, prints the comparisons of docs/models.md, which need
OpenSim's check table ``mtu_length_moment_arm_check.csv`` (vendored in ``tests/data/reference/``).

Choices made in the generator (documented in docs/models.md):
* pelvis welded to the ground, its axes parallel to the ground's (pelvis tilt 0), placed so that the
  right hip joint centre (2D_gait: (-0.0682778, -0.0638354, 0.0823307) m in the pelvis frame) sits
  at the seat position (x, y from the crank axis), the position of ``models/simple_pedal.urdf``;
  pelvis path points are kept in the pelvis frame, so hip_r equals OpenSim's hip_flexion_r;
* foot = talus + calcn + toes lumped (welded in 2D_gait) in the talus frame; calcn points are moved
  into it by the subtalar offset; the pedal pin is the MTP joint centre;
* the left leg mirrors the right one (z -> -z), muscles included;
* OpenSim's MovingPathPoints (quadriceps insertions) become polynomials of the knee angle, least
  squares through the spline knots within the knee range; with the gait10dof18musc knee (default)
  every shank point of a muscle crossing the knee (RF, VAS, HAMS, BFsh) becomes a polynomial of the
  knee angle that puts it where gait10dof18musc's moving knee centre puts it relative to the thigh
  (OpenSim's splines evaluated, least squares on the knee range + 5 deg of flexion);
  conditional points become smooth via points
  (``<pinped:via>``); bounds at or beyond the coordinate's range are dropped (written as inf).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pinped.model.bicycle import (DATA, KNEE, KNEES, MODEL, MOVING_DEGREE, VIA_WIDTH, BikeFit,  # noqa: E402
                                  Reference, _rows, _text)

REFERENCE = ROOT / "tests" / "data" / "reference"  # vendored copies, see its README.md
OUT = ROOT / "pinped" / "models" / "bicycle_rider.urdf"  # models/ in the checkout links there
OUT_2D_GAIT_KNEE = ROOT / "pinped" / "models" / "bicycle_rider_2dgait_knee.urdf"
__all__ = ["MODEL", "Reference", "urdf", "opensim_comparison", "comparison_table", "smoothing_effect"]


def urdf(R: Reference, via_width: float = VIA_WIDTH) -> tuple[str, list]:
    """The URDF text of the default fit from the tables of ``R`` and [(muscle, moving point, max
    knot residual m)] of the right leg."""
    return _text(R, BikeFit(), via_width)


def opensim_comparison(model, ref: Path = REFERENCE, side: str = "r", opensim_model: str = MODEL) -> dict:
    """Errors of ``model``'s paths against ``mtu_length_moment_arm_check.csv`` (the rows of
    ``opensim_model``, 2D_gait or gait10dof18musc; the muscles have the same names in both):
    {muscle: dict(length=(n,) m, arms=(n, 3) m (hip, knee, ankle), n_active=(n,))}, model minus
    OpenSim, on OpenSim's pose grid with hip_<side>, knee_<side>, ankle_<side> set to OpenSim's
    hip_flexion_r, knee_angle_r, ankle_angle_r (the pelvis frame is the ground's, see above)."""
    from pinped.model.functions import muscle_path_function as path_function

    opensim = {r["muscle"]: f"{r['pedal_label']}_{side}" for r in _rows(ref, "muscles.csv")}
    names = [m.name for m in model.muscles]
    cols = [model.coordinate_index(f"{j}_{side}") for j in ("hip", "knee", "ankle")]
    fun = path_function(model)
    out = {}
    import csv

    with open(Path(ref) / "mtu_length_moment_arm_check.csv", newline="") as f:
        check = [r for r in csv.DictReader(f) if r["model"] == opensim_model]
    for r in check:
        q = np.array(model.reference_pose, float)
        q[cols] = np.radians([float(r[c]) for c in ("hip_flexion_r_deg", "knee_angle_r_deg", "ankle_angle_r_deg")])
        l, Rm = (np.asarray(x) for x in fun(q))
        i = names.index(opensim[r["muscle"]])
        e = out.setdefault(opensim[r["muscle"]], {"length": [], "arms": [], "n_active": []})
        e["length"].append(float(l[i, 0]) - float(r["mtu_length_m"]))
        e["arms"].append(Rm[i, cols] - [float(r[c]) for c in ("moment_arm_hip_m", "moment_arm_knee_m", "moment_arm_ankle_m")])
        e["n_active"].append(int(r["n_active_path_points"]))
    return {k: {kk: np.array(vv) for kk, vv in v.items()} for k, v in out.items()}


def comparison_table(errors: dict) -> str:
    """Markdown table of per-muscle RMS and max errors (mm)."""
    lines = ["| muscle | RMS length (mm) | max length (mm) | RMS moment arm (mm) (hip, knee, ankle pooled) | "
             "max moment arm (mm) | RMS hip / knee / ankle (mm) |", "|---|---|---|---|---|---|"]
    for name, e in errors.items():
        L, A = 1e3 * e["length"], 1e3 * e["arms"]
        per = " / ".join(f"{x:.2f}" for x in np.sqrt(np.mean(A ** 2, axis=0)))
        lines.append(f"| {name} | {np.sqrt(np.mean(L ** 2)):.3f} | {np.max(np.abs(L)):.3f} | "
                     f"{np.sqrt(np.mean(A ** 2)):.2f} | {np.max(np.abs(A)):.2f} | {per} |")
    return "\n".join(lines)


def smoothing_effect(ref: Path = DATA, sharp_width: float = 1e-4, knee: str = KNEE) -> str:
    """Effect of the smooth via points: each right-leg muscle with a via point, swept over its via
    coordinate (others 0) in 0.1-deg steps, smooth (VIA_WIDTH) minus nearly sharp (``sharp_width``,
    OpenSim's on/off switch) path; moment arms compared more than 0.01 rad from the switch."""
    from pinped.model import load_model
    from pinped.model.functions import muscle_path_function as path_function
    from pinped.muscles.spec import ViaPoint

    R = Reference(ref, knee=knee)
    smooth = load_model(None, text=urdf(R)[0])
    sharp = load_model(None, text=urdf(R, sharp_width)[0])
    fs, fh = path_function(smooth), path_function(sharp)
    lines = ["| muscle | via coordinate, switch (rad) | length jump of the sharp path (mm) | max abs length "
             "difference (mm) | max abs moment-arm difference (mm) | moment-arm difference > 1 mm within (deg of "
             "the switch) |", "|---|---|---|---|---|---|"]
    for i, m in enumerate(smooth.muscles[: len(smooth.muscles) // 2]):
        for p in (p for p in m.points if isinstance(p, ViaPoint)):
            sw = p.upper if np.isfinite(p.upper) else p.lower
            lo, hi = sharp.pin.lowerPositionLimit[p.index], sharp.pin.upperPositionLimit[p.index]
            grid = np.radians(np.arange(np.degrees(lo), np.degrees(hi) + 1e-9, 0.1))
            Q = np.zeros((sharp.nq, grid.size))
            Q[p.index] = grid
            ls, rs = (np.asarray(x) for x in fs.map(grid.size)(Q))
            lh, rh = (np.asarray(x) for x in fh.map(grid.size)(Q))
            dl = 1e3 * np.abs(ls[i] - lh[i])
            dr = 1e3 * np.abs(rs[i, p.index::sharp.nq] - rh[i, p.index::sharp.nq])
            away = np.abs(grid - sw) > 0.01
            big = away & (dr > 1.0)
            Qj = np.zeros((sharp.nq, 2))
            Qj[p.index] = (sw - 0.002, sw + 0.002)
            jump = 1e3 * abs(float(np.diff(np.asarray(fh.map(2)(Qj)[0])[i])[0]))
            within = np.degrees(np.max(np.abs(grid[big] - sw))) if big.any() else 0.0
            lines.append(f"| {m.name} | {p.coordinate}, {sw:.4g} | {jump:.2f} | {dl.max():.2f} | "
                         f"{dr[away].max():.2f} | {within:.1f} |")
    return "\n".join(lines)


def knee_moment_arms(hips=(30.0, 60.0), knees=(-90.0, -100.0, -110.0, -120.0, -121.2)) -> str:
    """Markdown table of the knee moment arms (mm; > 0 extends the knee) of RF, VAS, HAMS and BFsh
    of the right leg in both shipped model files, ankle 0, other coordinates at the reference pose."""
    from pinped.model import load_model
    from pinped.muscles.path import path_function

    mus = ("RF_r", "VAS_r", "HAMS_r", "BFsh_r")
    lines = ["| model | hip (deg) | knee (deg) | " + " | ".join(m[:-2] for m in mus) + " |",
             "|---|---|---|" + "---|" * len(mus)]
    for path in (OUT, OUT_2D_GAIT_KNEE):
        m = load_model(path)
        fun, names, k = path_function(m), [x.name for x in m.muscles], m.coordinate_index("knee_r")
        for hip in hips:
            for knee in knees:
                q = np.array(m.reference_pose, float)
                q[[m.coordinate_index("hip_r"), k, m.coordinate_index("ankle_r")]] = np.radians([hip, knee, 0.0])
                R = np.asarray(fun(q)[1])
                lines.append(f"| {path.name} | {hip:g} | {knee:g} | "
                             + " | ".join(f"{1e3 * R[names.index(x), k]:.1f}" for x in mus) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", type=Path, default=DATA,
                    help="folder of the reference tables (default: the vendored pinped/data/bicycle_rider)")
    ap.add_argument("--knee", choices=KNEES, default=KNEE,
                    help="knee geometry of the muscle paths (default %(default)s)")
    ap.add_argument("--out", type=Path, default=None,
                    help="default: pinped/models/bicycle_rider.urdf, or bicycle_rider_2dgait_knee.urdf with --knee 2D_gait")
    ap.add_argument("--validate", action="store_true",
                    help="also load the written model and print its errors against OpenSim's paths "
                         "(needs tests/data/reference/mtu_length_moment_arm_check.csv)")
    ap.add_argument("--smoothing", action="store_true",
                    help="also print the effect of the smooth via points (smooth minus sharp switch)")
    ap.add_argument("--knee-moment-arms", action="store_true",
                    help="only print the knee moment arms of RF, VAS, HAMS, BFsh in both shipped model files")
    args = ap.parse_args(argv)
    if args.knee_moment_arms:
        print(knee_moment_arms())
        return
    R = Reference(args.reference, knee=args.knee)
    text, notes = urdf(R)
    args.out = args.out or (OUT if args.knee == "gait10dof18musc" else OUT_2D_GAIT_KNEE)
    from pinped.io.atomic import write_text

    write_text(args.out, text)
    M, C, I = R.foot()
    print(f"wrote {args.out}")
    print(f"foot lumped: mass {M:.6g} kg, COM {np.round(C, 7)}, Izz {I[2, 2]:.6g} kg m^2")
    for name, pt, worst in notes:
        print(f"{name} {pt}: polynomial of the knee angle, max residual {1e3 * worst:.3f} mm")
    if args.validate:
        from pinped.model import load_model

        for osim in ("gait10dof18musc", MODEL):
            print(f"against OpenSim's {osim}:")
            print(comparison_table(opensim_comparison(load_model(args.out), REFERENCE, opensim_model=osim)))
    if args.smoothing:
        print(smoothing_effect(args.reference, knee=args.knee))


if __name__ == "__main__":
    main()
