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
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .linalg import LinearSolver, SingularMatrix, symmetric_inertia


@dataclass
class NewtonOptions:
    """Options of the generalized Newton method.

    tol: stop when |E|_inf <= tol (units of the NLP's gradient and constraints).
    r_z: equality augmentation of E (eq. 14); the merit function uses its own penalty >= r_z.
    r_u: inequality augmentation (eq. 14-16).
    globalization: ``"al"`` (default; see :func:`solve_newton`) or ``"none"`` (the paper's plain
    Newton step with the line search on phi = |E|^2/2 only).
    linear_solver: ``"splu"`` or ``"banded"`` for the Newton system.
    armijo: sufficient-decrease constant; min_step: smallest step of the |E|^2 line search before
    the globalization takes over (the plain method fails below 1e-8).
    check_inertia: at convergence, check that the point is a minimum (not a saddle) and leave it
    along a direction of negative curvature if not (up to ``max_escapes`` times).
    """

    tol: float = 1e-9
    max_iter: int = 200
    r_z: float = 0.0
    r_u: float = 1.0
    globalization: str = "al"
    linear_solver: str = "splu"
    armijo: float = 1e-4
    min_step: float = 1.0 / 16
    check_inertia: bool = True
    max_escapes: int = 3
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
        self.n, self.m = nlp.n, nlp.m
        self.bk, self.bs, self.bb = nlp.bound_rows()
        self.p = len(self.bk)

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
        shifted = lu + o.r_u * G
        active = shifted < 0
        Ex = nlp.gradient(x) + J.T @ mu
        np.add.at(Ex, self.bk, np.where(active, shifted, 0.0) * self.bs)
        Elu = np.where(active, G, -lu / o.r_u)
        E = np.concatenate([Ex, c, Elu])
        return E, dict(x=x, c=c, J=J, mu=mu, active=active, G=G)

    def merit(self, X):
        """Lambda of eq. 14 at fixed multipliers: the augmented Lagrangian minimized over x."""
        x, lz, lu = self.split(X)
        c = self.nlp.constraints(x)
        G = self.bs * (x[self.bk] - self.bb)
        r = self.o.r_u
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
        return (H + sp.coo_matrix((o.r_u * np.ones(len(ka)), (ka, ka)), shape=(n, n))).tocsc()

    def matrix(self, ev, P=None):
        """The Newton matrix (eq. 19) from the primal block P."""
        o, n, p = self.o, self.n, self.p
        P = self.primal_block(ev) if P is None else P
        act = ev["active"]
        B = sp.coo_matrix((np.where(act, self.bs, 0.0), (np.arange(p), self.bk)), shape=(p, n))
        D = sp.diags(np.where(act, 0.0, -1.0 / o.r_u))
        return sp.bmat([[P, ev["J"].T, B.T], [ev["J"], None, None], [B, None, D]], format="csc")

    def pattern(self):
        """Structural pattern of the Newton matrix with every bound active (for RCM)."""
        nlp, n, m, p = self.nlp, self.n, self.m, self.p
        H = sp.coo_matrix((np.ones(len(nlp.hess_rows)), (nlp.hess_rows, nlp.hess_cols)), shape=(n, n))
        J = sp.coo_matrix((np.ones(len(nlp.jac_rows)), (nlp.jac_rows, nlp.jac_cols)), shape=(m, n))
        H = H + H.T + sp.eye(n) + J.T @ J
        B = sp.coo_matrix((np.ones(p), (np.arange(p), self.bk)), shape=(p, n))
        return sp.bmat([[H, J.T, B.T], [J, None, None], [B, None, sp.eye(p)]], format="csr")


#: largest primal size whose reduced Hessian is checked (dense null space + eigenvalues)
DENSE_INERTIA_MAX = 600


