"""Steady-state pedaling with 18 muscles (Kaplan & Heegaard 2001, section 6, eq. 30).

Model ``models/bicycle_rider.urdf`` (docs/models.md): crank and two legs, feet pinned to the pedals;
states q, v (7 coordinates) and the 18 activations, controls the 18 excitations (0 <= u <= 1, set by
``use_muscles``). ``cycles`` crank cycles at ``cadence_rpm`` (default 2 cycles at 60 rpm = 2 s) on a
grid of time step ``dt`` (default 0.01 s: 201 nodes), or one cycle with periodicity
(``periodic=True``). Initial crank angle 0 (right pedal at top dead centre) and speed fixed.

Crank load (not a control; :mod:`pinped.problems.loads`): ``load="constant"`` (default), a resistive
torque -W/(2 pi) = -19.1 N m for W = 120 J per cycle, or ``load="ergometer"``, -k omega with
k = W/(2 pi omega0) = 3.04 N m s, which absorbs W per cycle at the target cadence omega0.

Cost (eq. 30), integrated over [0, T]:

    J = w_speed (v_crank - v_crank(0))^2 + w_pedal ((beta_r - ref(theta))^2 + (beta_l - ref(theta + pi))^2)
        + w_effort sum_i u_i^2

with theta the crank angle, beta the pedal (foot) angles hip + knee + ankle (absolute foot angle in
the plane: the pelvis is level and every joint turns about +z; 0 = foot frame level, toe up > 0) and
ref a Fourier series (``harmonics`` terms) fitted by least squares to the reference CSV
(``reference_csv``; default ``pinped/data/pedal_angle_reference.csv``, built by
``tools/make_pedal_reference.py`` from the ankle key points of ``reference/``).
Units: (rad/s)^2, rad^2, excitation^2; the weights are per second of motion.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, ProblemError
from ..goals import Custom, Effort, TargetSpeed, fourier
from ..model import load_model
from ..problem import Problem
from . import model_path
from .loads import add_load

DATA = Path(__file__).resolve().parent.parent / "data"
REFERENCE_CSV = DATA / "pedal_angle_reference.csv"
CADENCE_RPM = 60.0
WORK_PER_CYCLE = 120.0  # J
#: eq. 30 weights (per second): crank-speed variation (rad/s)^-2, pedal-angle tracking rad^-2, effort
W_SPEED = 1.0
W_PEDAL = 10.0
W_EFFORT = 1.0
#: The initial activations would be free, and the optimizer then starts from unphysiological ones
#: (measured at 26 nodes: |a| up to 2000). Bounds 0 <= a <= 1 are degenerate for the generalized
#: Newton method: when a and u are both in the active set at two successive nodes, the bound rows,
#: the activation dynamics and the activation defect are linearly dependent and the Newton matrix is
#: singular (measured at the second iteration). Periodic activations, a(T) = a(0), avoid both: with
#: u in [0, 1] the activation dynamics pull a into [0, 1] within ~60 ms, so a(T), hence a(0), is
#: physiological; the motion itself is free at t = 0 (the first cycle absorbs the start).
ACTIVATION_PERIODICITY = True
#: Fourier harmonics of the fitted reference pedal angle
HARMONICS = 6
SIDES = ("r", "l")


@dataclass
class PedalingSetup:
    """What the guess and the summary need to know about a built pedaling problem."""

    omega: float  # target crank speed, rad/s
    cycle: float  # duration of one crank cycle, s
    cycles: int
    periodic: bool
    load: str
    load_torque: float  # constant torque (N m, < 0) or the ergometer's k (N m s)
    reference: np.ndarray  # Fourier coefficients of the reference pedal angle (rad)
    reference_csv: str


# --- reference pedal angle --------------------------------------------------------------------

def read_reference(path=None):
    """(crank angle, pedal angle) in rad from a reference CSV with columns ``crank_angle_deg`` and
    ``pedal_angle_deg`` (degrees; '#' comment lines; other columns ignored). The crank angles must
    increase strictly and lie within one revolution; raises InputError otherwise."""
    path = Path(path) if path is not None else REFERENCE_CSV
    try:
        lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    except OSError as e:
        raise InputError(f"{path}: cannot read the reference pedal-angle CSV ({e.strerror})") from None
    if not lines:
        raise InputError(f"{path}: empty reference pedal-angle CSV")
    header = [h.strip() for h in lines[0].split(",")]
    missing = [c for c in ("crank_angle_deg", "pedal_angle_deg") if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; expected crank_angle_deg,pedal_angle_deg")
    ic, ip = header.index("crank_angle_deg"), header.index("pedal_angle_deg")
    rows = []
    for k, ln in enumerate(lines[1:], start=2):
        cells = ln.split(",")
        try:
            rows.append((float(cells[ic]), float(cells[ip])))
        except (ValueError, IndexError):
            raise InputError(f"{path}: data row {k - 1} ('{ln.strip()}') is not two numbers in "
                             "crank_angle_deg, pedal_angle_deg") from None
    data = np.array(rows, float).reshape(-1, 2)
    if len(data) < 2 * HARMONICS + 1:
        raise InputError(f"{path}: {len(data)} rows; need at least {2 * HARMONICS + 1} for the Fourier fit")
    bad = np.flatnonzero(~np.isfinite(data).all(axis=1))
    if len(bad):
        raise InputError(f"{path}: NaN or infinite value in data row {bad[0] + 1}")
    th = data[:, 0]
    dec = np.flatnonzero(np.diff(th) <= 0)
    if len(dec):
        raise InputError(f"{path}: crank_angle_deg must increase strictly; row {dec[0] + 2} "
                         f"({th[dec[0] + 1]:g}) follows {th[dec[0]]:g}")
    if th[-1] - th[0] >= 360.0:
        raise InputError(f"{path}: crank angles span {th[-1] - th[0]:g} deg; give one revolution (< 360 deg)")
    return np.radians(th), np.radians(data[:, 1])


def fit_reference(theta, beta, harmonics=HARMONICS):
    """Least-squares Fourier coefficients [a0, a1, b1, ...] (rad) of beta(theta) (for goals.fourier)."""
    cols = [np.ones_like(theta)]
    for k in range(1, harmonics + 1):
        cols += [np.cos(k * theta), np.sin(k * theta)]
    return np.linalg.lstsq(np.column_stack(cols), beta, rcond=None)[0]


def pedal_angle(node, side):
    """Absolute foot angle (rad) of leg ``side`` ('r' or 'l') of a node: hip + knee + ankle."""
    return node.q(f"hip_{side}") + node.q(f"knee_{side}") + node.q(f"ankle_{side}")


# --- the problem ------------------------------------------------------------------------------

def build(nodes=None, cycles=2, dt=0.01, cadence_rpm=CADENCE_RPM, work_per_cycle=WORK_PER_CYCLE,
          w_speed=W_SPEED, w_pedal=W_PEDAL, w_effort=W_EFFORT, reference_csv=None, periodic=False,
          quadrature=None, load="constant", harmonics=HARMONICS, model=None) -> Problem:
    """The pedaling problem. ``nodes`` overrides ``dt`` (nodes = cycles x cycle / dt + 1 by default);
    ``periodic=True`` solves one cycle with q, v (crank: + 2 pi) and activations periodic."""
    if load not in ("constant", "ergometer"):
        raise ProblemError(f"load '{load}': expected 'constant' or 'ergometer'")
    if not (cadence_rpm > 0 and work_per_cycle >= 0 and dt > 0):
        raise ProblemError(f"cadence {cadence_rpm} rpm, work {work_per_cycle} J, dt {dt} s: need positive values")
    cycles = 1 if periodic else int(cycles)
    if cycles < 1:
        raise ProblemError(f"cycles = {cycles}: need at least one crank cycle")
    m = model if model is not None else load_model(model_path("bicycle_rider.urdf"))
    omega = cadence_rpm * 2 * np.pi / 60.0
    cycle = 2 * np.pi / omega
    duration = cycles * cycle
    if nodes is None:
        nodes = int(round(duration / dt)) + 1
    p = Problem(m, duration=duration, nodes=nodes, quadrature=quadrature or "trapezoid", name="pedaling")
    p.use_muscles()
    ref_csv = Path(reference_csv) if reference_csv is not None else REFERENCE_CSV
    coeffs = fit_reference(*read_reference(ref_csv), harmonics)
    ref = fourier(coeffs)
    p.add_goal(TargetSpeed("crank", omega, name="crank_speed"), w_speed)
    p.add_goal(Custom(lambda nd: (pedal_angle(nd, "r") - ref(nd.q("crank"))) ** 2
                      + (pedal_angle(nd, "l") - ref(nd.q("crank") + np.pi)) ** 2, name="pedal_angle"), w_pedal)
    p.add_goal(Effort(p.muscle_names, name="excitation"), w_effort)
    if load == "constant":
        torque = -work_per_cycle / (2 * np.pi)
        add_load(p, "crank", lambda nd: torque, name="crank_load")
    else:
        torque = work_per_cycle / (2 * np.pi * omega)
        add_load(p, "crank", lambda nd: -torque * nd.v("crank"), name="crank_load")
    p.initial("q:crank", 0.0)
    p.initial("v:crank", omega)
    # activations periodic over the window (see ACTIVATION_PERIODICITY); with periodic=True the
    # motion too, the crank advancing one revolution
    acts = [f"a:{mu}" for mu in p.muscle_names]
    if periodic:
        ind = [m.coordinate_names[i] for i in m.independent]
        p.periodic([f"q:{c}" for c in ind] + [f"v:{c}" for c in ind] + acts, {"q:crank": 2 * np.pi})
    else:
        p.periodic(acts)
    p.pedaling = PedalingSetup(omega, cycle, cycles, periodic, load, torque, coeffs, str(ref_csv))
    return p


def load_torque(setup: PedalingSetup, v_crank):
    """Crank load torque (N m) at crank speeds ``v_crank`` (rad/s)."""
    v = np.asarray(v_crank, float)
    return np.full_like(v, setup.load_torque) if setup.load == "constant" else -setup.load_torque * v


# --- initial guess ----------------------------------------------------------------------------

#: Fourier harmonics of the guessed ankle trajectories
_ANKLE_HARMONICS = 12


def pose_from_pedal_angles(model, theta, beta_r, beta_l, q_start=None, tol=1e-12):
    """Configuration (n,) at crank angle theta with the foot angles beta_r, beta_l (rad): Newton on
    the loop closures and hip + knee + ankle = beta for the six leg coordinates (crank held),
    started from ``q_start`` (default: the reference pose). Returns (q, residual)."""
    from ..model.kinematics import closure_function

    ix = model.coordinate_index
    q = (model.reference_pose if q_start is None else q_start).copy()
    q[ix("crank")] = theta
    legs = [ix(f"{j}_{s}") for s in SIDES for j in ("hip", "knee", "ankle")]
    S = np.zeros((2, model.nq))
    for r, s in enumerate(SIDES):
        S[r, [ix(f"hip_{s}"), ix(f"knee_{s}"), ix(f"ankle_{s}")]] = 1.0
    fun = closure_function(model)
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
    model, ref = problem.model, fourier(problem.pedaling.reference)
    ix = model.coordinate_index
    th = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    q = None
    ank = np.empty((samples, 2))
    for k, t in enumerate(th):
        q, res = pose_from_pedal_angles(model, t, float(ref(t)), float(ref(t + np.pi)), q)
        if res > 1e-8:
            raise ProblemError(f"{model.where}: the feet cannot follow the reference pedal angles at crank "
                               f"{np.degrees(t):.0f} deg (closure residual {res:.1e}); check {problem.pedaling.reference_csv}")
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

    from ..model.kinematics import closure_rates_function
    from ..muscles.dynamics import muscle_torque_function
    from .loads import load_function

    model, lay = problem.model, problem.layout
    nm, nf = lay.nm, lay.nf
    tau_m = muscle_torque_function(model).map(nm + 1)
    g_load = load_function(problem)
    rates = closure_rates_function(model)
    data = model.pin.createData()
    eps = np.sqrt(1e-3)
    worst = 0.0
    for k, t in enumerate(problem.times):
        q, v, qdd = W[k, lay.q], W[k, lay.v], W[k, lay.qdd]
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
    bq = c2 - c1 * a
    up = (-bq + np.sqrt(np.maximum(bq * bq + 4 * c1 * (c2 * a + adot), 0.0))) / (2 * c1)
    u = np.where(adot >= 0, up, a + adot / c2)
    return np.clip(u, 0.0, 1.0)


def kinematic_pedaling_guess(problem):
    """Node-major x0: crank at constant speed, ankles such that the feet follow the reference pedal
    angles, hips and knees from the closures (pinped.guess.kinematic_guess), activations and closure
    forces from :func:`static_activations`, their rates by differences in time, excitations from
    eq. 27 inverted."""
    from ..guess import kinematic_guess

    st, model = problem.pedaling, problem.model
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
