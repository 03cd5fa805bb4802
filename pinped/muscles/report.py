"""The muscle table of ``pinped check model``."""
from __future__ import annotations

import numpy as np


def muscle_table(model, paths) -> str:
    """Name, F_max (N), l_opt, l_slack, path length (m) and moment arms (mm, per coordinate; 0 left
    blank) of every muscle at the model's reference pose; ``paths`` the model's compiled path
    function q -> (lengths, moment arms) (``ModelFunctions.muscle_paths``)."""
    l, R = (np.asarray(x) for x in paths(model.reference_pose))
    l = l.ravel()
    names = model.coordinate_names
    w = max(8, *(len(c) for c in names))
    head = f"  {'name':<10} {'F_max N':>8} {'l_opt m':>8} {'l_slack m':>9} {'length m':>8}  " + \
           " ".join(f"{c:>{w}}" for c in names)
    lines = [f"muscles ({len(model.muscles)}), path length and moment arms (mm) at the reference pose:", head]
    for i, m in enumerate(model.muscles):
        arms = " ".join(f"{1e3 * r:>{w}.1f}" if abs(r) > 1e-12 else " " * w for r in R[i])
        lines.append(f"  {m.name:<10} {m.f_max:>8.0f} {m.l_opt:>8.4f} {m.l_slack:>9.4f} {l[i]:>8.4f}  {arms}")
    return "\n".join(lines)
