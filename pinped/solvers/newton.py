"""The generalized Newton method of Kaplan & Heegaard 2001 (eq. 14-24) on the augmented-Lagrangian
saddle problem, globalized by inertia control and a filter line search.

For ``min f(x) s.t. c(x) = 0, G(x) >= 0`` the iteration works on X = (x, lam, nu) with the exact
Hessian of the Lagrangian and the paper's KKT residual E (eq. 17; :mod:`pinped.solvers.saddle`).
Each iteration (:func:`solve_newton`):

1. *Newton step* K d = -E (eq. 20-22), K the Newton matrix, factorized once by an LDL^T that also
   gives its inertia (:mod:`pinped.solvers.linalg`). Two numerical regularizations keep the
   unpivoted factorization defined and are refined away by the solves: a dual one, -``mu_min`` on
   the equality and active-bound rows (a rank-deficient constraint Jacobian), and a tiny primal one
   (``delta_tiny``: variables that enter linearly give zero pivots). *Inertia control*: K must
   have n positive and m + p negative pivots (the reduced Hessian is then positive definite and the
   step cannot head for a maximum or a saddle); while it has not, delta I is added to the primal
   block (IPOPT's rule, Waechter & Biegler 2006, sec. 3.1: a third of the last shift, grown x8; or,
   the first time, min(``delta_init``, |E|_inf), a Levenberg-Marquardt shift near a solution, grown
   x100); one factorization a trial. A step after a shifted one starts its trials from a third of
   that shift, except in the local phase (the last step was a full step that halved |E|_inf), which
   starts unshifted, as IPOPT always does, until the unshifted matrix of a local step has been
   singular (zero pivots, or a factorization that broke down on one): the run then takes its
   primal block as degenerate (as IPOPT's perturbation handler does) and later local steps start
   from a Levenberg-Marquardt shift, the smallest of a third of the last shift, |E|_inf and
   max(|E|_inf^2, ``lm_floor``) (|E|^2 keeps the rate quadratic where the reduced Hessian is
   nearly singular; Yamashita & Fukushima 2001), instead of repeating the factorization that
   fails. A step shorter than ``short_step`` is tried once more with a 100 x larger shift, and
   the longer of the two is kept.
2. *Filter line search* (Waechter & Biegler 2006, sec. 2.3) on the pair (theta, f), theta the
   constraint violation |c|_1 + |min(0, G)|_1: a trial point is accepted when it reduces theta or
   f enough against the current point, is not dominated by the filter and its theta is below
   ``theta_max_factor`` x max(1, theta(x0)); where the point is
   nearly feasible and the step is a descent direction of f (the switching condition), an Armijo
   decrease of f is asked instead. A rejected full step first gets a second-order correction
   (the same factorization, against the Maratos effect of curved constraints). Backtracking halves
   the step down to ``min_step``. *Watchdog* (IPOPT's, Waechter & Biegler 2006, sec. 3.2): after
   ``watchdog_trigger`` shortened steps in a row, up to ``watchdog_steps`` full steps are
   taken on trust; if none reaches a point the filter accepts from where the trial started, the
   iteration goes back there and searches along that point's step.
3. *Feasibility restoration*: when the line search fails, the filter is reset and the step is
   taken that decreases theta (Armijo on theta along d, whose primal part is a descent direction
   of theta). When even that fails, the step is recomputed with a primal shift 100 x larger (at
   least ``delta_init``), which turns it towards steepest descent and shortens it as a trust
   region shrinks; past ``delta_max`` the run ends with ``Status.LINE_SEARCH_FAILED``.

The iteration stops when |E|_inf <= ``tol``. With ``check_inertia`` the inertia of the Newton
matrix there tells a minimum (``Status.CONVERGED``) from a saddle (``Status.SADDLE``).
``globalization="none"`` is the paper's plain iteration: the Newton step without inertia control
and the line search on phi = |E|^2 / 2 (eq. 23-24).

Multiplier sign convention: nu <= 0 at the solution; -nu is the usual KKT multiplier of G >= 0.
"""
from __future__ import annotations

import enum
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from .linalg import SingularMatrix, SymmetricSolver
from .saddle import SaddleSystem
from .scaling import ScaledNLP

