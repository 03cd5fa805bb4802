"""Physical check of a solved result: re-integration of the equations of motion under the optimal
controls, interval by interval (the check) and from the start over the whole window (a sensitivity
figure).

Local check (:func:`local_errors`): each interval [t_k, t_k+1] is integrated from the collocated
state at node k (q, v, activations) and the result compared with the collocated state at node
k + 1. The deviations are the local errors of the trapezoidal collocation, the only errors a
converged solution may have; PASS when the largest is within ``TOL_Q`` (rad, every coordinate) and
``TOL_A`` (activation). Open-loop simulation (:func:`forward_simulation`): one integration over the
whole window from the initial state. An unstable or sensitive motion (a pedaling leg is one) drifts
far from the collocated trajectory under open-loop controls even when every interval is accurate,
so its deviation measures sensitivity, not correctness.

The equations of motion are integrated from the solved initial state (q, v, activations at t = 0)
with scipy's ``solve_ivp`` (LSODA, rtol 1e-9, atol 1e-10) under the solved controls, interpolated
linearly between the nodes as the trapezoidal collocation does. Dynamics, in the full coordinates
with the loop closures as constraints (index-1 form, Baumgarte stabilization of the position and
velocity drift with rate ``BAUMGARTE`` 1/s)::

    [ M(q)   -Jphi^T ] [ qdd ]   [ B u + tau_muscles(q, v, a) + g_loads(q, v, t) - h(q, v) ]
    [ Jphi     0     ] [  f  ] = [ -dJphi v - 2 b Jphi v - b^2 phi(q)                        ]
    adot = g(u, a)  (the activation dynamics of the model's muscles)

with M and h from Pinocchio (``crba``, ``nonLinearEffects``), the closures, muscle torques,
activation dynamics and loads from the same CasADi expressions the transcription uses. The
deviation from the collocated trajectory at the node times is the error measure:
``forward_simulation_error`` = max over nodes and coordinates of |q_sim - q_col| (rad). It measures
the discretization (trapezoidal rule on stiff activation dynamics, open-loop drift), not the solver:
``node_rate_residual`` checks that the simulated equations give the collocated rates at the nodes.
"""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from .errors import InputError
from .io import atomic

#: Baumgarte stabilization rate of the loop closures (1/s)
BAUMGARTE = 20.0
RTOL, ATOL = 1e-9, 1e-10
#: tolerances of the local check: largest local error over intervals and coordinates (rad), and
#: over intervals and muscles (activation, 0-1). 1e-3 rad = 0.057 deg per interval, 0.01 = 1 % of
#: full activation per interval.
TOL_Q, TOL_A = 1e-3, 1e-2


