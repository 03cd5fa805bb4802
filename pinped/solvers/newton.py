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

from .linalg import LinearSolver, SingularMatrix


@dataclass
class NewtonOptions:
    """tol: stop when |E|_inf <= tol (units of the NLP's gradient and constraints);
    r_z, r_u: augmentation parameters of eq. 14; linear_solver: 'splu' or 'banded';
    armijo: sufficient decrease c1 in phi(alpha) <= (1 - 2 c1 alpha) phi(0); min_step."""

    tol: float = 1e-9
    max_iter: int = 100
    r_z: float = 0.0
    r_u: float = 1.0
    linear_solver: str = "splu"
    armijo: float = 1e-4
    min_step: float = 1e-8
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
    """Evaluation of E and of the Newton matrix for one NLP."""

    def __init__(self, nlp, opts: NewtonOptions):
        self.nlp, self.o = nlp, opts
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
        mu = lz + o.r_z * c
        G = self.bs * (x[self.bk] - self.bb)
        shifted = lu + o.r_u * G
        active = shifted < 0
        Ex = nlp.gradient(x) + J.T @ mu
        np.add.at(Ex, self.bk, np.where(active, shifted, 0.0) * self.bs)
        Elu = np.where(active, G, -lu / o.r_u)
        E = np.concatenate([Ex, c, Elu])
        return E, dict(x=x, c=c, J=J, mu=mu, active=active)

    def matrix(self, ev):
        nlp, o, n, m, p = self.nlp, self.o, self.n, self.m, self.p
        Hv = nlp.hessian(ev["x"], ev["mu"], 1.0)
        Hl = sp.coo_matrix((Hv, (nlp.hess_rows, nlp.hess_cols)), shape=(n, n))
        H = Hl + sp.triu(Hl.T, 1)  # hess_* is the lower triangle incl. diagonal
        J = ev["J"]
        if o.r_z:
            H = H + o.r_z * (J.T @ J)
        act = ev["active"]
        ka = self.bk[act]
        H = H + sp.coo_matrix((o.r_u * np.ones(len(ka)), (ka, ka)), shape=(n, n))
        B = sp.coo_matrix((np.where(act, self.bs, 0.0), (np.arange(p), self.bk)), shape=(p, n))
        D = sp.diags(np.where(act, 0.0, -1.0 / o.r_u))
        return sp.bmat([[H, J.T, B.T], [J, None, None], [B, None, D]], format="csc")

    def pattern(self, X):
        """Structural pattern of the Newton matrix with every bound active (for RCM)."""
        nlp, n, m, p = self.nlp, self.n, self.m, self.p
        H = sp.coo_matrix((np.ones(len(nlp.hess_rows)), (nlp.hess_rows, nlp.hess_cols)), shape=(n, n))
        J = sp.coo_matrix((np.ones(len(nlp.jac_rows)), (nlp.jac_rows, nlp.jac_cols)), shape=(m, n))
        H = H + H.T + sp.eye(n)
        if self.o.r_z:
            H = H + J.T @ J
        B = sp.coo_matrix((np.ones(p), (np.arange(p), self.bk)), shape=(p, n))
        return sp.bmat([[H, J.T, B.T], [J, None, None], [B, None, sp.eye(p)]], format="csr")


def solve_newton(nlp, x0, lam0=None, lam_bounds0=None, options: NewtonOptions | None = None,
                 callback=None, should_stop=None) -> SolverResult:
    """Run the generalized Newton iteration from x0 (multipliers default to 0).

    ``callback(record)`` is called after every iteration with the history record (dict: iter,
    E_inf, phi, step, time_s). ``should_stop()`` returning True ends the run cleanly (Ctrl-C).
    """
    o = options or NewtonOptions()
    t0 = time.perf_counter()
    S = _Saddle(nlp, o)
    X = np.concatenate([np.asarray(x0, float),
                        np.zeros(S.m) if lam0 is None else np.asarray(lam0, float),
                        np.zeros(S.p) if lam_bounds0 is None else np.asarray(lam_bounds0, float)])
    lin = LinearSolver(S.pattern(X), o.linear_solver)
    info = dict(unknowns=len(X), primal_unknowns=S.n, bandwidth_natural=lin.bandwidth_natural,
                bandwidth_rcm=lin.bandwidth_rcm, linear_solver=o.linear_solver)
    if o.verbose:
        print(f"Newton matrix {len(X)} x {len(X)}: half-bandwidth {max(lin.bandwidth_natural)} natural, "
              f"{max(lin.bandwidth_rcm)} after reverse Cuthill-McKee ({o.linear_solver})")
    history = []

    def done(converged, status, k):
        x, lz, lu = S.split(X)
        return SolverResult(x.copy(), lz.copy(), lu.copy(), converged, status, k, history,
                            time.perf_counter() - t0, info)

    E, ev = S.evaluate(X)
    for k in range(o.max_iter + 1):
        e_inf = float(np.max(np.abs(E))) if len(E) else 0.0
        phi = 0.5 * float(E @ E)
        if not np.isfinite(phi):
            return done(False, f"non-finite values at iteration {k}", k)
        if k == 0:
            rec = dict(iter=0, E_inf=e_inf, phi=phi, step=0.0, time_s=time.perf_counter() - t0)
            history.append(rec)
            if callback:
                callback(rec)
        if e_inf <= o.tol:
            return done(True, f"converged: |E|_inf = {e_inf:.2e} <= tol {o.tol:.0e} after {k} iterations", k)
        if k == o.max_iter:
            return done(False, f"maximum iterations ({o.max_iter}) reached with |E|_inf = {e_inf:.2e}", k)
        if should_stop and should_stop():
            return done(False, f"interrupted at iteration {k} with |E|_inf = {e_inf:.2e}", k)
        try:
            d = lin.solve(S.matrix(ev), -E)
        except SingularMatrix as err:
            return done(False, f"singular Newton matrix at iteration {k + 1} ({err})", k)
        alpha = 1.0
        while True:
            Xt = X + alpha * d
            Et, evt = S.evaluate(Xt)
            phit = 0.5 * float(Et @ Et)
            if np.isfinite(phit) and phit <= (1.0 - 2.0 * o.armijo * alpha) * phi:
                break
            alpha *= 0.5
            if alpha < o.min_step:
                return done(False, f"line search failed at iteration {k + 1} (phi = {phi:.3e})", k)
        X, E, ev = Xt, Et, evt
        rec = dict(iter=k + 1, E_inf=float(np.max(np.abs(E))), phi=phit, step=alpha,
                   time_s=time.perf_counter() - t0)
        history.append(rec)
        if callback:
            callback(rec)
    raise AssertionError("unreachable")