log = logging.getLogger(__name__)


class Status(enum.Enum):
    """How a solver run ended."""

    CONVERGED = "converged"
    SADDLE = "saddle point"
    MAX_ITER = "maximum iterations"
    LINE_SEARCH_FAILED = "line search failed"
    SINGULAR = "singular Newton matrix"
    NON_FINITE = "non-finite values"
    INTERRUPTED = "interrupted"
    FAILED = "failed"  # another solver's failure (e.g. an IPOPT return code)


@dataclass
class NewtonOptions:
    """Options of the generalized Newton method (:func:`solve_newton`).

    tol: stop when |E|_inf <= tol (units of the NLP's gradient and constraints).
    max_iter: iteration cap (each iteration: one Newton matrix, one factorization unless the
    inertia needs a shift, one line search).
    r_u: inequality augmentation of E (eq. 14-16): it decides which bounds are active
    (nu + r_u G < 0) and scales E's inactive bound rows.
    mu_min: the dual regularization mu of every Newton matrix (units of constraint / multiplier; the
    solves refine it away).
    delta_init: first primal shift of the inertia control, relative to the primal block's largest
    diagonal entry; delta_max: the largest relative shift tried before the matrix counts as singular.
    globalization: ``"filter"`` (default: inertia control and filter line search) or ``"none"`` (the
    paper's plain Newton step with the line search on |E|^2 / 2).
    linear_solver: ``"auto"`` (QDLDL on small systems, SuperLU on large ones), ``"superlu"``
    (symmetric-mode SuperLU on the RCM order), ``"ldl"`` (QDLDL) or ``"banded"`` (the paper's banded
    LU on the RCM order); :mod:`pinped.solvers.linalg`.
    armijo: sufficient-decrease constant; min_step: smallest step of the line search.
    theta_max_factor: the filter refuses every point whose constraint violation theta exceeds this
    times max(1, theta(x0)) (IPOPT's ``theta_max_fact``, whose default is 1e4). Measured on the
    robustness suite's simplified pedaling from the straight line: the first full Newton step
    raises theta 3,700 x (6.3 -> 2.3e4) while f falls, 1e4 lets it through and the multipliers then
    run away (|E| 1e13, line search failed at iteration 19); with 1e2 it is refused and the run
    converges in 16 iterations.
    check_inertia: at convergence, check that the Newton matrix has the inertia of a minimum.
    verbose: log every iteration at INFO level (logger ``pinped.solvers.newton``).
    scaling: with the filter globalization, iterate on the NLP in units of each variable's typical
    magnitude at x0 (``nlp.variable_scale(x0)``, :mod:`pinped.solvers.scaling`); ``delta`` is then
    in scaled units, while ``tol`` and the history's |E| stay in the NLP's own.
    watchdog_trigger, watchdog_steps: the watchdog (:func:`_watchdog_step`): after
    ``watchdog_trigger`` steps shorter than 1 in a row, up to ``watchdog_steps`` full steps are
    taken on trust (IPOPT's watchdog_shortened_iter_trigger and watchdog_trial_iter_max).
    short_step: a step shorter than this is tried once more with a 100 x larger primal shift (the
    longer of the two is kept).

    The shifts below are relative to the primal block's largest diagonal entry (at least 1):

    delta_tiny: the shift that only makes the unpivoted LDL^T exist where a primal pivot is exactly
    zero (a variable that enters linearly); the solves refine it away. Measured on simplified
    pedaling at its solution: the factorization fails at 0 and works from 1e-16 up, and the reduced
    Hessian's smallest eigenvalue is 6e-8, so 1e-14 perturbs the step by a relative 1e-7 there.
    lm_floor: smallest Levenberg-Marquardt shift of a local step on a degenerate primal block
    (module docstring, 1). Measured on pedaling at 201 nodes near its solution: SuperLU and QDLDL
    break down on a zero pivot at relative shifts up to 1e-11 and factorize from 1e-10 up.
    check_shift: the primal shift of the final inertia check: reduced-Hessian eigenvalues above
    -check_shift x scale count as non-negative.

    The filter (Waechter & Biegler 2006, sec. 2.3; their names and IPOPT's defaults):
    filter_gamma_theta, filter_gamma_f: the margins by which a trial point must improve theta or f
    (gamma_theta, gamma_phi); switch_delta, switch_s_theta, switch_s_f: the switching condition
    alpha (-slope)^s_f > delta theta^s_theta, under which an Armijo decrease of f is asked instead.
    """

    tol: float = 1e-9
    max_iter: int = 200
    r_u: float = 0.01
    mu_min: float = 1e-8
    delta_init: float = 1e-4
    delta_max: float = 1e10
    globalization: str = "filter"
    linear_solver: str = "auto"
    armijo: float = 1e-4
    min_step: float = 1e-8
    theta_max_factor: float = 1e2
    check_inertia: bool = True
    verbose: bool = True
    scaling: bool = True
    watchdog_trigger: int = 10
    watchdog_steps: int = 3
    short_step: float = 1.0 / 16
    delta_tiny: float = 1e-14
    lm_floor: float = 1e-10
    check_shift: float = 1e-8
    filter_gamma_theta: float = 1e-5
    filter_gamma_f: float = 1e-5
    switch_delta: float = 1.0
    switch_s_theta: float = 1.1
    switch_s_f: float = 2.3


