"""Initial guesses: kinematically consistent trajectories from the independent coordinates."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import ProblemError
from .model.kinematics import solve_closure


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
    fun = problem.functions.closure_rates if model.loops else None
    closure = problem.functions.closure if model.loops else None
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
            q, res = solve_closure(model, q, closure=closure)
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
    f = problem.functions.muscle_torques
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


def _closure_residual(fun, q, v, a) -> float:
    """max |.| of the position, velocity and acceleration closures (m, m/s, m/s^2) at one node."""
    phi, _, vel, acc = (np.asarray(r).ravel() for r in fun(q, v, a))
    return float(np.max(np.abs(np.concatenate([phi, vel, acc]))))


#: closure residual (m, m/s, m/s^2) above which a node of an initial guess is repaired
CLOSURE_TOL = 1e-8


def repair_closures(problem, x0, move_independent=False):
    """Project an initial guess onto the loop closures, node by node.

    At every node where the closures at position, velocity or acceleration level are violated by
    more than CLOSURE_TOL, the dependent coordinates are solved from the independent ones (starting
    from the node's own values, so its assembly branch is kept; failing that from the previous
    node's repaired values, then from the reference pose; with ``move_independent=True``, when the
    independent coordinates are out of the workspace, every coordinate moves, by minimum-norm
    Gauss-Newton steps from the node's values), and the dependent rates from the velocity and
    acceleration closures. Other nodes and variables are left bitwise untouched.
    Returns (x0_repaired, max_residual_before): the largest closure residual of the given guess
    over all nodes and the three levels. Raises ProblemError if x0 is not finite or the closures
    cannot be satisfied at some node.
    """
    model, lay, N = problem.model, problem.layout, problem.nodes
    W = np.array(x0, float).reshape(N, lay.size)
    bad = np.argwhere(~np.isfinite(W))
    if len(bad):
        k, j = bad[0]
        raise ProblemError(f"initial guess: {len(bad)} values are not finite (the first: '{lay.names[j]}' at node {k})")
    if not model.loops:
        return W.ravel(), 0.0
    fun, closure = problem.functions.closure_rates, problem.functions.closure
    ind = model.independent
    dep = [i for i in range(model.nq) if i not in ind]
    worst = 0.0
    for k in range(N):
        q, v, a = W[k, lay.q].copy(), W[k, lay.v].copy(), W[k, lay.qdd].copy()
        res = _closure_residual(fun, q, v, a)
        worst = max(worst, res)
        if res <= CLOSURE_TOL:
            continue
        for start in (q, W[k - 1, lay.q] if k else None, model.reference_pose):  # own values first
            if start is not None:
                trial = np.array(start, float)
                trial[ind] = q[ind]
                q_new, res_q = solve_closure(model, trial, closure=closure)
                if res_q <= CLOSURE_TOL:
                    break
        if res_q > CLOSURE_TOL and move_independent:  # out of the workspace: move every coordinate
            q_new, res_q = solve_closure(model, q, fixed=(), closure=closure)
        q = q_new
        if res_q > CLOSURE_TOL:
            raise ProblemError(f"initial guess: the loop closures cannot be satisfied at node {k} (t = "
                               f"{problem.times[k]:.4g} s; residual {res_q:.2e} m after projection); give a "
                               "guess whose independent coordinates stay in the workspace, or project it with "
                               "pinped.guess.repair_closures(problem, x0, move_independent=True)")
        _, J, vel, _ = fun(q, v, a)
        Jd = np.asarray(J)[:, dep]
        v[dep] += np.linalg.lstsq(Jd, -np.asarray(vel).ravel(), rcond=None)[0]
        _, _, _, acc = fun(q, v, a)
        a[dep] += np.linalg.lstsq(Jd, -np.asarray(acc).ravel(), rcond=None)[0]
        after = _closure_residual(fun, q, v, a)
        if after > CLOSURE_TOL:
            raise ProblemError(f"initial guess: the velocity or acceleration closures cannot be satisfied at "
                               f"node {k} (t = {problem.times[k]:.4g} s; residual {after:.2e}): the "
                               "configuration is singular there")
        W[k, lay.q], W[k, lay.v], W[k, lay.qdd] = q, v, a
    return W.ravel(), worst