def reduced_hessian_inertia(S, ev, P):
    """Number of non-positive eigenvalues of the reduced Hessian Z^T P Z (Z: null space of the
    equality and active-bound Jacobian), and a matrix whose negative curvature shows a saddle.

    Up to DENSE_INERTIA_MAX unknowns: Z from a dense SVD, exact eigenvalues. Larger problems are not
    checked (None): Debreu's lemma (P + rho A^T A positive definite for rho large enough, inertia
    from a symmetric-mode sparse LU) was tried and gave false saddles on simplified pedaling at 301
    nodes (rho = 1e3 x scale too small there, larger rho drowns the small curvatures in rounding)."""
    J = ev["J"]
    ka = S.bk[ev["active"]]
    Bt = sp.coo_matrix((np.ones(len(ka)), (np.arange(len(ka)), ka)), shape=(len(ka), S.n))
    A = sp.vstack([J, Bt]).tocsr()
    if S.n <= DENSE_INERTIA_MAX:
        import scipy.linalg as sla

        Z = sla.null_space(A.toarray()) if A.shape[0] else np.eye(S.n)
        if Z.shape[1] == 0:
            return 0, P, 0.0
        Hr = Z.T @ (P @ Z)
        w, V = np.linalg.eigh(0.5 * (Hr + Hr.T))
        scale = max(1.0, float(np.max(np.abs(w), initial=1.0)))
        neg = int(np.sum(w < -1e-9 * scale))
        # a matrix with the same negative-curvature direction, for the escape step
        return neg, (sp.csr_matrix(Z @ np.diag(w) @ Z.T) if neg else P), float(w[0])
    return None, P, float("nan")


def negative_curvature_direction(M):
    """Unit eigenvector of the most negative eigenvalue of a symmetric (dense-sized) sparse M."""
    w, V = np.linalg.eigh(M.toarray())
    return V[:, 0]