@dataclass
class SolverResult:
    """What a solver returns: the primal x, multipliers, status and the per-iteration history.

    ``code``: a :class:`Status`; ``status``: the same as a sentence (for people)."""

    x: np.ndarray
    lam: np.ndarray
    lam_bounds: np.ndarray
    converged: bool
    status: str
    iterations: int
    history: list = field(default_factory=list)
    wall_time_s: float = 0.0
    info: dict = field(default_factory=dict)
    code: Status = Status.FAILED

    @property
    def residual_history(self):
        return [h["E_inf"] for h in self.history]


@dataclass
class _State:
    """The iterate and what is known at it."""

    X: np.ndarray
    ev: object  # saddle.Evaluation at X's primal point
    E: np.ndarray  # KKT residual (eq. 17)
    k: int = 0
    delta_last: float = 0.0  # the last curvature shift (beyond the tiny one)
    local: bool = False  # the last step was a full step that halved |E|_inf (scaled)
    units: np.ndarray | None = None  # E * units is E in the NLP's own units (None: the same)

    @property
    def e_scaled(self):
        """|E|_inf of the iterated (scaled) system: the globalization's measure."""
        return float(np.max(np.abs(self.E), initial=0.0))

    @property
    def e_inf(self):
        """|E|_inf in the NLP's own units: the stopping test and the history."""
        E = self.E if self.units is None else self.E * self.units
        return float(np.max(np.abs(E), initial=0.0))


