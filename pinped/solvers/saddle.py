"""The saddle-point system of an NLP: the KKT residual E and its Newton matrix (Kaplan & Heegaard
2001, eq. 14-22, with r_z = 0).

For the NLP ``min f(x) s.t. c(x) = 0, G(x) >= 0`` (G: the finite simple bounds of x, one row per
bound, ``G_i = s_i (x[k_i] - b_i)``), the unknowns are X = (x, lam, nu): x (n,), the equality
multipliers lam (m,) and the bound multipliers nu (p,), nu <= 0 (-nu is the usual KKT multiplier).
E is the gradient of the augmented Lagrangian of eq. 14-16,

    E_x  = grad f + J^T lam + sum_i min(0, nu_i + r_u G_i) grad G_i
    E_lam = c
    E_nu = G_i where nu_i + r_u G_i < 0 (active), -nu_i / r_u elsewhere;

E = 0 are the KKT conditions for any r_u > 0, and |E|_inf is the convergence measure of every
solver. The Newton matrix is its Jacobian (eq. 19) with a primal shift delta and a dual
regularization mu,

    K = [ H(x, lam) + r_u B_A^T B_A + delta I   J^T      B_A^T ]
        [ J                                     -mu I    0     ]
        [ B_A                                   0        D     ],  D = -mu (active), -1/r_u (inactive).

With mu > 0 the matrix is quasi-definite whenever its primal block is positive definite, so it has
an LDL^T factorization in any symmetric order whose pivots give its inertia; mu = 0, delta = 0 is
the paper's matrix. The inertia of a minimum is (n, m + p, 0): the reduced Hessian is then
positive definite.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass
class Evaluation:
    """The NLP at one primal point x: c (m,), gradient g (n,), objective f, G (p,) and the
    constraint Jacobian's values in the NLP's (jac_rows, jac_cols) order."""

    x: np.ndarray
    f: float
    c: np.ndarray
    g: np.ndarray
    jac_values: np.ndarray
    G: np.ndarray


class SaddleSystem:
    """KKT residual and Newton matrix of one NLP (:mod:`pinped.solvers.saddle`).

    The Newton matrix is assembled into one fixed upper-triangular CSC pattern (computed once here,
    with every bound row present); each assembly only writes values (``np.bincount`` over
    precomputed positions). ``r_u``: the inequality augmentation of the KKT residual (eq. 14-16),
    one number or one per bound row."""

    def __init__(self, nlp, r_u=0.01):
        self.nlp = nlp
        self.n, self.m = n, m = nlp.n, nlp.m
        self.bk, self.bs, self.bb = nlp.bound_rows()
        self._jr, self._jc = np.asarray(nlp.jac_rows), np.asarray(nlp.jac_cols)
        self.p = p = len(self.bk)
        self.r_u = np.broadcast_to(np.asarray(r_u, float), (p,)).copy()
        self.N = N = n + m + p
        hr, hc = np.asarray(nlp.hess_rows), np.asarray(nlp.hess_cols)
        jr, jc = np.asarray(nlp.jac_rows), np.asarray(nlp.jac_cols)
        diag = np.arange(N)
        # upper-triangle triplets (row <= col): H, J^T, B^T, then the whole diagonal
        rows = np.concatenate([np.minimum(hr, hc), jc, self.bk, diag])
        cols = np.concatenate([np.maximum(hr, hc), n + jr, n + m + np.arange(p), diag])
        key = cols.astype(np.int64) * N + rows
        ukey, self._pos = np.unique(key, return_inverse=True)
        self._indices = (ukey % N).astype(np.int32)
        self._indptr = np.searchsorted(ukey // N, np.arange(N + 1)).astype(np.int32)
        self.nnz = len(ukey)

    # ---- the NLP at a point ---------------------------------------------------------------------
    def split(self, X):
        n, m = self.n, self.m
        return X[:n], X[n:n + m], X[n + m:]

    def evaluate(self, x, objective=True) -> Evaluation:
        """Objective (nan without ``objective``), constraints, gradient and Jacobian at x (one call of
        each NLP callback)."""
        nlp = self.nlp
        c = nlp.constraints(x)
        jv = nlp.jacobian(x)
        f = nlp.objective(x) if objective else float("nan")
        return Evaluation(x, f, c, nlp.gradient(x), jv, self.bound_values(x))

    def jacobian_transpose_times(self, ev: Evaluation, lam):
        """J(x)^T lam (n,) from the Jacobian's triplets (no sparse matrix is built: this is called
        once an evaluation)."""
        return np.bincount(self._jc, weights=ev.jac_values * lam[self._jr], minlength=self.n)

    def bound_values(self, x):
        """G(x) (p,): >= 0 where x satisfies its bounds."""
        return self.bs * (x[self.bk] - self.bb)

    def bound_gradient(self, weights):
        """B^T w (n,): sum_i w_i grad G_i."""
        out = np.zeros(self.n)
        np.add.at(out, self.bk, weights * self.bs)
        return out

    # ---- residuals ------------------------------------------------------------------------------
    def kkt_residual(self, X, ev: Evaluation):
        """E of eq. 17 (r_z = 0) at X = (x, lam, nu), ``ev`` the evaluation at x."""
        _, lam, nu = self.split(X)
        shifted = nu + self.r_u * ev.G
        active = shifted < 0
        Ex = ev.g + self.jacobian_transpose_times(ev, lam) + self.bound_gradient(np.where(active, shifted, 0.0))
        Enu = np.where(active, ev.G, -nu / self.r_u)
        return np.concatenate([Ex, ev.c, Enu])

    def active(self, X, ev: Evaluation):
        """The active bound rows at X: nu + r_u G < 0."""
        return self.split(X)[2] + self.r_u * ev.G < 0

    def violation(self, ev: Evaluation) -> float:
        """theta = |c|_1 + |min(0, G)|_1: the constraint violation at ev's point."""
        return float(np.sum(np.abs(ev.c)) - np.sum(np.minimum(ev.G, 0.0)))

    # ---- the Newton matrix ----------------------------------------------------------------------
    def matrix(self, hess_values, ev: Evaluation, active, mu=0.0, delta=0.0):
        """Upper triangle of K (CSC, fixed pattern) for the Hessian values ``hess_values``, the
        Jacobian of ``ev``, the active bound rows, dual regularization mu and primal shift delta."""
        n, m = self.n, self.m
        primal = np.full(n, float(delta))
        np.add.at(primal, self.bk[active], self.r_u[active])
        dvals = np.concatenate([primal, np.full(m, -float(mu)), np.where(active, -float(mu), -1.0 / self.r_u)])
        vals = np.concatenate([hess_values, ev.jac_values, np.where(active, self.bs, 0.0), dvals])
        data = np.bincount(self._pos, weights=vals, minlength=self.nnz)
        return sp.csc_matrix((data, self._indices, self._indptr), shape=(self.N, self.N))

    def node_order(self):
        """('node', permutation of 0..N-1): a symmetric ordering of the Newton matrix that keeps the
        unknowns of each collocation node together; None when the NLP has no node structure
        (``N``, ``nw`` and ``m_nodes`` of a transcription). Node by node: the node's bound rows, its
        variables, its constraint rows, then the rows that end there (defects of the interval
        before it; boundary and link rows at their last node). Unknowns on no node (global
        variables, rows of those only) come last. On pedaling's Newton matrices at 101 and 201
        nodes SuperLU factorizes in it in 0.35-0.4 x the time of the reverse Cuthill-McKee order
        (docs/method.md), with smaller residuals before refinement."""
        base = getattr(self.nlp, "inner", self.nlp)
        N, nw, m_nodes = (getattr(base, a, None) for a in ("N", "nw", "m_nodes"))
        if not (N and nw and m_nodes is not None) or N < 3:
            return None
        n, m, p = self.n, self.m, self.p
        key_x = np.minimum(np.arange(n) // nw, N)  # N: on no node
        on = key_x[self._jc] < N  # the Jacobian's entries on a node's variable
        key_row = np.full(m, -1)
        np.maximum.at(key_row, self._jr[on], key_x[self._jc[on]])
        key_row[key_row < 0] = N
        kind = np.concatenate([np.full(n, 1), np.where(np.arange(m) < m_nodes, 2, 3), np.full(p, 0)])
        return "node", np.lexsort((kind, np.concatenate([key_x, key_row, key_x[self.bk]])))

    def pattern(self):
        """Structural pattern of the full symmetric Newton matrix (CSR, ones)."""
        U = sp.csc_matrix((np.ones(self.nnz), self._indices, self._indptr), shape=(self.N, self.N))
        return (U + sp.triu(U, 1).T).tocsr()