def solve_newton(nlp, x0, lam0=None, lam_bounds0=None, options: NewtonOptions | None = None,
                 callback=None, should_stop=None) -> SolverResult:
    """Run the generalized Newton iteration from x0 (multipliers default to 0).

    Globalization (``options.globalization == "al"``), chosen from measurements on the robustness
    suite (docs/method.md):

    1. *Paper step first.* The full Newton step on E (eq. 20-22) with the line search on
       phi = |E|^2/2 (eq. 23-24), backtracking down to ``min_step``: from good guesses this is the
       whole method, and its quadratic finish is untouched.
    2. *Inertia correction, inertia-free,* when that line search fails. The Newton matrix should have
       the inertia of a minimum (reduced Hessian positive definite). Without a symmetric-indefinite
       sparse factorization that reports inertia (scipy has none), the curvature test of Chiang &
       Zavala (2016) is used: the primal step must satisfy dx.P dx >= 1e-8 scale |dx|^2; while it
       fails, delta I is added to the primal block (delta = 1e-6 scale, x10).
    3. *Merit step* with that direction: an Armijo line search
       on the penalty merit f + rho/2 (|c|^2 + |bound violation|^2), rho raised until the direction
       is a descent direction (|E|^2 alone cannot tell a minimum from a saddle or a maximum; a merit
       that is minimized can).
    4. *Saddle check* at convergence (``check_inertia``): the reduced Hessian must be positive
       definite. At a saddle, leave along the direction of most negative curvature (the sign that
       lowers the merit), then take merit steps regularized by delta >= 2|lambda_min| (with it the
       saddle repels; plain Newton is attracted by a saddle as much as by a minimum) until, checked
       every 5 steps, the reduced Hessian is positive definite at the current point; then plain
       Newton again. Up to ``max_escapes``; a run that still ends at a saddle reports
       ``converged = False`` with status "saddle point ...".

    ``callback(record)`` is called after every iteration with the history record (dict: iter, E_inf,
    phi, step, kind, delta, time_s). ``should_stop()`` returning True ends the run cleanly (Ctrl-C).
    """
    o = options or NewtonOptions()
    if o.globalization not in ("al", "none"):
        raise ValueError(f"globalization '{o.globalization}': expected 'al' or 'none'")
    t0 = time.perf_counter()
    S = _Saddle(nlp, o)
    X = np.concatenate([np.asarray(x0, float),
                        np.zeros(S.m) if lam0 is None else np.asarray(lam0, float),
                        np.zeros(S.p) if lam_bounds0 is None else np.asarray(lam_bounds0, float)])
    lin = LinearSolver(S.pattern(), o.linear_solver)
    info = dict(unknowns=len(X), primal_unknowns=S.n, bandwidth_natural=lin.bandwidth_natural,
                bandwidth_rcm=lin.bandwidth_rcm, linear_solver=o.linear_solver, globalization=o.globalization,
                steps={"newton": 0, "merit": 0, "escape": 0, "corrected": 0})
    if o.verbose:
        print(f"Newton matrix {len(X)} x {len(X)}: half-bandwidth {max(lin.bandwidth_natural)} natural, "
              f"{max(lin.bandwidth_rcm)} after reverse Cuthill-McKee ({o.linear_solver})")
    history = []
    n = S.n
    I = sp.identity(n, format="csc")

    def done(converged, status, k, ev=None, inertia=None):
        """``inertia``: (negative count, smallest eigenvalue) already computed at this point."""
        x, lz, lu = S.split(X)
        if converged and ev is not None and o.check_inertia:
            neg, wmin = inertia or reduced_hessian_inertia(S, ev, S.primal_block(ev))[::2]
            info["reduced_hessian_negative"] = neg
            info["reduced_hessian_min_eig"] = wmin
        return SolverResult(x.copy(), lz.copy(), lu.copy(), converged, status, k, history,
                            time.perf_counter() - t0, info)

    def record(k, E, phi, alpha, kind, delta=0.0):
        rec = dict(iter=k, E_inf=float(np.max(np.abs(E), initial=0.0)), phi=phi, step=alpha, kind=kind,
                   delta=delta, time_s=time.perf_counter() - t0)
        history.append(rec)
        if callback:
            callback(rec)

    E, ev = S.evaluate(X)
    escapes = 0
    guarded, delta_floor = 0, 0.0  # merit steps left before the next convexity check; saddle-repelling delta
    rho = 1.0
    min_step = 1e-8 if o.globalization == "none" else o.min_step
    for k in range(o.max_iter + 1):
        e_inf = float(np.max(np.abs(E), initial=0.0))
        phi = 0.5 * float(E @ E)
        if k == 0:
            record(0, E, phi, 0.0, "start")
        if not np.isfinite(phi):
            return done(False, f"non-finite values at iteration {k}", k)
        if e_inf <= o.tol:
            inertia = None
            if o.globalization == "al" and o.check_inertia and k < o.max_iter:
                neg, M, wmin = reduced_hessian_inertia(S, ev, S.primal_block(ev))
                if neg and escapes < o.max_escapes:  # a saddle point: leave it along negative curvature
                    X, E, ev, alpha = _escape(S, X, M)
                    escapes += 1
                    info["steps"]["escape"] += 1
                    guarded, delta_floor = 5, max(2.0 * abs(wmin), 4.0 * delta_floor)
                    record(k + 1, E, 0.5 * float(E @ E), alpha, "escape")
                    continue
                if neg:
                    return done(False, f"saddle point at iteration {k}: the reduced Hessian has {neg} negative "
                                       f"eigenvalue(s) (smallest {wmin:.3e}) after {escapes} escape(s)", k)
                inertia = (neg, wmin)
            return done(True, f"converged: |E|_inf = {e_inf:.2e} <= tol {o.tol:.0e} after {k} iterations", k, ev,
                        inertia)
        if k == o.max_iter:
            return done(False, f"maximum iterations ({o.max_iter}) reached with |E|_inf = {e_inf:.2e}", k)
        if should_stop and should_stop():
            return done(False, f"interrupted at iteration {k} with |E|_inf = {e_inf:.2e}", k)
        P = S.primal_block(ev)
        if guarded == 0 and delta_floor:  # left a saddle: is the current point in a convex region?
            neg, _, _ = reduced_hessian_inertia(S, ev, P)
            guarded, delta_floor = (0, 0.0) if neg == 0 else (5, delta_floor)
        # the paper's step: full Newton on E, line search on phi = |E|^2/2
        d = None
        if not guarded:
            try:
                d = lin.solve(S.matrix(ev, P), -E)
            except SingularMatrix as err:
                if o.globalization == "none":
                    return done(False, f"singular Newton matrix at iteration {k + 1} ({err})", k)
        alpha = 1.0
        Xt = None
        while d is not None and alpha >= min_step:
            Xt = X + alpha * d
            Et, evt = S.evaluate(Xt)
            phit = 0.5 * float(Et @ Et)
            if np.isfinite(phit) and phit <= (1.0 - 2.0 * o.armijo * alpha) * phi:
                break
            alpha *= 0.5
            Xt = None
        if Xt is not None:
            X, E, ev = Xt, Et, evt
            info["steps"]["newton"] += 1
            record(k + 1, E, phit, alpha, "newton")
            continue
        if o.globalization == "none":
            return done(False, f"line search failed at iteration {k + 1} (phi = {phi:.3e})", k)
        # globalized step: inertia-free curvature test and correction, then the merit line search;
        # after a saddle, delta >= 2|lambda_min| makes it a repelling point of the iteration
        delta = delta_floor if guarded else 0.0
        scale = max(1e-8, float(np.max(np.abs(P.diagonal()), initial=1.0)))
        for _ in range(30):
            Pd = P + delta * I if delta else P
            try:
                d = lin.solve(S.matrix(ev, Pd), -E)
            except SingularMatrix:
                d = None
            # Chiang & Zavala (2016): the primal step must see positive curvature
            if d is not None and float(d[:n] @ (Pd @ d[:n])) >= 1e-8 * scale * float(d[:n] @ d[:n]):
                break
            delta = 1e-6 * scale if delta == 0.0 else 10.0 * delta
        else:
            return done(False, f"singular Newton matrix at iteration {k + 1} (no inertia correction worked)", k)
        if delta:
            info["steps"]["corrected"] += 1
        step = _merit_step(S, X, ev, E, d, rho, o)
        if step is None:
            return done(False, f"line search failed at iteration {k + 1} (merit step, phi = {phi:.3e})", k)
        X, alpha, rho = step
        E, ev = S.evaluate(X)
        guarded = max(guarded - 1, 0)
        info["steps"]["merit"] += 1
        record(k + 1, E, 0.5 * float(E @ E), alpha, "merit", delta)
    raise AssertionError("unreachable")


