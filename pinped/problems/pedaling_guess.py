"""Initial guess of the pedaling problem: closed-chain kinematics at constant crank speed with the
feet at the reference pedal angles, inverse dynamics for the muscles (a static optimization at each
node) and activation dynamics inverted for the excitations."""
from __future__ import annotations

import numpy as np

from ..errors import ProblemError
from ..goals import fourier
from .pedaling import SIDES, fit_reference

#: Fourier harmonics of the guessed ankle trajectories
_ANKLE_HARMONICS = 12


def pose_from_pedal_angles(model, theta, beta_r, beta_l, q_start=None, tol=1e-12, closure=None):
    """Configuration (n,) at crank angle theta with the foot angles beta_r, beta_l (rad): Newton on
    the loop closures and hip + knee + ankle = beta for the six leg coordinates (crank held),
    started from ``q_start`` (default: the reference pose). Returns (q, residual). ``closure``: the
    model's compiled closure function (``ModelFunctions.closure``; built here if None)."""
    from ..model.kinematics import closure_function

    ix = model.coordinate_index
    q = (model.reference_pose if q_start is None else q_start).copy()
    q[ix("crank")] = theta
    legs = [ix(f"{j}_{s}") for s in SIDES for j in ("hip", "knee", "ankle")]
    S = np.zeros((2, model.nq))
    for r, s in enumerate(SIDES):
        S[r, [ix(f"hip_{s}"), ix(f"knee_{s}"), ix(f"ankle_{s}")]] = 1.0
    fun = closure or closure_function(model)
    res = np.inf
    for _ in range(50):
        phi, J = fun(q)
        F = np.concatenate([np.asarray(phi).ravel(), S @ q - (beta_r, beta_l)])
        res = float(np.max(np.abs(F)))
        if res <= tol:
            break
        step = np.linalg.solve(np.vstack([np.asarray(J), S])[:, legs], -F)
        lim = np.max(np.abs(step))
        q[legs] += step * (min(1.0, 0.3 / lim) if lim > 0 else 1.0)
    return q, res


def ankle_trajectories(problem, samples=180):
    """Fourier coefficients (rad) of ankle_r and ankle_l as functions of the crank angle when the
    feet follow the reference pedal angles over one revolution (continuation in 2 deg steps)."""
    model, ref = problem.model, fourier(problem.setup.reference)
    ix = model.coordinate_index
    th = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    q = None
    ank = np.empty((samples, 2))
    for k, t in enumerate(th):
        q, res = pose_from_pedal_angles(model, t, float(ref(t)), float(ref(t + np.pi)), q,
                                        closure=problem.functions.closure)
        if res > 1e-8:
            raise ProblemError(f"{model.where}: the feet cannot follow the reference pedal angles at crank "
                               f"{np.degrees(t):.0f} deg (closure residual {res:.1e}); check {problem.setup.reference_csv}")
        ank[k] = q[ix("ankle_r")], q[ix("ankle_l")]
    return [fit_reference(th, ank[:, j], _ANKLE_HARMONICS) for j in range(2)]