class _Run:
    """One run of :func:`solve_newton`: the system, the factorization, the filter, the clock and
    the record."""

    def __init__(self, nlp, o: NewtonOptions, callback, r_u=None, units=None):
        self.o, self.callback = o, callback
        self.units = units
        self.t0 = time.perf_counter()
        self.S = SaddleSystem(nlp, o.r_u if r_u is None else r_u)
        self.lin = SymmetricSolver(self.S.pattern(), o.linear_solver, self.S.node_order)
        self.filter = []  # (theta, f) pairs no accepted point may be dominated by
        self.degenerate = False  # an unshifted Newton matrix of a local step was singular
        self.theta_max = self.theta_min = None
        self.history = []
        self.timing = dict(assembly=0.0, factorization=0.0, solve=0.0)
        self.steps = dict(full=0, damped=0, corrected=0, soc=0, restoration=0, watchdog=0, factorizations=0)
        self.info = dict(unknowns=self.S.N, primal_unknowns=self.S.n,
                         bandwidth_natural=self.lin.bandwidth_natural, bandwidth_rcm=self.lin.bandwidth_rcm,
                         ordering=self.lin.ordering,
                         linear_solver=o.linear_solver, globalization=o.globalization,
                         steps=self.steps, timing=self.timing)

    def state(self, X, k=0, delta_last=0.0):
        ev = self.S.evaluate(X[:self.S.n])
        return _State(X, ev, self.S.kkt_residual(X, ev), k, delta_last, units=self.units)

    def record(self, st, alpha, kind, delta=0.0, mu=0.0):
        rec = dict(iter=st.k, E_inf=st.e_inf, phi=0.5 * float(st.E @ st.E), step=alpha, kind=kind,
                   delta=delta, mu=mu, time_s=time.perf_counter() - self.t0)
        self.history.append(rec)
        if self.o.verbose:
            log.info("iter %4d  |E|inf %.3e  step %.4f  %-11s delta %.1e  %.2f s", st.k, rec["E_inf"], alpha,
                     kind, delta, rec["time_s"])
        if self.callback:
            self.callback(rec)

    def filter_add(self, theta, f):
        """Add the point (theta, f), with the filter's margins, to the filter."""
        o = self.o
        self.filter.append(((1 - o.filter_gamma_theta) * theta, f - o.filter_gamma_f * theta))

    def factor(self, hv, st, mu, delta, numerical_delta=0.0):
        """The factorized Newton matrix with dual regularization mu and primal shift delta, of which
        ``numerical_delta`` (and all of mu) only makes the factorization exist: the solves refine it
        away (:class:`~pinped.solvers.linalg.Factor`)."""
        S = self.S
        t = time.perf_counter()
        active = S.active(st.X, st.ev)
        U = S.matrix(hv, st.ev, active, mu, delta)
        reg = None
        if mu or numerical_delta:
            reg = np.concatenate([np.full(S.n, numerical_delta), np.full(S.m, -mu), np.where(active, -mu, 0.0)])
        t1 = time.perf_counter()
        self.timing["assembly"] += t1 - t
        self.steps["factorizations"] += 1
        try:
            return self.lin.factor(U, reg)
        finally:
            self.timing["factorization"] += time.perf_counter() - t1

    def solve(self, F, rhs):
        t = time.perf_counter()
        d = F.solve(rhs)
        self.timing["solve"] += time.perf_counter() - t
        return d

    def done(self, st, code, message, extra=None):
        x, lam, nu = self.S.split(st.X)
        if extra:
            self.info.update(extra)
        return SolverResult(x.copy(), lam.copy(), nu.copy(), code == Status.CONVERGED, message, st.k,
                            self.history, time.perf_counter() - self.t0, self.info, code)


def _scale(hv, S):
    """Size of the primal block: largest |diagonal entry| of the Hessian, at least 1."""
    nlp = S.nlp
    diag = hv[np.asarray(nlp.hess_rows) == np.asarray(nlp.hess_cols)]
    return max(1.0, float(np.max(np.abs(diag), initial=0.0)))


def _direction(run, st, hv, delta_min=0.0):
    """(factor, d, delta, tiny) of the inertia-controlled Newton step at ``st`` (module docstring,
    1), with a primal shift of at least ``delta_min``; ``tiny``: this iteration's tiny shift."""
    S, o = run.S, run.o
    want = (S.n, S.m + S.p, 0)
    scale = _scale(hv, S)
    tiny = o.delta_tiny * scale
    # the first curvature shift: IPOPT's delta_init far from a solution, |E|_inf near one (as a
    # Levenberg-Marquardt shift: it keeps the quadratic rate where the reduced Hessian is nearly
    # singular; Yamashita & Fukushima 2001)
    first_shift = min(o.delta_init * scale, max(st.e_scaled, 100 * tiny))
    # after a shifted step, start from a third of it (IPOPT starts from 0 every time: each trial
    # costs a factorization); a local step (the last full step halved |E|) starts unshifted, unless
    # the run found the unshifted matrix of a local step singular or with zero pivots: then from
    # the smaller of a third of the last shift and |E|^2 (module docstring, 1)
    local_shift = 0.0
    if run.degenerate:  # Levenberg-Marquardt's |E|^2 (Yamashita & Fukushima 2001), above the floor
        local_shift = min(st.delta_last / 3.0, first_shift, max(st.e_scaled ** 2, o.lm_floor * scale))
    delta = max(st.delta_last / 3.0 if st.delta_last and not st.local else local_shift, tiny, delta_min)
    while True:
        try:
            F = run.factor(hv, st, o.mu_min, delta, numerical_delta=delta if delta <= tiny else 0.0)
            if F.inertia == want or (o.globalization == "none" and F.inertia[2] == 0):
                return F, run.solve(F, -st.E), delta, tiny
            why = f"inertia {F.inertia}, not {want}"
            singular = F.inertia[2] > 0  # zero pivots
        except SingularMatrix as err:
            why, singular = err, True
        run.degenerate |= singular and st.local and st.delta_last > 0 and delta <= tiny
        if o.globalization == "none":
            raise SingularMatrix(why)
        if delta < min(st.delta_last / 3.0, first_shift):  # a local step's unshifted trial failed:
            delta = min(st.delta_last / 3.0, first_shift)  # the last shift, at most the |E|-tied one
        elif st.delta_last <= tiny:  # no curvature shift before: a first trial tied to |E|, then x100
            delta = first_shift if delta <= tiny else 100.0 * delta
        else:
            delta *= 8.0
        if delta > o.delta_max * scale:
            raise SingularMatrix(f"no primal shift up to {o.delta_max:.0e} x {scale:.3g} helped: {why}")


