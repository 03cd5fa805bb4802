"""The augmented-Lagrangian generalized Newton method of Kaplan & Heegaard 2001 (eq. 14-24).

For the NLP  min f(x)  s.t.  c(x) = 0,  G(x) >= 0  (G: the finite simple bounds of x),

    Lambda(x, lz, lu) = f + lz.c + rz/2 c.c - |lu|^2/(2 ru) + dist^2(lu + ru G, R+)/(2 ru)   (eq. 14-16)

is minimized over x and maximized over (lz, lu). Its gradient E (eq. 17) is

    E_x  = grad f + J^T (lz + rz c) + sum_i min(0, lu_i + ru G_i) grad G_i
    E_lz = c
    E_lu = G_i where lu_i + ru G_i < 0 (active), -lu_i/ru elsewhere,

and Newton's method (eq. 20-22) on E = 0 uses the exact Hessian (eq. 19)

    [ H(x, lz + rz c) + rz J^T J + ru B_A^T B_A   J^T   B_A^T ]
    [ J                                          0      0     ]
    [ B_A                                        0      D     ],  D = diag(-1/ru inactive, 0 active),

with the line search on phi = |E|^2/2 (eq. 23-24). E is piecewise smooth (the min), so this is a
semismooth (generalized) Newton method; it converges quadratically once the active set settles.
Multiplier sign convention: lu <= 0 at the solution; -lu is the usual KKT multiplier of G >= 0.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from .linalg import DELTA_FLOOR, LinearSolver, SingularMatrix, kkt_inertia


@dataclass
class NewtonOptions:
    """Options of the generalized Newton method.

    tol: stop when |E|_inf <= tol (units of the NLP's gradient and constraints).
    r_z: equality augmentation of E (eq. 14); the merit function uses its own penalty >= r_z.
    r_u: inequality augmentation (eq. 14-16). Default 0.01: on the robustness suite r_u = 0.01
    converged on four (problem, guess) pairs where r_u = 1 failed (simplified pedaling from zeros, from
    a 10% perturbation and from the straight line, reaching from a 100% perturbation) and changed no
    run from a good guess (docs/robustness.md).
    globalization: ``"al"`` (default; see :func:`solve_newton`) or ``"none"`` (the paper's plain
    Newton step with the line search on phi = |E|^2/2 only).
    linear_solver: ``"splu"`` or ``"banded"`` for the Newton system.
    armijo: sufficient-decrease constant; min_step: smallest step of the |E|^2 line search before
    the globalization takes over (the plain method fails below 1e-8).
    check_inertia: at convergence, check the inertia of the Newton matrix (a minimum, not a saddle;
    sparse, any size) and, with ``globalization="al"``, leave a saddle along a direction of negative
    curvature (up to ``max_escapes`` times, up to DENSE_ESCAPE_MAX primal unknowns).
    restart: with ``globalization="al"``, when a run fails (line search, divergence, a singular
    matrix) restart it once from its initial guess, multipliers 0, within ``max_iter``, with the
    safeguards of :func:`solve_newton` (6).
    multiplier_box: the safeguarded restart keeps every multiplier in [-multiplier_box,
    multiplier_box] (units of the multipliers: objective units per constraint unit). It must exceed
    the solution's multipliers (the robustness suite's largest: 120, the double-pendulum swing-up);
    on muscle pedaling from a 10% perturbation 100, 300 and 1e3 converged, 10 failed and 1e4 took
    2048 iterations, past the suite's 120 s (docs/robustness.md).
    """

    tol: float = 1e-9
    max_iter: int = 200
    r_z: float = 0.0
    r_u: float = 0.01
    globalization: str = "al"
    linear_solver: str = "splu"
    armijo: float = 1e-4
    min_step: float = 1.0 / 16
    check_inertia: bool = True
    max_escapes: int = 3
    restart: bool = True
    multiplier_box: float = 1e3
    verbose: bool = True


@dataclass
class SolverResult:
    """What a solver returns: the primal x, multipliers, status and the per-iteration history."""

    x: np.ndarray
    lam: np.ndarray
    lam_bounds: np.ndarray
    converged: bool
    status: str
    iterations: int
    history: list = field(default_factory=list)
    wall_time_s: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def residual_history(self):
        return [h["E_inf"] for h in self.history]


class _Saddle:
    """Evaluation of E, of the Newton matrix and of the augmented-Lagrangian merit for one NLP.
    ``rz`` is the current equality augmentation (the globalization may raise it)."""

    def __init__(self, nlp, opts: NewtonOptions):
        self.nlp, self.o = nlp, opts
        self.rz = opts.r_z
        self.ru = opts.r_u
        self.n, self.m = nlp.n, nlp.m
        self.bk, self.bs, self.bb = nlp.bound_rows()
        self.p = len(self.bk)
        self.perm = None  # symmetric order for the inertia counts: set by linear_solver()
        self.box = np.inf  # bound on |multipliers| (the safeguarded restart sets it)

    def linear_solver(self, method="splu"):
        """The :class:`LinearSolver` of this NLP's Newton matrix; its reverse Cuthill-McKee order
        becomes the order of the inertia counts (``perm``), so the solver's correction and every
        saddle check factor in the same order."""
        lin = LinearSolver(self.pattern(), method)
        self.perm = lin.perm
        return lin

    def boxed(self, X):
        """X with its multipliers clipped to [-box, box] (in place)."""
        if self.box < np.inf:
            np.clip(X[self.n:], -self.box, self.box, out=X[self.n:])
        return X

    def split(self, X):
        n, m = self.n, self.m
        return X[:n], X[n:n + m], X[n + m:]

    def evaluate(self, X):
        """E and the pieces needed for the Newton matrix."""
        x, lz, lu = self.split(X)
        nlp, o = self.nlp, self.o
        c = nlp.constraints(x)
        Jv = nlp.jacobian(x)
        J = sp.csr_matrix((Jv, (nlp.jac_rows, nlp.jac_cols)), shape=(self.m, self.n))
        mu = lz + self.rz * c
        G = self.bs * (x[self.bk] - self.bb)
        shifted = lu + self.ru * G
        active = shifted < 0
        Ex = nlp.gradient(x) + J.T @ mu
        np.add.at(Ex, self.bk, np.where(active, shifted, 0.0) * self.bs)
        Elu = np.where(active, G, -lu / self.ru)
        E = np.concatenate([Ex, c, Elu])
        return E, dict(x=x, c=c, J=J, mu=mu, active=active, G=G)

    def merit(self, X):
        """Lambda of eq. 14 at fixed multipliers: the augmented Lagrangian minimized over x."""
        x, lz, lu = self.split(X)
        c = self.nlp.constraints(x)
        G = self.bs * (x[self.bk] - self.bb)
        r = self.ru
        return (self.nlp.objective(x) + lz @ c + 0.5 * self.rz * (c @ c)
                + (np.sum(np.minimum(0.0, lu + r * G) ** 2) - lu @ lu) / (2 * r))

    def primal_block(self, ev):
        """d2 Lambda / dx2 = H(x, lz + rz c) + rz J^T J + r_u B_A^T B_A (sparse, symmetric)."""
        nlp, o, n = self.nlp, self.o, self.n
        Hv = nlp.hessian(ev["x"], ev["mu"], 1.0)
        Hl = sp.coo_matrix((Hv, (nlp.hess_rows, nlp.hess_cols)), shape=(n, n))
        H = Hl + sp.triu(Hl.T, 1)  # hess_* is the lower triangle incl. diagonal
        J = ev["J"]
        if self.rz:
            H = H + self.rz * (J.T @ J)
        ka = self.bk[ev["active"]]
        return (H + sp.coo_matrix((self.ru * np.ones(len(ka)), (ka, ka)), shape=(n, n))).tocsc()

    def matrix(self, ev, P=None, dual_shift=0.0):
        """The Newton matrix (eq. 19) from the primal block P; ``dual_shift`` > 0 puts -dual_shift on
        the diagonal of the multiplier rows (IPOPT's delta_c, for a rank-deficient constraint
        Jacobian)."""
        n, m, p = self.n, self.m, self.p
        P = self.primal_block(ev) if P is None else P
        act = ev["active"]
        B = sp.coo_matrix((np.where(act, self.bs, 0.0), (np.arange(p), self.bk)), shape=(p, n))
        D = sp.diags(np.where(act, 0.0, -1.0 / self.ru) - dual_shift)
        C = sp.diags(np.full(m, -dual_shift)) if dual_shift else None
        return sp.bmat([[P, ev["J"].T, B.T], [ev["J"], C, None], [B, None, D]], format="csc")

    def pattern(self):
        """Structural pattern of the Newton matrix with every bound active (for RCM)."""
        nlp, n, m, p = self.nlp, self.n, self.m, self.p
        H = sp.coo_matrix((np.ones(len(nlp.hess_rows)), (nlp.hess_rows, nlp.hess_cols)), shape=(n, n))
        J = sp.coo_matrix((np.ones(len(nlp.jac_rows)), (nlp.jac_rows, nlp.jac_cols)), shape=(m, n))
        H = H + H.T + sp.eye(n) + J.T @ J
        B = sp.coo_matrix((np.ones(p), (np.arange(p), self.bk)), shape=(p, n))
        return sp.bmat([[H, J.T, B.T], [J, None, None], [B, None, sp.eye(p)]], format="csr")


#: largest primal size for which a saddle point is left along its most negative curvature (dense
#: null space + eigenvalues); larger saddles are detected (sparse inertia) and reported, not left
DENSE_ESCAPE_MAX = 600


def kkt_correct(S, K, delta):
    """True when K + diag(delta I_n, -eps I) has the inertia of a minimum: n positive and m + p
    negative eigenvalues (:func:`~pinped.solvers.linalg.kkt_inertia`; a failed factorization counts
    as wrong inertia). Equivalent to a positive definite reduced Hessian when the active constraint
    Jacobian has full row rank."""
    try:
        pos, neg, zero = kkt_inertia(K, S.n, delta, perm=S.perm)
    except SingularMatrix:
        return False
    return neg == K.shape[0] - S.n and zero == 0


def reduced_hessian_inertia(S, ev, P):
    """(number of negative eigenvalues of the reduced Hessian Z^T P Z, smallest eigenvalue, escape
    matrix): Z is the null space of the equality and active-bound Jacobian, from a dense SVD, so
    only for n <= DENSE_ESCAPE_MAX (None, nan, P above). The escape matrix Z diag(w) Z^T has the
    same negative-curvature directions as the reduced Hessian."""
    if S.n > DENSE_ESCAPE_MAX:
        return None, float("nan"), P
    import scipy.linalg as sla

    ka = S.bk[ev["active"]]
    Bt = sp.coo_matrix((np.ones(len(ka)), (np.arange(len(ka)), ka)), shape=(len(ka), S.n))
    A = sp.vstack([ev["J"], Bt]).tocsr()
    Z = sla.null_space(A.toarray()) if A.shape[0] else np.eye(S.n)
    if Z.shape[1] == 0:
        return 0, 0.0, P
    Hr = Z.T @ (P @ Z)
    w, _ = np.linalg.eigh(0.5 * (Hr + Hr.T))
    scale = max(1.0, float(np.max(np.abs(w), initial=1.0)))
    neg = int(np.sum(w < -1e-9 * scale))
    return neg, float(w[0]), (sp.csr_matrix(Z @ np.diag(w) @ Z.T) if neg else P)


def negative_curvature_direction(M):
    """Unit eigenvector of the most negative eigenvalue of a symmetric (dense-sized) sparse M."""
    w, V = np.linalg.eigh(M.toarray())
    return V[:, 0]


#: r_u / options.r_u after each stall (cyclic); measured on simplified pedaling from poor guesses,
#: r_u = 0.01 converged where 1 and 100 stalled, and 100 where 1 and 0.01 failed
RU_SCHEDULE = (1.0, 100.0, 0.01)
#: a run has stalled when its best |E|_inf has not halved over this many iterations
STALL_WINDOW = 20


def _stalled(history, k, since):
    """True when the best |E|_inf of the last STALL_WINDOW iterations (all after ``since``) is no
    better than half the best before them."""
    if k - since < 2 * STALL_WINDOW:
        return False
    e = [h["E_inf"] for h in history[since:]]
    return min(e[-STALL_WINDOW:]) > 0.5 * min(e[:-STALL_WINDOW])


#: a full paper step that cuts |E|_inf at least this much starts the local phase (no inertia count
#: on the next iteration; the saddle check at convergence still runs)
LOCAL_DECREASE = 0.5


#: below NEAR x max(1, |E_0|_inf) an uncorrected full Newton step is tried even when the inertia
#: asks for a shift (measured: muscle pedaling from the straight line otherwise ended with |E| ~ 1e-5
#: after 300 shifted steps, at a minimum whose reduced Hessian has eigenvalues near zero)
NEAR = 1e-3


#: a merit step shorter than this is retried with a larger shift, up to SHORT_STEP_RETRIES times
SHORT_STEP = 1e-3
SHORT_STEP_RETRIES = 6


#: |E|_inf above DIVERGED x max(1, |E_0|_inf) ends a run as diverged (then the restart, if on)
DIVERGED = 1e8
#: statuses after which :func:`solve_newton` restarts with the safeguards
RESTART_ON = ("line search failed", "diverged", "non-finite", "singular Newton matrix")


def _near_step(S, lin, X, ev, E, K, P, e_inf):
    """(X + d, E, evaluation, delta) of the first full step that halves |E|_inf (LOCAL_DECREASE), or
    None. Tried in order:
    the uncorrected Newton step (K), then the step with the primal block shifted by delta = |E|_inf
    and by sqrt(|E|_inf) (units of E). A shift of the order of |E| perturbs the Newton matrix by
    O(|E|), which keeps the quadratic rate (Levenberg-Marquardt, Yamashita & Fukushima 2001), and
    bounds the step along a nearly singular direction of the reduced Hessian: measured on muscle
    pedaling from the straight line, the uncorrected steps had |d| ~ 1e3 at |E| ~ 1e-4 and raised |E|,
    and the run crept to the iteration cap at |E| = 8.7e-6; with these shifts it converged."""
    n = S.n
    for delta in (0.0,) + tuple(sorted({e_inf, float(np.sqrt(e_inf))})):
        try:
            K_delta = K if delta == 0.0 else S.matrix(ev, P + delta * sp.identity(n, format="csc"))
            Xt = S.boxed(X + lin.factor(K_delta)(-E))
        except SingularMatrix:
            continue
        Et, evt = S.evaluate(Xt)
        if float(np.max(np.abs(Et))) <= LOCAL_DECREASE * e_inf:
            return Xt, Et, evt, delta
    return None


#: Levenberg-Marquardt steps (safeguarded runs after a stall): first shift / scale, its factor on a
#: refused full step, how many raises before a backtracking search at the last shift, smallest shift
LM_START = 1e-4
LM_RAISE = 4.0
LM_RAISES = 8
LM_MIN = 1e-14


def _lm_step(S, lin, X, ev, E, P, lm, rho, o):
    """(X, alpha, rho, shift) of a Levenberg-Marquardt step: the Newton direction with the primal
    block shifted by shift = lm x scale, taken in full when the merit of :func:`_merit_step`
    accepts it, else with the shift raised LM_RAISE-fold, up to LM_RAISES times, then with a
    backtracking search at the last shift; None when that fails too. Unlike a line search along a
    fixed direction, the raised shift bends the step towards steepest descent, as a trust region
    shrinks. Measured on muscle pedaling from a 10% perturbation, at a point where the reduced
    Hessian had six eigenvalues below 2.5e-8 (of up to 729): line-searched steps crept (|E| falling
    4e-5 relative per iteration), these steps followed the valley to a minimum; accepting them on
    |E|^2 instead of the merit near a solution crept again (docs/robustness.md)."""
    scale = _scale(P)
    I = sp.identity(S.n, format="csc")
    for raises in range(LM_RAISES + 1):
        try:
            solve_k = lin.factor(S.matrix(ev, P + lm * scale * I))
            d = solve_k(-E)
        except SingularMatrix:
            lm *= LM_RAISE
            continue
        step = _merit_step(S, X, ev, E, d, rho, o, solve_k, 0.99 if raises < LM_RAISES else 1e-12)
        if step is not None:
            X, alpha, rho = step
            return X, alpha, rho, lm * scale
        lm *= LM_RAISE
    return None


def _scale(P):
    """Size of the primal block (largest |diagonal|, at least 1): the unit of the shifts delta."""
    return max(1.0, float(np.max(np.abs(P.diagonal()), initial=0.0)))


def solve_newton(nlp, x0, lam0=None, lam_bounds0=None, options: NewtonOptions | None = None,
                 callback=None, should_stop=None) -> SolverResult:
    """Run the generalized Newton iteration from x0 (multipliers default to 0).

    Globalization (``options.globalization == "al"``), chosen from measurements on the robustness
    suite (docs/robustness.md, docs/method.md):

    1. *Inertia correction* (as IPOPT's, Waechter & Biegler 2006, sec. 3.1). The Newton matrix must
       have the inertia of a minimum, n positive and m + p negative eigenvalues (reduced Hessian
       positive definite); |E|^2 alone cannot tell a minimum from a saddle or a maximum. The inertia
       is counted from a sparse LDL^T (:func:`~pinped.solvers.linalg.kkt_inertia`); while it is
       wrong, delta I is added to the primal block (delta from a third of the last one, or 1e-4 x
       scale, grown x8, x100 the first time). Skipped in the *local phase* (the previous step was a
       full paper step that cut |E|_inf by LOCAL_DECREASE), so the quadratic finish is the paper's.
    2. *Paper step* when no correction was needed: the Newton step on E (eq. 20-22) with the line
       search on phi = |E|^2/2 (eq. 23-24), backtracking down to ``min_step``. From good guesses this
       is the whole method.
    3. *Merit step* for a corrected direction, or when the phi search fails: an Armijo line search
       along the direction on the augmented Lagrangian (eq. 14) at the multipliers the full step
       reaches, its penalty rho raised until the direction descends (:func:`_merit_step`). Measured
       on the double-pendulum swing-up from the straight line: phi steps along corrected directions,
       a quadratic-penalty merit, and an l1 merit each stalled at 101 nodes; this combination converged
       at 21, 51 and 101 (docs/robustness.md).
    4. *Saddle check* at convergence (``check_inertia``): the inertia of the Newton matrix at the
       final point (sparse, any size). At a saddle of up to DENSE_ESCAPE_MAX primal unknowns, leave
       along the direction of most negative curvature (the sign that lowers the merit), with the
       shift delta >= 2|lambda_min| kept on every step (it makes the saddle repel) and halved after
       each full step; up to ``max_escapes``. A run that ends at a saddle reports
       ``converged = False`` with status "saddle point ...".
    5. *Near a solution* (|E|_inf <= NEAR max(1, |E_0|_inf)) the uncorrected full step is tried
       first, then the full step with the primal block shifted by |E|_inf and by sqrt(|E|_inf)
       (:func:`_near_step`); one that halves |E|_inf is taken and starts the local phase.
    6. *Safeguarded restart* (``restart``): a run that fails after iteration 0 (failed line search,
       divergence past DIVERGED x max(1, |E_0|_inf), a singular matrix) is restarted once from its
       initial guess, multipliers 0, with two safeguards: every multiplier is kept in
       [-multiplier_box, multiplier_box] (in the merit and after every step; the safeguarded
       augmented Lagrangian of Birgin & Martinez 2014, against the multiplier run-away that makes
       these runs diverge), and a stall (:func:`_stalled`) switches the run to Levenberg-Marquardt
       steps (:func:`_lm_step`) instead of the r_u continuation; near a solution the full steps of
       (5) still come first. The iterations of both runs count against ``max_iter``, and
       ``info["restart"]`` says what happened. Measured: muscle pedaling from a 10% perturbation
       diverged before and after the restart of the previous solver (a restart from the initial
       guess made feasible by Gauss-Newton on c); with the box alone it crept at |E| ~ 1e-5 for
       thousands of iterations along a nearly singular valley of the reduced Hessian; with both it
       converges (docs/robustness.md).

    ``callback(record)`` is called after every iteration with the history record (dict: iter, E_inf,
    phi, step, kind, delta, time_s). ``should_stop()`` returning True ends the run cleanly (Ctrl-C).
    """
    o = options or NewtonOptions()
    if o.globalization not in ("al", "none"):
        raise ValueError(f"globalization '{o.globalization}': expected 'al' or 'none'")
    t0 = time.perf_counter()
    res = _run(nlp, x0, lam0, lam_bounds0, o, callback, should_stop)
    failed = res.iterations and res.status.startswith(RESTART_ON)
    if not (o.globalization == "al" and o.restart and failed):
        return res
    used = res.iterations
    if used >= o.max_iter:
        res.info["restart"] = dict(after=res.status, restarted=False)
        return res

    def shifted(rec):
        rec["iter"] += used
        if callback:
            callback(rec)

    res2 = _run(nlp, x0, None, None, replace(o, max_iter=o.max_iter - used), shifted, should_stop,
                safeguarded=True)
    res2.iterations += used
    res2.history = res.history + res2.history
    res2.wall_time_s = time.perf_counter() - t0
    res2.info["restart"] = dict(after=res.status, restarted=True, iteration=used,
                                lm_from=res2.info.pop("lm_from", None))
    res2.status = (f"{res2.status} (of the safeguarded run restarted at iteration {used} from the initial "
                   f"guess, after: {res.status})")
    return res2


def _run(nlp, x0, lam0, lam_bounds0, o: NewtonOptions, callback, should_stop,
         safeguarded=False) -> SolverResult:
    """One run of the iteration of :func:`solve_newton`; ``safeguarded``: the restart's run
    (multipliers boxed, Levenberg-Marquardt steps after a stall)."""
    t0 = time.perf_counter()
    S = _Saddle(nlp, o)
    if safeguarded:
        S.box = o.multiplier_box
    X = np.concatenate([np.asarray(x0, float),
                        np.zeros(S.m) if lam0 is None else np.asarray(lam0, float),
                        np.zeros(S.p) if lam_bounds0 is None else np.asarray(lam_bounds0, float)])
    lin = S.linear_solver(o.linear_solver)
    info = dict(unknowns=len(X), primal_unknowns=S.n, bandwidth_natural=lin.bandwidth_natural,
                bandwidth_rcm=lin.bandwidth_rcm, linear_solver=o.linear_solver, globalization=o.globalization,
                steps={"newton": 0, "merit": 0, "escape": 0, "corrected": 0, "lm": 0})
    if o.verbose:
        print(f"Newton matrix {len(X)} x {len(X)}: half-bandwidth {max(lin.bandwidth_natural)} natural, "
              f"{max(lin.bandwidth_rcm)} after reverse Cuthill-McKee ({o.linear_solver})")
    history = []
    n = S.n
    I = sp.identity(n, format="csc")

    def done(converged, status, k, saddle_check=None):
        """``saddle_check``: dict of the inertia check at this point, stored in info."""
        x, lz, lu = S.split(X)
        if saddle_check:
            info.update(saddle_check)
        return SolverResult(x.copy(), lz.copy(), lu.copy(), converged, status, k, history,
                            time.perf_counter() - t0, info)

    def record(k, E, phi, alpha, kind, delta=0.0):
        rec = dict(iter=k, E_inf=float(np.max(np.abs(E), initial=0.0)), phi=phi, step=alpha, kind=kind,
                   delta=delta, time_s=time.perf_counter() - t0)
        history.append(rec)
        if callback:
            callback(rec)

    E, ev = S.evaluate(X)
    e_start = float(np.max(np.abs(E), initial=0.0))
    escapes = 0
    stalls, stall_since = 0, 0  # r_u changes so far; iteration of the last one
    delta_last, delta_floor = 0.0, 0.0  # last inertia shift; saddle-repelling shift after an escape
    local = False  # the previous step was a full paper step that cut |E| by LOCAL_DECREASE
    rho = 1.0  # penalty of the merit
    lm = None  # Levenberg-Marquardt shift / scale once a safeguarded run has stalled, else None
    min_step = 1e-8 if o.globalization == "none" else o.min_step
    for k in range(o.max_iter + 1):
        e_inf = float(np.max(np.abs(E), initial=0.0))
        phi = 0.5 * float(E @ E)
        if k == 0:
            record(0, E, phi, 0.0, "start")
        if not np.isfinite(phi):
            return done(False, f"non-finite values at iteration {k}{_first_non_finite(S, E)}", k)
        if o.globalization == "al" and e_inf > DIVERGED * max(1.0, e_start):
            return done(False, f"diverged at iteration {k}: |E|_inf = {e_inf:.2e}", k)
        if e_inf <= o.tol:
            if not o.check_inertia:
                return done(True, f"converged: |E|_inf = {e_inf:.2e} <= tol {o.tol:.0e} after {k} iterations", k)
            P = S.primal_block(ev)
            check = saddle_check(S, ev, P)
            if (check["saddle"] and o.globalization == "al" and escapes < o.max_escapes and k < o.max_iter
                    and n <= DENSE_ESCAPE_MAX):
                _, wmin, M = reduced_hessian_inertia(S, ev, P)
                X, E, ev, alpha = _escape(S, X, M)
                escapes += 1
                info["steps"]["escape"] += 1
                delta_floor = max(2.0 * abs(wmin), 4.0 * delta_floor)
                local = False
                record(k + 1, E, 0.5 * float(E @ E), alpha, "escape")
                continue
            if check["saddle"]:
                return done(False, f"saddle point at iteration {k}: the Newton matrix has inertia "
                                   f"{check['inertia']}, not ({n}, {len(X) - n}, 0) (after {escapes} "
                                   "escape(s))", k, check)
            return done(True, f"converged: |E|_inf = {e_inf:.2e} <= tol {o.tol:.0e} after {k} iterations", k,
                        check)
        if k == o.max_iter:
            return done(False, f"maximum iterations ({o.max_iter}) reached with |E|_inf = {e_inf:.2e}", k)
        if should_stop and should_stop():
            return done(False, f"interrupted at iteration {k} with |E|_inf = {e_inf:.2e}", k)
        if o.globalization == "al" and lm is None and _stalled(history, k, since=stall_since):
            if safeguarded:
                lm = LM_START
                info["lm_from"] = k
            else:  # automatic continuation: the next inequality augmentation r_u of the schedule
                stalls += 1
                S.ru = o.r_u * RU_SCHEDULE[stalls % len(RU_SCHEDULE)]
                stall_since, delta_last, rho = k, 0.0, 1.0
                E, ev = S.evaluate(X)
                info["r_u_changes"] = stalls
        P = S.primal_block(ev)
        K = S.matrix(ev, P)
        delta = 0.0
        if lm is not None:
            near = _near_step(S, lin, X, ev, E, K, P, e_inf) if e_inf <= NEAR * max(1.0, e_start) else None
            if near is not None:
                X, E, ev, shift = near
                info["steps"]["newton"] += 1
                record(k + 1, E, 0.5 * float(E @ E), 1.0, "newton", shift)
                continue
            step = _lm_step(S, lin, X, ev, E, P, lm, rho, o)
            if step is None:
                return done(False, f"line search failed at iteration {k + 1} (Levenberg-Marquardt step, "
                                   f"phi = {phi:.3e})", k)
            X, alpha, rho, shift = step
            E, ev = S.evaluate(X)
            info["steps"]["lm"] += 1
            record(k + 1, E, 0.5 * float(E @ E), alpha, "lm", shift)
            # a full step lowers the shift (as a trust region grows), to O(|E|) near a solution
            if alpha == 1.0:
                shift = min(shift / 3.0, float(np.max(np.abs(E), initial=0.0)))
            lm = max(shift / _scale(P), LM_MIN)
            continue
        if o.globalization == "al" and not local:
            delta = _inertia_shift(S, K, _scale(P), delta_last, delta_floor)
            if delta is None:
                return done(False, f"singular Newton matrix at iteration {k + 1} (no inertia correction "
                                   "worked)", k)
            if delta > delta_floor:
                delta_last = delta
            if delta:
                info["steps"]["corrected"] += 1
        d = None
        dual_shift = 0.0
        for _ in range(12 if o.globalization == "al" else 1):  # a singular LU: shift both blocks
            try:
                solve_k = lin.factor(S.matrix(ev, P + delta * I, dual_shift) if delta or dual_shift else K)
                d = solve_k(-E)
                break
            except SingularMatrix as err:
                error = err
                delta = max(10.0 * delta, 1e-4 * _scale(P))
                dual_shift = 1e-8 if not dual_shift else 10.0 * dual_shift
        if d is None:
            return done(False, f"singular Newton matrix at iteration {k + 1} ({error})", k)
        if delta and e_inf <= NEAR * max(1.0, e_start):
            # near a solution whose reduced Hessian is only semidefinite the inertia shift would cost
            # the quadratic finish: take a full step, uncorrected or shifted by O(|E|), when it halves
            # |E| (the saddle check at convergence still tells a minimum from a saddle)
            near = _near_step(S, lin, X, ev, E, K, P, e_inf)
            if near is not None:
                X, E, ev, shift = near
                local = True
                info["steps"]["newton"] += 1
                record(k + 1, E, 0.5 * float(E @ E), 1.0, "newton", shift)
                continue
        # the paper's line search on phi = |E|^2/2
        alpha = 1.0
        Xt = None
        while alpha >= min_step and not delta:  # a corrected direction goes to the merit search
            Xt = S.boxed(X + alpha * d)
            Et, evt = S.evaluate(Xt)
            phit = 0.5 * float(Et @ Et)
            if np.isfinite(phit) and phit <= (1.0 - 2.0 * o.armijo * alpha) * phi:
                break
            alpha *= 0.5
            Xt = None
        if Xt is not None:
            local = alpha == 1.0 and not delta and float(np.max(np.abs(Et))) <= LOCAL_DECREASE * e_inf
            X, E, ev = Xt, Et, evt
            info["steps"]["newton"] += 1
            delta_floor = 0.5 * delta_floor if alpha == 1.0 and delta_floor > 1e-8 else (
                delta_floor if alpha < 1.0 else 0.0)
            record(k + 1, E, phit, alpha, "newton", delta)
            continue
        if o.globalization == "none":
            return done(False, f"line search failed at iteration {k + 1} (phi = {phi:.3e})", k)
        local = False
        # merit step; when it would be shorter than SHORT_STEP the shift is raised (x10, from 1e-4
        # scale: a more gradient-like, shorter direction, as a trust region shrinks) and retried
        for retry in range(SHORT_STEP_RETRIES + 1):
            last = retry == SHORT_STEP_RETRIES
            step = _merit_step(S, X, ev, E, d, rho, o, solve_k, 1e-12 if last else SHORT_STEP)
            if step is not None or last:
                break
            delta = max(10.0 * delta, 1e-4 * _scale(P))
            try:
                solve_k = lin.factor(S.matrix(ev, P + delta * I, dual_shift))
                d = solve_k(-E)
            except SingularMatrix:
                continue
        if step is None:
            return done(False, f"line search failed at iteration {k + 1} (merit step, phi = {phi:.3e})", k)
        X, alpha, rho = step
        E, ev = S.evaluate(X)
        if alpha == 1.0:
            delta_floor = 0.5 * delta_floor if delta_floor > 1e-8 else 0.0
        info["steps"]["merit"] += 1
        record(k + 1, E, 0.5 * float(E @ E), alpha, "merit", delta)
    raise AssertionError("unreachable")


def _first_non_finite(S, E):
    """': <what>' for the first non-finite constraint in E, else the first non-finite gradient row,
    as the NLP names them (``constraint_name``, ``variable_name``)."""
    n, m = S.n, S.m
    bad_c = np.flatnonzero(~np.isfinite(E[n:n + m]))
    if len(bad_c):
        return f": the constraint {S.nlp.constraint_name(bad_c[0])}"
    bad_x = np.flatnonzero(~np.isfinite(E[:n]))
    return f": the gradient with respect to {S.nlp.variable_name(bad_x[0])}" if len(bad_x) else ""


def _inertia_shift(S, K, scale, delta_last, delta_floor, max_trials=40):
    """Smallest tried shift delta >= delta_floor with which K + delta I_n has the inertia of a
    minimum (IPOPT's rule: try delta_floor (0 by default), then delta_last/3 or 1e-4 scale, then x8
    (x100 when there is no last shift)); None if none of max_trials worked."""
    if kkt_correct(S, K, delta_floor):
        return delta_floor
    delta = max(delta_last / 3.0, delta_floor, DELTA_FLOOR * scale) if delta_last else max(1e-4 * scale, delta_floor)
    grow = 8.0 if delta_last else 100.0
    for _ in range(max_trials):
        if kkt_correct(S, K, delta):
            return delta
        delta *= grow
    return None


def saddle_check(S, ev, P):
    """Inertia of the Newton matrix at a stationary point (sparse LDL^T, any size): a saddle when
    the shifted matrix K + DELTA_FLOOR scale I_n has more than m + p negative eigenvalues."""
    K = S.matrix(ev, P)
    for shift in (DELTA_FLOOR, 100 * DELTA_FLOOR):
        try:
            inertia = kkt_inertia(K, S.n, shift * _scale(P), perm=S.perm)
            break
        except SingularMatrix:
            inertia = None
    if inertia is None:
        return dict(inertia=None, saddle=False, inertia_status="factorization failed: not checked")
    return dict(inertia=inertia, saddle=inertia[1] > K.shape[0] - S.n,
                inertia_status="checked (sparse LDL^T inertia)")


def _merit_step(S, X, ev, E, d, rho, o, solve_k=None, alpha_min=1e-12):
    """Armijo line search along the Newton direction d on the augmented Lagrangian
    M(x) = f + lam.c + rho/2 |c|^2 + (|min(0, lu + r_u G)|^2 - |lu|^2)/(2 r_u)   (eq. 14)
    at the multipliers the full step reaches (lam, lu fixed during the search), rho raised until dx is a
    descent direction; where it is not (feasible, no curvature) a steepest-descent step on M. When the
    full step is rejected, a second-order correction is tried first (Nocedal & Wright 2006, sec. 18.3:
    p with J p = -c(x + dx) from the same factorization ``solve_k``; against the Maratos effect of the
    curved closure constraints). The multipliers move with the step. Returns (X, alpha, rho), or None
    when no step >= alpha_min is accepted."""
    n, m = S.n, S.m
    x = X[:n]
    dx = d[:n]
    nlp = S.nlp
    c = ev["c"]
    lam = np.clip(X[n:n + m] + d[n:n + m] + S.rz * c, -S.box, S.box)
    lu = np.clip(X[n + m:] + d[n + m:], -S.box, S.box)
    r = S.ru

    def parts(xx):
        cc = nlp.constraints(xx)
        GG = S.bs * (xx[S.bk] - S.bb)
        return cc, GG, np.minimum(0.0, lu + r * GG)

    cc, GG, sh = parts(x)
    g = nlp.gradient(x) + ev["J"].T @ lam
    np.add.at(g, S.bk, sh * S.bs)
    base = float(g @ dx)
    viol = float(c @ c)
    if viol > 0:  # d/dalpha of rho/2 |c|^2 is -rho |c|^2 (J dx = -c)
        rho = max(rho, 2.0 * max(base, 0.0) / viol + 1.0)
    slope = base - rho * viol
    if slope >= 0:
        d = np.concatenate([-g, np.zeros(len(d) - n)])
        dx = d[:n]
        slope = -float(g @ g)

    def merit(xx):
        cc, GG, sh = parts(xx)
        return nlp.objective(xx) + lam @ cc + 0.5 * rho * float(cc @ cc) + float(sh @ sh - lu @ lu) / (2 * r)

    m0 = merit(x)
    alpha = 1.0
    while alpha >= alpha_min:
        mt = merit(x + alpha * dx)
        if np.isfinite(mt) and mt <= m0 + o.armijo * alpha * slope:
            return S.boxed(X + alpha * d), alpha, rho
        if alpha == 1.0 and solve_k is not None and m:  # second-order correction of the full step
            rhs = np.zeros(len(d))
            rhs[n:n + m] = -nlp.constraints(x + dx)
            try:
                p = solve_k(rhs)[:n]
            except SingularMatrix:
                p = None
            if p is not None:
                ms = merit(x + dx + p)
                if np.isfinite(ms) and ms <= m0 + o.armijo * slope:
                    Xs = X + d
                    Xs[:n] += p
                    return S.boxed(Xs), 1.0, rho
        alpha *= 0.5
    return None


def _escape(S, X, M):
    """Step from a saddle along the direction of most negative curvature of M (both signs tried,
    the one that lowers Lambda more kept)."""
    n = S.n
    v = negative_curvature_direction(M)
    v = v / max(np.max(np.abs(v)), 1e-300)
    m0 = S.merit(X)
    best = None
    for alpha in (1.0, 0.5, 0.25, 0.1, 0.05, 0.01):
        for sgn in (1.0, -1.0):
            Xt = X.copy()
            Xt[:n] += sgn * alpha * v
            mt = S.merit(Xt)
            if np.isfinite(mt) and (best is None or mt < best[0]):
                best = (mt, Xt, alpha)
        if best is not None and best[0] < m0:
            break
    if best is None:  # every trial point non-finite: stay (the caller then reports the saddle)
        best = (m0, X, 0.0)
    Xt = best[1]
    E, ev = S.evaluate(Xt)
    return Xt, E, ev, best[2]