def _merit_step(S, X, ev, E, d, rho, o):
    """Armijo line search along the primal part of the Newton direction d on the penalty merit
    M(x) = f + rho/2 (|c|^2 + |min(0, G)|^2), bounded below when f is (multiplier-free, so a wild
    multiplier estimate cannot make it decrease along a diverging path); rho is raised until dx is a
    descent direction. The multipliers move with the same step. Returns (X, alpha, rho) or None."""
    n = S.n
    x = X[:n]
    dx = d[:n]
    nlp = S.nlp
    c = ev["c"]
    Gm = np.minimum(0.0, ev["G"])
    g = nlp.gradient(x)
    viol = float(c @ c + Gm @ Gm)
    base = float(g @ dx)
    # d/dalpha of rho/2 |c|^2 is -rho |c|^2 (J dx = -c); of the bound term about -rho |G_viol|^2
    if viol > 0:
        rho = max(rho, 2.0 * max(base, 0.0) / viol + 1.0)
    slope = base - rho * viol
    if slope >= 0:  # no descent along the Newton direction (feasible, no curvature): gradient step
        d = np.concatenate([-g, np.zeros(len(d) - n)])
        dx = d[:n]
        slope = -float(g @ g)

    def merit(xx):
        cc = nlp.constraints(xx)
        GG = np.minimum(0.0, S.bs * (xx[S.bk] - S.bb))
        return nlp.objective(xx) + 0.5 * rho * float(cc @ cc + GG @ GG)

    m0 = merit(x)
    alpha = 1.0
    while alpha > 1e-12:
        mt = merit(x + alpha * dx)
        if np.isfinite(mt) and mt <= m0 + o.armijo * alpha * slope:
            return X + alpha * d, alpha, rho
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