class _Dynamics:
    """Right-hand side of the forward dynamics of a problem's model under given node controls."""

    def __init__(self, problem, time, controls):
        from .muscles.dynamics import activation_rate

        model, lay = problem.model, problem.layout
        self.model, self.lay, self.n, self.nm = model, lay, model.nq, lay.nm
        self.time = np.asarray(time, float)
        self.U = np.asarray(controls, float)  # (N, n_u): torques then excitations, as the layout
        self.B = np.zeros((model.nq, lay.nt))
        for j, tq in enumerate(problem.torques):
            self.B[model.coordinate_index(tq.coordinate), j] = 1.0
        self.data = model.pin.createData()
        self.rates = problem.functions.closure_rates if model.loops else None
        self.muscles = bool(self.nm)
        if self.muscles:
            self.tau_m = problem.functions.muscle_torques
            u, a = ca.SX.sym("u", self.nm), ca.SX.sym("a", self.nm)
            self.adot = ca.Function("adot", [u, a], [activation_rate(model, u, a)])
        self.loads = problem.load_function()
        w = ca.SX.sym("w", lay.size)
        if ca.depends_on(self.loads(w, 0.0), w[lay.qdd]):
            raise InputError(f"problem '{problem.name}': a load depends on qdd; the forward simulation "
                             "supports loads of q, v and t only")
        self.w = np.zeros(lay.size)  # node vector handed to the load function

    def controls(self, t):
        return np.array([np.interp(t, self.time, self.U[:, j]) for j in range(self.U.shape[1])])

    def __call__(self, t, y):
        n, nm, lay = self.n, self.nm, self.lay
        q, v, a = y[:n], y[n:2 * n], y[2 * n:]
        u = self.controls(t)
        M = pin.crba(self.model.pin, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        rhs = self.B @ u[: lay.nt] - pin.nonLinearEffects(self.model.pin, self.data, q, v)
        self.w[lay.q], self.w[lay.v] = q, v
        rhs += np.asarray(self.loads(self.w, t)).ravel()
        if self.muscles:
            rhs += np.asarray(self.tau_m(q, v, a)).ravel()
        if self.rates is not None:
            phi, J, Jv, dJv = (np.asarray(z) for z in self.rates(q, v, np.zeros(n)))
            b = BAUMGARTE
            gamma = -dJv.ravel() - 2 * b * Jv.ravel() - b * b * phi.ravel()
            k = J.shape[0]
            K = np.block([[M, -J.T], [J, np.zeros((k, k))]])
            qdd = np.linalg.solve(K, np.concatenate([rhs, gamma]))[:n]
        else:
            qdd = np.linalg.solve(M, rhs)
        adot = np.asarray(self.adot(u[lay.nt:], a)).ravel() if self.muscles else np.zeros(0)
        return np.concatenate([v, qdd, adot])


def _controls_and_activations(problem, solution):
    t = np.asarray(solution.time, float)
    lay = problem.layout
    controls = np.asarray(solution.controls, float).reshape(len(t), -1)
    if controls.shape[1] != lay.nt + lay.nm:
        raise InputError(f"result has {controls.shape[1]} controls; problem '{problem.name}' has {lay.nt + lay.nm}")
    act = np.asarray(solution.activation, float).reshape(len(t), -1) if lay.nm else np.zeros((len(t), 0))
    return t, controls, act


def local_errors(problem, solution, tol_q=TOL_Q, tol_a=TOL_A, progress=None) -> dict:
    """Re-integrate every interval of ``solution`` from its collocated state at the interval's
    first node under the solved controls (linear between the nodes) and compare with the
    collocated state at its last node. ``progress(k)`` is called after each interval. Returns the
    max and median local errors of q (rad), v (rad/s) and activations, where the largest occur,
    the tolerances and ``passed`` (max q error <= tol_q and max activation error <= tol_a)."""
    t, controls, act = _controls_and_activations(problem, solution)
    rhs = _Dynamics(problem, t, controls)
    n = problem.model.nq
    q, v = np.asarray(solution.q, float), np.asarray(solution.v, float)
    eq, ev, ea = (np.zeros((len(t) - 1, w)) for w in (n, n, act.shape[1]))
    for k in range(len(t) - 1):
        y0 = np.concatenate([q[k], v[k], act[k]])
        sim = solve_ivp(rhs, (t[k], t[k + 1]), y0, method="LSODA", rtol=RTOL, atol=ATOL)
        if not sim.success:
            raise InputError(f"local re-integration of interval {k} failed at t = {sim.t[-1]:.4g} s: {sim.message}")
        y = sim.y[:, -1]
        eq[k], ev[k] = np.abs(y[:n] - q[k + 1]), np.abs(y[n:2 * n] - v[k + 1])
        ea[k] = np.abs(y[2 * n:] - act[k + 1])
        if progress is not None:
            progress(k)
    names, mus = list(problem.model.coordinate_names), list(problem.muscle_names)

    def worst(E, labels):
        if not E.size:
            return None
        k, j = np.unravel_index(np.argmax(E), E.shape)
        return dict(interval=int(k), t_s=float(t[k]), variable=labels[j], error=float(E[k, j]))

    qmax = float(eq.max())
    amax = float(ea.max()) if ea.size else 0.0
    return dict(
        q_max_rad=qmax, q_median_rad=float(np.median(eq.max(axis=1))),
        v_max_rad_s=float(ev.max()), v_median_rad_s=float(np.median(ev.max(axis=1))),
        activation_max=amax, activation_median=float(np.median(ea.max(axis=1))) if ea.size else 0.0,
        worst_q=worst(eq, names), worst_activation=worst(ea, mus),
        intervals_over_tolerance=int(np.sum((eq.max(axis=1) > tol_q)
                                            | ((ea.max(axis=1) if ea.size else 0.0) > tol_a))),
        intervals=len(t) - 1, tol_q_rad=tol_q, tol_activation=tol_a,
        passed=bool(qmax <= tol_q and amax <= tol_a),
        error_by_interval_rad=eq.max(axis=1).tolist(),
        integrator=f"scipy solve_ivp LSODA rtol {RTOL:g} atol {ATOL:g} per interval, Baumgarte {BAUMGARTE:g}/s")


def forward_simulation(problem, solution, progress=None) -> dict:
    """Integrate ``problem``'s dynamics under ``solution``'s controls from its initial state and
    compare with its trajectory at the node times (open loop: a sensitivity figure). ``progress(t)``
    is called with the simulated time now and then. Returns a dict of deviations (rad, rad/s,
    activation units) and the integrator's statistics."""
    t, controls, act = _controls_and_activations(problem, solution)
    lay = problem.layout
    y0 = np.concatenate([solution.q[0], solution.v[0], act[0]])
    rhs = _Dynamics(problem, t, controls)
    f = rhs if progress is None else (lambda tt, y: (progress(tt), rhs(tt, y))[1])
    sim = solve_ivp(f, (t[0], t[-1]), y0, method="LSODA", t_eval=t, rtol=RTOL, atol=ATOL)
    if not sim.success or sim.y.shape[1] != len(t):
        raise InputError(f"forward simulation failed at t = {sim.t[-1]:.4g} s: {sim.message}")
    n = problem.model.nq
    # the simulator's equations at the collocated nodes against the collocated rates
    adot = np.asarray(solution.x, float).reshape(len(t), lay.size)[:, lay.adot]
    rates = np.column_stack([solution.v, solution.qdd, adot])
    node_residual = max(float(np.max(np.abs(rhs(t[k], np.concatenate([solution.q[k], solution.v[k], act[k]]))
                                              - rates[k]))) for k in range(len(t)))
    Y = sim.y.T
    dq = np.abs(Y[:, :n] - solution.q)
    dv = np.abs(Y[:, n:2 * n] - solution.v)
    da = np.abs(Y[:, 2 * n:] - act) if lay.nm else np.zeros((len(t), 0))
    names = list(problem.model.coordinate_names)
    return dict(
        forward_simulation_error=float(dq.max()),
        q_max_error_rad={c: float(dq[:, i].max()) for i, c in enumerate(names)},
        q_rms_error_rad=float(np.sqrt(np.mean(dq ** 2))),
        v_max_error_rad_s=float(dv.max()),
        activation_max_error=float(da.max()) if da.size else 0.0,
        error_at_end_rad=float(dq[-1].max()),
        error_by_node_rad=dq.max(axis=1).tolist(),
        node_rate_residual=node_residual,
        integrator=f"scipy solve_ivp LSODA rtol {RTOL:g} atol {ATOL:g}, Baumgarte {BAUMGARTE:g}/s",
        rhs_evaluations=int(sim.nfev), simulated_s=float(t[-1] - t[0]),
        simulated=dict(q=Y[:, :n], v=Y[:, n:2 * n], activation=Y[:, 2 * n:]))


def rebuild_problem(summary: dict, where):
    """The Problem a result folder was solved for, from its summary.json (``problem`` name and
    ``build_options``, written by the ready-made problems' summaries)."""
    from .problems import registry

    try:
        entry = registry.get(summary.get("problem", ""))
    except InputError as e:
        raise InputError(f"{where}/summary.json: {e}; only results of ready-made problems can be verified") from None
    opts = summary.get("build_options")
    if opts is None:
        opts = {"nodes": summary["nodes"]}
    if not isinstance(opts, dict) or not all(isinstance(k, str) for k in opts):
        raise InputError(f"{where}/summary.json: build_options is not a table of options")
    if entry.saved_options:  # options older versions did not record
        opts = entry.saved_options(opts)
    try:
        return entry.build(**opts)
    except (TypeError, ValueError) as e:
        raise InputError(f"{where}/summary.json: build_options do not fit problem '{summary['problem']}' "
                         f"({' '.join(str(e).split())[:200]})") from None


def verify(result_dir, open_loop=True, tol_q=TOL_Q, tol_a=TOL_A, progress=None) -> dict:
    """Check the result in ``result_dir``: the local re-integration (:func:`local_errors`, stored
    in summary.json as ``local_check``) and, with ``open_loop``, the open-loop simulation
    (``forward_simulation_error`` and ``forward_simulation``, a sensitivity figure). summary.json
    is rewritten atomically. ``progress(stage, done, total)`` reports the work (stage "local":
    intervals; "open-loop": simulated seconds). Returns {"local": ..., "open_loop": ... or None}."""
    from .io.result_folder import read_result
    from .solution import Solution

    out = Path(result_dir)
    sol = Solution.load(out)
    summary, _ = read_result(out)
    for k in ("q", "v", "controls", "activation"):
        if not np.all(np.isfinite(getattr(sol, k))):
            raise InputError(f"{out}/solution.npz: '{k}' holds non-finite values; nothing to simulate ({sol.status})")
    problem = rebuild_problem(summary, out)
    if problem.nodes != sol.nodes:
        raise InputError(f"{out}: {sol.nodes} nodes in the result, {problem.nodes} in the rebuilt problem")
    say = progress or (lambda *a: None)
    n_int = sol.nodes - 1
    local = local_errors(problem, sol, tol_q, tol_a, progress=lambda k: say("local", k + 1, n_int))
    summary["local_check"] = {k: v for k, v in local.items()}
    report = None
    if open_loop:
        t0, T = float(sol.time[0]), float(sol.time[-1] - sol.time[0])
        with np.errstate(all="ignore"):
            report = forward_simulation(problem, sol, progress=lambda tt: say("open-loop", float(tt) - t0, T))
        details = {k: v for k, v in report.items() if k not in ("simulated", "forward_simulation_error")}
        details["meaning"] = "open-loop drift under the solved controls: a sensitivity figure, not a check"
        summary["forward_simulation_error"] = report["forward_simulation_error"]
        summary["forward_simulation"] = details
    atomic.write_json(out / "summary.json", summary)
    return {"local": local, "open_loop": report}
