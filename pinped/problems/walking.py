"""Predictive walking on ``models/walker_2d.urdf``: OpenSim Moco's example2DWalking ``gaitPrediction``
as far as the problem API carries it today.

Half a gait cycle of ``duration`` s at average speed ``speed`` m/s, 18 muscles and a lumbar torque
(OpenSim's ``lumbarAct``, optimal force 1: the control is the torque, within +-150 N m), foot-ground
contact by the model's four spheres (:mod:`pinped.contact`), minimum effort with exponent 3 divided
by the displacement, and Moco's bounds and symmetry:

* every ``_r`` coordinate value and speed at the end equals the ``_l`` one at the start and vice
  versa, likewise the activations (linear node links, :mod:`pinped.links`);
* pelvis_tilt, pelvis_ty and lumbar (value and speed), the pelvis_tx speed and the lumbar torque
  periodic; the pelvis displacement is ``speed * duration`` (Moco's average-speed goal, an endpoint
  constraint), written as the periodicity offset of pelvis_tx.

What differs from Moco: the final time is FIXED (``duration``; Moco's is free in [0.4, 0.6] s and
the time step is a variable, which the transcription does not have yet), so the effort divided
by the displacement is the effort times the constant 1 / (speed * duration); trapezoidal collocation
instead of Hermite-Simpson.
"""
from __future__ import annotations

import numpy as np

from .. import goals
from ..links import link
from ..model import load_model
from ..problem import Problem
from . import model_path

#: Moco's bounds (deg, or m for the pelvis translations), gaitPrediction in example2DWalking.cpp
BOUNDS = {"pelvis_tilt": (-20.0, -10.0), "pelvis_tx": (0.0, 1.0), "pelvis_ty": (0.75, 1.25),
          "hip_l": (-10.0, 60.0), "hip_r": (-10.0, 60.0), "knee_l": (-50.0, 0.0), "knee_r": (-50.0, 0.0),
          "ankle_l": (-15.0, 25.0), "ankle_r": (-15.0, 25.0), "lumbar": (0.0, 20.0)}
LUMBAR_TORQUE = 150.0  # N m, lumbarAct control bound (optimal force 1)
EFFORT_WEIGHT = 10.0
EFFORT_EXPONENT = 3


def mirror(name: str) -> str | None:
    """The other side's name of a coordinate or muscle ending in _r / _l (None otherwise)."""
    if name.endswith("_r"):
        return name[:-2] + "_l"
    if name.endswith("_l"):
        return name[:-2] + "_r"
    return None


def symmetry_links(problem):
    """x_r(end) = x_l(start) and x_l(end) = x_r(start) for every sided coordinate value and speed and
    every muscle activation (node links)."""
    model, N = problem.model, problem.nodes
    names = [f"{k}:{c}" for k in ("q", "v") for c in model.coordinate_names if mirror(c)]
    names += [f"a:{m}" for m in problem.muscle_names if mirror(m)]
    for name in names:
        kind, base = name.split(":")
        link(problem, [(N - 1, name, 1.0), (0, f"{kind}:{mirror(base)}", -1.0)])


def build(nodes=21, duration=0.5, speed=1.2, model=None, quadrature=None, free_time=False) -> Problem:
    """The half-gait-cycle prediction on ``nodes`` nodes over ``duration`` s at ``speed`` m/s. With
    ``free_time`` the problem leaves out what :func:`solve_free` adds (the average-speed row and the
    division by the displacement), ``duration`` is then the start value of the final time."""
    model = model or load_model(model_path("walker_2d.urdf"))
    p = Problem(model, duration=duration, nodes=nodes, name="walking", quadrature=quadrature or "trapezoid")
    p.use_muscles()
    p.add_torque("lumbar", -LUMBAR_TORQUE, LUMBAR_TORQUE, name="lumbarAct")
    displacement = speed * duration
    effort = goals.Effort(name="effort", exponent=EFFORT_EXPONENT)
    p.add_goal(effort, EFFORT_WEIGHT if free_time else EFFORT_WEIGHT / displacement)
    for c, (lo, hi) in BOUNDS.items():
        scale = 1.0 if c in ("pelvis_tx", "pelvis_ty") else np.pi / 180
        p.bound(f"q:{c}", lo * scale, hi * scale)
    p.periodic([f"{k}:{c}" for c in ("pelvis_tilt", "pelvis_ty", "lumbar") for k in ("q", "v")]
               + ["v:pelvis_tx", "u:lumbarAct"])
    if not free_time:  # the average speed: the pelvis moves speed * duration
        p.periodic(["q:pelvis_tx"], offsets={"q:pelvis_tx": displacement})
    symmetry_links(p)
    if free_time:
        p.__dict__["free_time"] = {"bounds": FINAL_TIME, "speed": float(speed)}  # what solve_free() reads
    return p


#: Moco's final-time bounds (s)
FINAL_TIME = (0.4, 0.6)


def solve_free(problem, initial_guess=None, options=None, callback=None, should_stop=None, nlp=None):
    """Solve a ``build(..., free_time=True)`` problem with the final time free in :data:`FINAL_TIME`,
    the average speed of ``build`` as an endpoint row and the effort divided by the displacement
    (:func:`pinped.free_time.solve_free_time`, IPOPT)."""
    from ..errors import ProblemError
    from ..free_time import solve_free_time

    spec = problem.__dict__.get("free_time")
    if spec is None:
        raise ProblemError(f"problem '{problem.name}' was not built with free_time=True")
    return solve_free_time(problem, *spec["bounds"], average_speed=("pelvis_tx", spec["speed"]),
                           divide_by_displacement=True, initial_guess=initial_guess, options=options,
                           callback=callback, should_stop=should_stop, nlp=nlp)


