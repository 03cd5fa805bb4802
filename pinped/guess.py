"""Initial guesses: kinematically consistent trajectories from the independent coordinates."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import ProblemError
from .model.kinematics import closure_rates_function, solve_closure


def kinematic_guess(problem, q_ind, v_ind=None, qdd_ind=None, x=None):
    """Node-major x0 from independent-coordinate trajectories ``q_ind`` (N, n_ind).

    Dependent coordinates follow from the loop closures (solved node by node from the previous
    node, so the assembly branch of the reference pose is kept), their rates from the velocity and
    acceleration closures; velocities/accelerations of the independent coordinates default to
    finite differences of ``q_ind``. Torques and closure forces are the least-squares solution of
    the multibody equations (inverse dynamics); activations and excitations start at 0.05.
    Raises ProblemError if the closures cannot be satisfied at some node.
    """
    model, lay, N = problem.model, problem.layout, problem.nodes
    t = problem.times
    ind = model.independent
    dep = [i for i in range(model.nq) if i not in ind]
    q_ind = np.asarray(q_ind, float).reshape(N, len(ind))
    v_ind = np.gradient(q_ind, t, axis=0) if v_ind is None else np.asarray(v_ind, float).reshape(N, len(ind))
    qdd_ind = np.gradient(v_ind, t, axis=0) if qdd_ind is None else np.asarray(qdd_ind, float).reshape(N, len(ind))
    W = np.zeros((N, lay.size)) if x is None else np.array(x, float).reshape(N, lay.size)
    fun = closure_rates_function(model) if model.loops else None
    B = np.zeros((model.nq, lay.nt))
    for j, tq in enumerate(problem.torques):
        B[model.coordinate_index(tq.coordinate), j] = 1.0
    data = model.pin.createData()
    q = model.reference_pose.copy()
    for k in range(N):
        q[ind] = q_ind[k]
        v = np.zeros(model.nq)
        a = np.zeros(model.nq)
        v[ind], a[ind] = v_ind[k], qdd_ind[k]
        Jt = np.zeros((model.nq, 0))
        if fun is not None:
            q, res = solve_closure(model, q)
            if res > 1e-8:
                raise ProblemError(f"{model.where}: loop closures cannot be satisfied at node {k} "
                                   f"(t = {t[k]:.4g} s, residual {res:.2e} m); the requested motion leaves the workspace")
            _, J, vel, _ = fun(q, v, a)
            J = np.asarray(J)
            v[dep] = np.linalg.solve(J[:, dep], -np.asarray(vel).ravel())
            _, _, _, acc = fun(q, v, a)
            a[dep] = np.linalg.solve(J[:, dep], -np.asarray(acc).ravel())
            Jt = J.T
        tau = pin.rnea(model.pin, data, q, v, a)
        if problem.muscles:
            tau = tau - _muscle_torque_guess(problem, q, v, 0.05)
        A = np.hstack([B, Jt])
        if A.shape[1]:
            sol = np.linalg.lstsq(A, tau, rcond=None)[0]
            W[k, lay.u_torque] = sol[: lay.nt]
            W[k, lay.f] = sol[lay.nt:]
        W[k, lay.q], W[k, lay.v], W[k, lay.qdd] = q, v, a
        W[k, lay.a] = 0.05
        W[k, lay.u_muscle] = 0.05
    return W.ravel()


def _muscle_torque_guess(problem, q, v, activation):
    from .muscles.dynamics import muscle_torque_function

    f = muscle_torque_function(problem.model)
    return np.asarray(f(q, v, np.full(len(problem.model.muscles), activation))).ravel()


def straight_line_guess(problem):
    """Independent coordinates interpolated linearly between their initial and final values
    (reference pose where a condition is missing); the rest as in :func:`kinematic_guess`."""
    model = problem.model
    ind = model.independent
    q_ind = np.empty((problem.nodes, len(ind)))
    s = np.linspace(0.0, 1.0, problem.nodes)
    for j, i in enumerate(ind):
        name = f"q:{model.coordinate_names[i]}"
        q0 = problem.initial_values.get(name, model.reference_pose[i])
        q1 = problem.final_values.get(name, q0 + problem.periodic_offsets.get(name, 0.0))
        q_ind[:, j] = q0 + (q1 - q0) * s
    return kinematic_guess(problem, q_ind)
