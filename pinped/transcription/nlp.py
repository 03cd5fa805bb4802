"""The seam between transcription and solvers: an NLP shaped like IPOPT's.

    minimize f(x)  subject to  c(x) = 0,  x_lb <= x <= x_ub

Sparsity patterns are fixed at set-up: ``jac_rows, jac_cols`` (nonzeros of dc/dx) and
``hess_rows, hess_cols`` (lower triangle, row >= col, of the Hessian of the Lagrangian
sigma*f + lam.c). The value callbacks fill arrays in that order. Solvers see only this.
"""
from __future__ import annotations

import numpy as np


class NLP:
    """Abstract NLP. Subclasses set n, m, x_lb, x_ub, the patterns, and implement the callbacks."""

    n: int
    m: int
    x_lb: np.ndarray
    x_ub: np.ndarray
    jac_rows: np.ndarray
    jac_cols: np.ndarray
    hess_rows: np.ndarray
    hess_cols: np.ndarray

    def objective(self, x) -> float: raise NotImplementedError
    def gradient(self, x) -> np.ndarray: raise NotImplementedError
    def constraints(self, x) -> np.ndarray: raise NotImplementedError
    def jacobian(self, x) -> np.ndarray: raise NotImplementedError
    def hessian(self, x, lam, sigma=1.0) -> np.ndarray: raise NotImplementedError

    def bound_rows(self):
        """Indices and signs of the finite bounds as inequalities G(x) >= 0:
        G_i = s_i * (x[k_i] - b_i) with s_i = +1 for a lower bound, -1 for an upper bound."""
        lo = np.flatnonzero(np.isfinite(self.x_lb))
        hi = np.flatnonzero(np.isfinite(self.x_ub))
        k = np.concatenate([lo, hi])
        s = np.concatenate([np.ones(len(lo)), -np.ones(len(hi))])
        b = np.concatenate([self.x_lb[lo], self.x_ub[hi]])
        return k, s, b

    def variable_scale(self, x) -> np.ndarray:
        """Typical magnitude of each variable near x, (n,) >= 1 (the Newton method's variable
        scaling, :mod:`pinped.solvers.scaling`); subclasses that know which variables are
        of one kind return one factor per kind. The generic NLP: no scaling (ones)."""
        return np.ones(self.n)

    def variable_name(self, i) -> str:
        """A readable name of x[i] (for messages); subclasses name their layout."""
        return f"x[{int(i)}]"

    def constraint_name(self, i) -> str:
        """A readable name of constraint row c[i] (for messages); subclasses name their rows."""
        return f"c[{int(i)}]"

    def max_violation(self, x) -> float:
        """max(|c(x)|_inf, largest bound violation)."""
        c = self.constraints(x)
        viol = max(np.max(self.x_lb - x, initial=0.0), np.max(x - self.x_ub, initial=0.0))
        return float(max(np.max(np.abs(c), initial=0.0), viol))