def guess(problem, speed=1.2, hip=(25.0, 20.0), knee=-15.0, tilt=-15.0, lumbar=10.0, indentation=0.003):
    """A walking-like initial guess built from nothing (no tracking solution): the pelvis moves at
    ``speed`` m/s with tilt ``tilt`` deg, each hip swings as
    ``hip[0] -+ hip[1] cos(pi t / T)`` deg (right -, left +: the symmetry holds), knees at ``knee``
    deg, ankles 0, lumbar ``lumbar`` deg; at every node the pelvis height puts the lowest contact
    sphere ``indentation`` m into the floor. Velocities by finite differences (0 at both ends, where
    the cosines are even), accelerations by finite differences of them,
    activations and excitations 0.05, the lumbar torque from inverse dynamics."""
    import pinocchio as pin

    from ..guess import kinematic_guess

    model, N = problem.model, problem.nodes
    T = problem.duration
    t = problem.times
    ix = model.coordinate_index
    d = np.radians
    Q = np.tile(model.reference_pose, (N, 1))
    swing = d(hip[1]) * np.cos(np.pi * t / T)
    Q[:, ix("hip_r")] = d(hip[0]) - swing
    Q[:, ix("hip_l")] = d(hip[0]) + swing
    Q[:, ix("knee_r")] = Q[:, ix("knee_l")] = d(knee)
    Q[:, ix("pelvis_tilt")] = d(tilt)
    Q[:, ix("lumbar")] = d(lumbar)
    travel = speed * T
    Q[:, ix("pelvis_tx")] = 0.5 * (1.0 - travel) + travel * t / T
    data = model.pin.createData()
    for k in range(N):
        Q[k, ix("pelvis_ty")] = 0.0
        pin.framesForwardKinematics(model.pin, data, Q[k])
        low = min(float(np.asarray(c.normal) @ (data.oMf[model.frame_id(c.link)].act(np.asarray(c.xyz))
                                                 - np.asarray(c.point))) - c.radius for c in model.contacts)
        Q[k, ix("pelvis_ty")] = -low - indentation
    # every coordinate but pelvis_tx is even in time about both ends (cosines): zero speed there,
    # so the guess meets the periodicity and symmetry of the speeds exactly
    V = np.gradient(Q, t, axis=0)
    V[[0, -1]] = 0.0
    V[:, ix("pelvis_tx")] = speed
    ind = model.independent
    return kinematic_guess(problem, Q[:, ind], V[:, ind])


def ground_reactions(problem, sol):
    """(N, 2, 2) ground reaction forces on the right and left foot (N; [node, foot, (x, y)]): the sum
    of each foot's sphere forces (pinped.contact) at the solution's nodes."""
    from ..model.contact import contact_function

    model = problem.model
    fun = contact_function(model)
    feet = [[k for k, c in enumerate(model.contacts) if c.link == f"foot_{s}"] for s in "rl"]
    out = np.zeros((len(sol.time), 2, 2))
    for k in range(len(sol.time)):
        F = np.asarray(fun(sol.q[k], sol.v[k])[0])
        for j, idx in enumerate(feet):
            out[k, j] = F[:2, idx].sum(axis=1)
    return out


def summarize(problem, sol) -> dict:
    """Walking figures of a solution: average speed (m/s), step length (m: the pelvis displacement
    over the half cycle), final time, peak vertical ground reaction per foot (N and body weights),
    stance share per foot (nodes with more than 20 N vertical), peak activation per muscle."""
    model = problem.model
    ix = model.coordinate_index("pelvis_tx")
    T = float(sol.time[-1])
    step = float(sol.q[-1, ix] - sol.q[0, ix])
    grf = ground_reactions(problem, sol)
    weight = sum(model.pin.inertias[i].mass for i in range(model.pin.njoints)) * float(np.linalg.norm(model.pin.gravity.linear))
    out = {"final_time_s": T, "average_speed_m_s": step / T, "step_length_m": step,
           "body_weight_N": weight}
    for j, side in enumerate("rl"):
        fy = grf[:, j, 1]
        out[f"peak_vertical_grf_{side}_N"] = float(fy.max())
        out[f"peak_vertical_grf_{side}_body_weights"] = float(fy.max() / weight)
        out[f"stance_share_{side}"] = float(np.mean(fy > 20.0))
    if sol.activation.size:
        out["peak_activation"] = {m: float(sol.activation[:, i].max()) for i, m in enumerate(sol.muscle_names)}
    return out


def solve(problem, solver="newton", initial_guess=None, options=None, callback=None, should_stop=None, nlp=None):
    """:func:`pinped.api.solve`, or for a ``build(..., free_time=True)`` problem :func:`solve_free`
    (IPOPT only): what ``pinped solve walking [--free-time]`` runs."""
    if "free_time" not in problem.__dict__:
        from ..api import solve as api_solve

        return api_solve(problem, solver=solver, initial_guess=initial_guess, options=options, callback=callback,
                         should_stop=should_stop, nlp=nlp)
    from ..errors import SolverError

    if solver != "ipopt":
        raise SolverError("walking with a free final time: only IPOPT solves it so far (--solver ipopt)")
    return solve_free(problem, initial_guess=initial_guess, options=options, callback=callback,
                      should_stop=should_stop, nlp=nlp)