def _fourier_derivatives(c, x):
    """Value, first and second derivative of the Fourier series c at angles x (arrays)."""
    f, d1, d2 = np.full_like(x, c[0]), np.zeros_like(x), np.zeros_like(x)
    for k in range(1, (len(c) - 1) // 2 + 1):
        a, b = c[2 * k - 1], c[2 * k]
        cs, sn = np.cos(k * x), np.sin(k * x)
        f += a * cs + b * sn
        d1 += k * (-a * sn + b * cs)
        d2 += -k * k * (a * cs + b * sn)
    return f, d1, d2


def static_activations(problem, W, a_min=0.01):
    """Activations and closure forces that balance the multibody equations at each node (rows of the
    node-major array W, shape (N, nw), modified in place): min |residual|^2 + 1e-3 |a|^2 with
    a_min <= a <= 1 (scipy lsq_linear; the muscle forces are affine in a). Returns the largest
    remaining residual (N m)."""
    import pinocchio as pin
    from scipy.optimize import lsq_linear

    model, lay = problem.model, problem.layout
    nm, nf = lay.nm, lay.nf
    tau_m = problem.functions.muscle_torques.map(nm + 1)
    g_load = problem.load_function()
    rates = problem.functions.closure_rates
    data = model.pin.createData()
    eps = np.sqrt(1e-3)
    worst = 0.0
    seen = {}  # nodes with the same state (the next crank cycle) share the solution
    for k, t in enumerate(problem.times):
        q, v, qdd = W[k, lay.q], W[k, lay.v], W[k, lay.qdd]
        key = tuple(np.round(np.concatenate([np.mod(q, 2 * np.pi), v, qdd]), 9))
        if key in seen:
            W[k, lay.a], W[k, lay.f] = W[seen[key], lay.a], W[seen[key], lay.f]
            continue
        seen[key] = k
        T = np.asarray(tau_m(q, v, np.hstack([np.zeros((nm, 1)), np.eye(nm)])))
        Am = T[:, 1:] - T[:, :1]
        J = np.asarray(rates(q, v, qdd)[1])
        b = pin.rnea(model.pin, data, q, v, qdd) - T[:, 0] - np.asarray(g_load(W[k], t)).ravel()
        A = np.block([[Am, J.T], [eps * np.eye(nm), np.zeros((nm, nf))]])
        rhs = np.concatenate([b, np.zeros(nm)])
        lo = np.concatenate([np.full(nm, a_min), np.full(nf, -np.inf)])
        hi = np.concatenate([np.ones(nm), np.full(nf, np.inf)])
        sol = lsq_linear(A, rhs, bounds=(lo, hi), method="bvls")
        W[k, lay.a], W[k, lay.f] = sol.x[:nm], sol.x[nm:]
        worst = max(worst, float(np.max(np.abs(Am @ sol.x[:nm] + J.T @ sol.x[nm:] - b))))
    return worst


def excitations_for(model, a, adot):
    """Excitations u (clipped to [0, 1]) that give the activation rates adot at activations a
    (eq. 27 inverted branch by branch; arrays (N, n_muscles))."""
    tr = np.array([m.tau_rise for m in model.muscles])
    tf = np.array([m.tau_fall for m in model.muscles])
    c1, c2 = 1 / tr - 1 / tf, 1 / tf
    # u >= a: c1 u^2 + (c2 - c1 a) u - (c2 a + adot) = 0, positive root
    # (c1 = 0, equal time constants: linear, u = a + adot / c2)
    bq = c2 - c1 * a
    disc = np.sqrt(np.maximum(bq * bq + 4 * c1 * (c2 * a + adot), 0.0))
    up = np.divide(2 * (c2 * a + adot), bq + disc, out=a + adot / c2, where=(bq + disc) > 0)
    u = np.where(adot >= 0, up, a + adot / c2)
    return np.clip(u, 0.0, 1.0)


def kinematic_pedaling_guess(problem):
    """Node-major x0: crank at constant speed, ankles such that the feet follow the reference pedal
    angles, hips and knees from the closures (pinped.guess.kinematic_guess), activations and closure
    forces from :func:`static_activations`, their rates by differences in time, excitations from
    eq. 27 inverted."""
    from ..guess import kinematic_guess

    st, model = problem.setup, problem.model
    t = problem.times
    th = st.omega * t
    cr, cl = ankle_trajectories(problem)
    names = [model.coordinate_names[i] for i in model.independent]
    cols = {"crank": (th, np.full_like(th, st.omega), np.zeros_like(th))}
    for s, c in (("r", cr), ("l", cl)):
        f, d1, d2 = _fourier_derivatives(c, th)
        cols[f"ankle_{s}"] = (f, d1 * st.omega, d2 * st.omega ** 2)
    if set(names) != set(cols):
        raise ProblemError(f"{model.where}: the pedaling guess expects independent coordinates crank, ankle_r, "
                           f"ankle_l; the model has {', '.join(names)}")
    q_ind, v_ind, a_ind = (np.column_stack([cols[n][j] for n in names]) for j in range(3))
    lay = problem.layout
    W = kinematic_guess(problem, q_ind, v_ind, a_ind).reshape(problem.nodes, lay.size)
    static_activations(problem, W)
    W[:, lay.adot] = np.gradient(W[:, lay.a], t, axis=0)
    W[:, lay.u_muscle] = excitations_for(model, W[:, lay.a], W[:, lay.adot])
    return W.ravel()