def _acceptable(run, theta, f, theta_t, f_t, alpha, slope):
    """(accepted, f_type) of a trial point (theta_t, f_t) against the current (theta, f): the
    filter test with the switching condition (Waechter & Biegler 2006, sec. 2.3)."""
    if not (np.isfinite(theta_t) and np.isfinite(f_t)) or theta_t > run.theta_max:
        return False, False
    if any(theta_t >= ft and f_t >= ff for ft, ff in run.filter):
        return False, False
    o = run.o
    switching = slope < 0 and alpha * (-slope) ** o.switch_s_f > o.switch_delta * theta ** o.switch_s_theta
    if theta <= run.theta_min and switching:
        return f_t <= f + o.armijo * alpha * slope, True
    return theta_t <= (1 - o.filter_gamma_theta) * theta or f_t <= f - o.filter_gamma_f * theta, False


def _trial(S, Xt):
    """(c, theta, f) at the primal part of a trial point Xt of the saddle system S (theta: the
    constraint violation |c|_1 + |min(0, G)|_1); a trial point may overflow: its values are then not
    finite and the point is refused, not an error."""
    xt = Xt[:S.n]
    with np.errstate(all="ignore"):
        c_t = S.nlp.constraints(xt)
        return c_t, float(np.sum(np.abs(c_t)) - np.sum(np.minimum(S.bound_values(xt), 0.0))), S.nlp.objective(xt)


def _line_search(run, st, F, d):
    """(state, alpha, kind) of the filter line search along d (module docstring, 2-3), or None."""
    S, o = run.S, run.o
    n = S.n
    theta, f = S.violation(st.ev), st.ev.f
    slope = float(st.ev.g @ d[:n])

    alpha = 1.0
    while alpha >= o.min_step:
        Xt = st.X + alpha * d
        c_t, theta_t, f_t = _trial(S, Xt)
        ok, f_type = _acceptable(run, theta, f, theta_t, f_t, alpha, slope)
        kind = "newton"
        if not ok and alpha == 1.0 and theta_t >= theta and S.m:
            Xs = _second_order_correction(run, F, Xt, c_t)
            if Xs is not None:
                _, theta_s, f_s = _trial(S, Xs)
                ok, f_type = _acceptable(run, theta, f, theta_s, f_s, 1.0, slope)
                Xt, kind = (Xs, "soc") if ok else (Xt, kind)
        if ok:
            if not f_type:
                run.filter_add(theta, f)
            return Xt, alpha, kind
        alpha *= 0.5
    # restoration: reset the filter and decrease theta along d
    alpha = 1.0
    while alpha >= o.min_step:
        Xt = st.X + alpha * d
        _, theta_t, _ = _trial(S, Xt)
        if np.isfinite(theta_t) and theta_t <= (1 - o.armijo * alpha) * theta:
            run.filter = []
            return Xt, alpha, "restoration"
        alpha *= 0.5
    return None


def _second_order_correction(run, F, Xt, c_t):
    """Xt + p with K p = -(0, c(x_t), 0) from the step's factorization (Nocedal & Wright 2006,
    sec. 18.3), or None when that solve fails."""
    S = run.S
    rhs = np.zeros(S.N)
    rhs[S.n:S.n + S.m] = -c_t
    try:
        return Xt + run.solve(F, rhs)
    except SingularMatrix:
        return None


