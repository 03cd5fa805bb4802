"""Solution: trajectories, multipliers, status and solver history; save / load.

A failed solve is explicit: ``converged`` is False and ``status`` names the cause and the iteration;
the files say so too (summary.json ``converged``/``status``), never claiming success.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .io import atomic

log = logging.getLogger(__name__)


def _json_number(v):
    """JSON has no NaN or infinity: write null."""
    v = float(v)
    return v if np.isfinite(v) else None


@dataclass
class Solution:
    """Result of a solve. Arrays are node-major: ``q[k]`` is the configuration at ``time[k]``.

    Shapes: time (N,), q/v/qdd (N, n) rad, rad/s, rad/s^2; controls (N, n_u); activation and
    excitation (N, n_muscles) (empty without muscles); x the raw decision vector (N*nw,),
    lam (m,) equality multipliers, lam_bounds (p,) bound multipliers (<= 0 when active).
    """

    problem: str
    solver: str
    converged: bool
    status: str
    nodes: int
    iterations: int
    objective: float
    max_constraint_violation: float
    wall_time_s: float
    unknowns: int
    primal_unknowns: int
    residual_history: list
    time: np.ndarray
    q: np.ndarray
    v: np.ndarray
    qdd: np.ndarray
    controls: np.ndarray
    coordinate_names: list
    control_names: list
    x: np.ndarray
    lam: np.ndarray
    lam_bounds: np.ndarray
    activation: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    excitation: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    muscle_names: list = field(default_factory=list)
    goal_values: dict = field(default_factory=dict)
    history: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    model_path: str = ""

    def summary(self) -> dict:
        """The summary.json content: the fields above, then the ``extra`` entries. An ``extra``
        entry never replaces a field (``converged``, ``status``, ...): it is left out, with a
        warning on the ``pinped.solution`` logger."""
        s = dict(problem=self.problem, solver=self.solver, converged=bool(self.converged),
                 status=self.status, nodes=int(self.nodes), iterations=int(self.iterations),
                 residual_history=[float(r) for r in self.residual_history],
                 unknowns=int(self.unknowns), primal_unknowns=int(self.primal_unknowns),
                 objective=_json_number(self.objective),
                 max_constraint_violation=_json_number(self.max_constraint_violation),
                 wall_time_s=float(self.wall_time_s), goal_values=self.goal_values,
                 model=self.model_path, history=self.history)
        clash = sorted(k for k in self.extra if k in s)
        if clash:
            log.warning("%s: Solution.extra entries %s left out of the summary: they would replace its own fields",
                        self.problem, ", ".join(clash))
        s.update({k: v for k, v in self.extra.items() if k not in s})
        return s

    def _crank(self):
        if "crank" in self.coordinate_names:
            return {"crank_angle": self.q[:, self.coordinate_names.index("crank")]}
        return {}

    def save(self, out_dir):
        """Write solution.npz, the OpenSim/CSV exports and, last, summary.json, each atomically.
        A summary.json left by an earlier run is removed first, so the folder never pairs one run's
        summary (and its claim of convergence) with another run's arrays, even if writing stops
        half-way; a folder without summary.json is an incomplete result."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").unlink(missing_ok=True)
        atomic.write_npz(out / "solution.npz", time=self.time, q=self.q, v=self.v, qdd=self.qdd,
                         controls=self.controls, activation=self.activation, excitation=self.excitation,
                         coordinate_names=np.array(self.coordinate_names), control_names=np.array(self.control_names),
                         muscle_names=np.array(self.muscle_names), x=self.x, lam=self.lam,
                         lam_bounds=self.lam_bounds, **self._crank())
        try:
            from .io.export import write_exports
        except ImportError:  # exports are optional extras of the io package
            write_exports = None
        if write_exports is not None:
            write_exports(self, out)
        atomic.write_json(out / "summary.json", self.summary())
        return out

    @classmethod
    def load(cls, out_dir) -> "Solution":
        """The Solution saved in ``out_dir``; InputError naming the folder and the problem if it is
        missing, damaged or foreign (:func:`pinped.io.result_folder.read_result`)."""
        from .io.result_folder import read_result

        s, z = read_result(out_dir)
        known = {f for f in cls.__dataclass_fields__}
        extra = {k: v for k, v in s.items() if k not in known and k not in ("model",)}
        model = s.get("model", "")
        return cls(problem=s["problem"], solver=s["solver"], converged=s["converged"], status=s["status"],
                   nodes=s["nodes"], iterations=s["iterations"],
                   objective=float("nan") if s["objective"] is None else float(s["objective"]),
                   max_constraint_violation=float("inf") if s["max_constraint_violation"] is None
                   else float(s["max_constraint_violation"]), wall_time_s=float(s["wall_time_s"]),
                   unknowns=s["unknowns"], primal_unknowns=s["primal_unknowns"],
                   residual_history=s["residual_history"], time=z["time"], q=z["q"], v=z["v"], qdd=z["qdd"],
                   controls=z["controls"], coordinate_names=[str(c) for c in z["coordinate_names"]],
                   control_names=[str(c) for c in z["control_names"]], x=z["x"], lam=z["lam"],
                   lam_bounds=z["lam_bounds"], activation=z["activation"], excitation=z["excitation"],
                   muscle_names=[str(c) for c in z["muscle_names"]],
                   goal_values=s.get("goal_values") if isinstance(s.get("goal_values"), dict) else {},
                   history=s.get("history") if isinstance(s.get("history"), list) else [], extra=extra,
                   model_path=model if isinstance(model, str) else "")
