"""Human-readable description of a model (``pinped check model``)."""
from __future__ import annotations

import numpy as np
import pinocchio as pin


def model_report(model) -> str:
    pm = model.pin
    lines = [f"model {pm.name} ({model.where})"]
    bodies = [f for f in pm.frames if f.type == pin.FrameType.BODY and f.parentJoint > 0]
    lines.append(f"bodies ({len(bodies)}):")
    for f in bodies:
        i = f.parentJoint
        mass = model.link_masses.get(f.name, pm.inertias[i].mass)
        fixed = pm.frames[f.parentFrame].type == pin.FrameType.FIXED_JOINT
        how = f"fixed to joint {pm.names[i]}" if fixed else f"on joint {pm.names[i]} (parent {pm.names[pm.parents[i]]})"
        lines.append(f"  {f.name:<16} mass {mass:8.4f} kg  {how}")
    lines.append(f"coordinates ({pm.nq}):")
    for i, name in enumerate(model.coordinate_names):
        tag = "independent" if i in model.independent else "dependent"
        lo, hi = pm.lowerPositionLimit[i], pm.upperPositionLimit[i]
        rng = f"[{lo:.4g}, {hi:.4g}]" if max(abs(lo), abs(hi)) < 1e9 else "unlimited"
        lines.append(f"  {name:<16} {tag:<12} range {rng:<22} reference {model.reference_pose[i]: .4f}")
    lines.append(f"loop closures ({len(model.loops)}), {len(model.plane_axes)} equations each:")
    for lp in model.loops:
        lines.append(f"  {lp.name:<16} {lp.link} {lp.xyz} == {lp.to_link} {lp.to_xyz}")
    g = pm.gravity.linear
    lines.append(f"gravity {np.array2string(g, precision=3)} m/s^2")
    lines.append(f"degrees of freedom: {model.dof} ({pm.nq} coordinates - {model.n_closure} closure equations)")
    if model.notes:
        lines.append(f"notes ({len(model.notes)}):")
        lines += [f"  {n}" for n in model.notes]
    if model.contacts:
        lines.append(contact_table(model))
    if model.muscles:
        from ..muscles.report import muscle_table
        from .functions import ModelFunctions

        lines.append(muscle_table(model, ModelFunctions(model).muscle_paths))
    return "\n".join(lines)


def contact_table(model) -> str:
    """Name, link, radius (m), indentation (mm) and force on the link (N, world frame) of every
    contact sphere at the reference pose at rest."""
    from .contact import contact_function

    F = np.asarray(contact_function(model)(model.reference_pose, np.zeros(model.nq))[0]) + 0.0  # no -0
    lines = [f"contact spheres ({len(model.contacts)}), at the reference pose at rest:",
             f"  {'name':<12} {'link':<12} {'radius m':>8} {'indent mm':>9}  force N (world x y z)"]
    for k, s in enumerate(model.contacts):
        lines.append(f"  {s.name:<12} {s.link:<12} {s.radius:>8.4f} {_indentation(model, s):>9.3f}  "
                     f"{np.array2string(F[:, k], precision=1, suppress_small=True)}")
    return "\n".join(lines)


def _indentation(model, s) -> float:
    """Indentation (mm) of sphere ``s`` into its half-space at the reference pose."""
    data = model.pin.createData()
    pin.framesForwardKinematics(model.pin, data, model.reference_pose)
    c = data.oMf[model.frame_id(s.link)].act(np.asarray(s.xyz, float))
    return 1e3 * (s.radius - float(np.asarray(s.normal) @ (c - np.asarray(s.point))))