def _plain_line_search(run, st, d):
    """(X, alpha, 'newton') of the paper's line search on phi = |E|^2/2 (eq. 23-24), or None."""
    o = run.o
    phi = 0.5 * float(st.E @ st.E)
    alpha = 1.0
    while alpha >= o.min_step:
        new = run.state(st.X + alpha * d)
        phit = 0.5 * float(new.E @ new.E)
        if np.isfinite(phit) and phit <= (1.0 - 2.0 * o.armijo * alpha) * phi:
            return new.X, alpha, "newton"
        alpha *= 0.5
    return None


def _final_check(run, st, hv):
    """The inertia of the Newton matrix at a stationary point: {'inertia', 'saddle', 'inertia_status'}.
    Counted by the run's own solver, and where that is SuperLU and its count says saddle (or it
    fails), counted again by QDLDL, whose count decides: measured at the linear-activation pedaling
    cycle (26 nodes), whose dense reduced Hessian is positive definite (smallest eigenvalue 5e-8),
    symmetric-mode SuperLU counted two negative pivots too many, QDLDL the dense count. (QDLDL for
    every check would cost about 1.2 s at 201 pedaling nodes, against about 0.07 s for SuperLU:
    docs/method.md.)"""
    S = run.S
    U = S.matrix(hv, st.ev, S.active(st.X, st.ev), run.o.mu_min, run.o.check_shift * _scale(hv, S))
    want_negative = S.m + S.p
    if run.lin.method == "superlu":
        try:
            inertia = run.lin.factor(U).inertia
            if inertia[1] <= want_negative and inertia[2] == 0:
                return dict(inertia=list(inertia), saddle=False, inertia_status="checked (LDL^T inertia)")
        except SingularMatrix:
            pass
    try:
        inertia = SymmetricSolver(S.pattern(), "ldl").factor(U).inertia
    except SingularMatrix:
        return dict(inertia=None, saddle=False, inertia_status="factorization failed: not checked")
    return dict(inertia=list(inertia), saddle=inertia[1] > want_negative, inertia_status="checked (LDL^T inertia)")


def saddle_check(nlp, x, lam, lam_bounds, options: NewtonOptions | None = None) -> dict:
    """The inertia check of :func:`solve_newton` at a primal-dual point (any solver's result):
    {'inertia', 'saddle', 'inertia_status'}; 'saddle' is True when the Newton matrix has more than
    m + p negative pivots (the reduced Hessian is not positive semidefinite)."""
    o = options or NewtonOptions(verbose=False)
    run = _Run(nlp, o, None)
    st = run.state(np.concatenate([x, lam, lam_bounds]))
    return _final_check(run, st, nlp.hessian(x, lam, 1.0))


def _first_non_finite(S, E):
    """': <what>' for the first non-finite constraint in E, else the first non-finite gradient row,
    as the NLP names them (``constraint_name``, ``variable_name``)."""
    n, m = S.n, S.m
    bad_c = np.flatnonzero(~np.isfinite(E[n:n + m]))
    if len(bad_c):
        return f": the constraint {S.nlp.constraint_name(bad_c[0])}"
    bad_x = np.flatnonzero(~np.isfinite(E[:n]))
    return f": the gradient with respect to {S.nlp.variable_name(bad_x[0])}" if len(bad_x) else ""


def _stop(run, st, hv):
    """(Status, message, extra) when the run ends at ``st``, else None."""
    S, o = run.S, run.o
    e_inf = st.e_inf
    if not np.isfinite(e_inf):
        return Status.NON_FINITE, f"non-finite values at iteration {st.k}{_first_non_finite(S, st.E)}", None
    if e_inf <= o.tol:
        check = _final_check(run, st, hv) if o.check_inertia else {}
        if check.get("saddle"):
            return (Status.SADDLE, f"saddle point at iteration {st.k}: the Newton matrix has inertia "
                    f"{check['inertia']}, not ({S.n}, {S.m + S.p}, 0)", check)
        return Status.CONVERGED, f"converged: |E|_inf = {e_inf:.2e} <= tol {o.tol:.0e} after {st.k} iterations", check
    if st.k >= o.max_iter:
        return Status.MAX_ITER, f"maximum iterations ({o.max_iter}) reached with |E|_inf = {e_inf:.2e}", None
    return None


