"""A Solution as OpenSim storage files and CSV: ``states.sto``, ``controls.sto``, ``states.csv``,
``controls.csv`` (see docs/results.md).

Columns are named by model path as OpenSim Moco names them: ``/jointset/<joint>/<coordinate>/value``
(rad or m), ``.../speed`` (rad/s or m/s), ``/forceset/<muscle>/activation`` (states);
``.../accel`` (rad/s^2; Moco's implicit-dynamics "derivatives"); ``/forceset/<actuator>`` (controls:
joint torques in N m, muscle excitations in [0, 1]). In pinped every joint has one coordinate named
like the joint, so the joint name appears twice.
"""
from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np

from . import atomic
from .sto import StoTable, write_sto

_WORDS = {"<=": " at most ", ">=": " at least ", "=": " is "}


def header_text(text: str) -> str:
    """One-line text without '=' for a .sto header value ('a = b <= c' -> 'a is b at most c')."""
    text = re.sub(r"<=|>=|=", lambda m: _WORDS[m.group(0)], str(text))
    return " ".join(text.split())


def coordinate_path(coordinate: str, leaf: str) -> str:
    return f"/jointset/{coordinate}/{coordinate}/{leaf}"


def _metadata(solution, n_states, n_controls, n_derivatives) -> dict:
    return {"inDegrees": "no", "num_states": n_states, "num_controls": n_controls,
            "num_multipliers": 0, "num_derivatives": n_derivatives, "num_parameters": 0,
            "num_slacks": 0, "num_iterations": int(solution.iterations),
            "objective": repr(float(solution.objective)), "solver_duration": repr(float(solution.wall_time_s)),
            "status": header_text(solution.status), "success": "true" if solution.converged else "false",
            "problem": header_text(solution.problem), "solver": header_text(solution.solver)}


def states_table(solution) -> StoTable:
    """Coordinate values and speeds, muscle activations (states) and accelerations (derivatives)."""
    c = solution.coordinate_names
    labels = ([coordinate_path(x, "value") for x in c] + [coordinate_path(x, "speed") for x in c]
              + [f"/forceset/{m}/activation" for m in solution.muscle_names])
    derivs = [coordinate_path(x, "accel") for x in c]
    N = len(solution.time)
    act = np.asarray(solution.activation, float).reshape(N, len(solution.muscle_names))
    data = np.hstack([solution.q, solution.v, act, solution.qdd])
    return StoTable(solution.time, data, labels + derivs, _metadata(solution, len(labels), 0, len(derivs)))


def controls_table(solution) -> StoTable:
    """Actuator controls: joint torques (N m) and muscle excitations."""
    labels = [f"/forceset/{u}" for u in solution.control_names]
    N = len(solution.time)
    data = np.asarray(solution.controls, float).reshape(N, len(labels))
    return StoTable(solution.time, data, labels, _metadata(solution, 0, len(labels), 0))


def format_csv(table: StoTable) -> str:
    """Comma-separated ``time,<labels>`` then one row per node, full precision (repr)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["time", *table.labels])
    for t, row in zip(table.time, np.asarray(table.data, float)):
        w.writerow([repr(float(t)), *(repr(float(x)) for x in row)])
    return buf.getvalue()


def write_exports(solution, out_dir):
    """Write states.sto, controls.sto, states.csv and controls.csv into ``out_dir`` (atomically)."""
    out = Path(out_dir)
    for name, table in (("states", states_table(solution)), ("controls", controls_table(solution))):
        write_sto(out / f"{name}.sto", table)
        atomic.write_text(out / f"{name}.csv", format_csv(table))