def solve_newton(nlp, x0, lam0=None, lam_bounds0=None, options: NewtonOptions | None = None,
                 callback=None, should_stop=None) -> SolverResult:
    """Run the generalized Newton iteration (module docstring) from x0; multipliers default to 0.

    ``callback(record)`` is called after every iteration with the history record (dict: iter, E_inf,
    phi, step, kind, delta, mu, time_s). ``should_stop()`` returning True ends the run cleanly
    (Ctrl-C). ``info["timing"]`` holds the seconds spent in assembly, factorization and solves;
    ``info["steps"]`` counts full and damped steps, inertia corrections, second-order corrections,
    restoration and watchdog steps and factorizations; ``info["scaling"]`` the range of the variable
    scaling."""
    o = options or NewtonOptions()
    if o.globalization not in ("filter", "none"):
        raise ValueError(f"globalization '{o.globalization}': expected 'filter' or 'none'")
    x0 = np.asarray(x0, float)
    lam0 = np.zeros(nlp.m) if lam0 is None else np.asarray(lam0, float)
    kb = nlp.bound_rows()[0]  # the variable of each bound row
    lam_bounds0 = np.zeros(len(kb)) if lam_bounds0 is None else np.asarray(lam_bounds0, float)
    typical = getattr(nlp, "variable_scale", None)
    use = o.scaling and typical and o.globalization != "none"  # the paper's plain iteration: its own units
    scale = np.asarray(typical(x0), float) if use else np.ones(nlp.n)
    if not np.all(np.isfinite(scale)) or np.all(scale == 1.0):
        return _solve(nlp, np.concatenate([x0, lam0, lam_bounds0]), o, callback, should_stop)
    scaled = ScaledNLP(nlp, scale)
    # r_u per bound row in scaled units, so that the active set (nu + r_u G < 0) is the unscaled one
    r_u = o.r_u * scale[kb] ** 2
    units = np.concatenate([1.0 / scale, np.ones(nlp.m), scale[kb]])
    res = _solve(scaled, np.concatenate([x0 / scale, lam0, scaled.bound_multipliers_to_scaled(lam_bounds0)]), o,
                 callback, should_stop, r_u, units)
    res.x = res.x * scale
    res.lam_bounds = scaled.bound_multipliers_from_scaled(res.lam_bounds)
    res.info["scaling"] = dict(min=float(scale.min()), max=float(scale.max()))
    return res


def _solve(nlp, X, o, callback, should_stop, r_u=None, units=None) -> SolverResult:
    """The iteration of :func:`solve_newton` on ``nlp`` from X = (x, lam, nu); ``r_u``: per bound
    row (default ``o.r_u``); ``units``: E * units is the KKT residual in the unscaled NLP's units."""
    run = _Run(nlp, o, callback, r_u, units)
    S = run.S
    st = run.state(X)
    theta0 = S.violation(st.ev)
    run.theta_max, run.theta_min = o.theta_max_factor * max(1.0, theta0), 1e-4 * max(1.0, theta0)
    log.info("Newton matrix %d x %d: half-bandwidth %d natural, %d after reverse Cuthill-McKee (%s, %s order)",
             S.N, S.N, max(run.lin.bandwidth_natural), max(run.lin.bandwidth_rcm), run.lin.method, run.lin.ordering)
    run.record(st, 0.0, "start")
    shortened = 0  # consecutive steps shorter than 1
    watch = None  # the watchdog's start: [state, hv, d, full steps taken]
    while True:
        hv = S.nlp.hessian(st.X[:S.n], S.split(st.X)[1], 1.0) if np.all(np.isfinite(st.X)) else None
        end = _stop(run, st, hv)
        if end:
            return run.done(st, *end)
        if should_stop and should_stop():
            return run.done(st, Status.INTERRUPTED, f"interrupted at iteration {st.k} with |E|_inf = {st.e_inf:.2e}")
        try:
            F, d, delta, tiny = _direction(run, st, hv)
        except SingularMatrix as err:
            if watch is None:
                return run.done(st, Status.SINGULAR, f"singular Newton matrix at iteration {st.k + 1} ({err})")
            d = None  # back to the watchdog's start
        found = None
        if o.globalization == "none":
            found = _plain_line_search(run, st, d)
        else:
            if watch is None and shortened >= o.watchdog_trigger:
                watch = [st, hv, d, 0]
            if watch is not None:
                found = _watchdog_step(run, watch, st, d)
                if found is None:  # the trial failed: the line search from where it started
                    k = st.k
                    st, hv = watch[0], watch[1]
                    st.k, watch, shortened = k, None, 0
                    try:  # again: the factorization may live in the linear solver's buffers
                        F, d, delta, tiny = _direction(run, st, hv)
                    except SingularMatrix as err:
                        return run.done(st, Status.SINGULAR, f"singular Newton matrix at iteration {k + 1} ({err})")
                elif found[2] != "watchdog":
                    watch = None
            if found is None:
                found, delta, tiny = _globalized_step(run, st, hv, F, d, delta, tiny)
        if found is None:
            return run.done(st, Status.LINE_SEARCH_FAILED, f"line search failed at iteration {st.k + 1} "
                            f"(|E|_inf = {st.e_inf:.3e}, delta = {delta:.1e})")
        Xn, alpha, kind = found
        shortened = shortened + 1 if alpha < 1.0 else 0
        curvature = delta > tiny
        e_old = st.e_scaled
        st = run.state(Xn, st.k + 1, delta if curvature else 0.0)
        st.local = alpha == 1.0 and st.e_scaled <= 0.5 * e_old
        run.steps["full" if alpha == 1.0 else "damped"] += 1
        run.steps["corrected"] += curvature
        run.steps["soc"] += kind == "soc"
        run.steps["restoration"] += kind == "restoration"
        run.steps["watchdog"] += kind == "watchdog"
        run.record(st, alpha, kind, delta, o.mu_min)


def _globalized_step(run, st, hv, F, d, delta, tiny):
    """((X, alpha, kind) or None, delta, tiny): the filter line search along d; where it fails or
    gives a step shorter than ``short_step``, the step is recomputed with a primal shift 100 x
    larger (at least ``delta_init``), which bends it towards steepest descent and shortens it, as a
    trust region shrinks (of two short steps the longer is kept)."""
    o, S = run.o, run.S
    retried = None
    while True:
        found = _line_search(run, st, F, d)
        if retried and (found is None or found[1] <= retried[0][1]):  # the short step stays
            return retried
        if delta >= o.delta_max * _scale(hv, S):
            return found, delta, tiny
        if found is not None:
            if found[1] >= o.short_step or retried:
                return found, delta, tiny
            retried = (found, delta, tiny)
        try:
            F, d, delta, tiny = _direction(run, st, hv, max(100.0 * delta, o.delta_init * _scale(hv, S)))
        except SingularMatrix:
            return retried or (None, delta, tiny)


def _watchdog_step(run, watch, st, d):
    """The watchdog (Waechter & Biegler 2006, sec. 3.2): after ``watchdog_trigger`` shortened
    steps in a row, up to ``watchdog_steps`` full steps are taken whatever the filter says; the
    first one whose point the filter would accept from the watchdog's start ends the trial
    ((X, 1, 'newton')). Returns (X, 1, 'watchdog') for a full step taken on trust, or None when the
    trial failed (the caller then goes back to its start and searches along its direction)."""
    S = run.S
    w_st, _, w_d = watch[:3]
    if d is None:
        return None
    Xt = st.X + d
    _, theta_t, f_t = _trial(S, Xt)
    if not (np.isfinite(theta_t) and np.isfinite(f_t)):
        return None
    if watch[3]:  # after the first trusted step: is this point acceptable from the start?
        theta_w, f_w = S.violation(w_st.ev), w_st.ev.f
        ok, f_type = _acceptable(run, theta_w, f_w, theta_t, f_t, 1.0, float(w_st.ev.g @ w_d[:S.n]))
        if ok:
            if not f_type:
                run.filter_add(theta_w, f_w)
            return Xt, 1.0, "newton"
    if watch[3] >= run.o.watchdog_steps:
        return None
    watch[3] += 1
    return Xt, 1.0, "watchdog"
