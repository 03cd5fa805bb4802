"""Feasibility restoration: a point near x0 that satisfies the equality constraints c(x) = 0.

Used by :func:`~pinped.solvers.newton.solve_newton` to restart a run whose globalized iteration
failed (failed line search, divergence) from a feasible version of its initial guess, as IPOPT falls
back on its restoration phase (Waechter & Biegler 2006, sec. 3.3). Here the restoration is the
minimum-norm Gauss-Newton method on c, with an Armijo search on |c|^2:

    [ I   J^T    ] [dx]   [ 0 ]
    [ J  -eps I  ] [y ] = [-c ],   i.e. dx = -J^T (J J^T + eps I)^-1 c.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: dual regularization of the restoration system (a rank-deficient J stays factorizable)
EPS = 1e-12


def restore_feasibility(nlp, x0, tol=1e-8, max_iter=50, armijo=1e-4, min_step=1e-6):
    """(x, info): x from minimum-norm Gauss-Newton steps on c(x) = 0 from x0, stopped at |c|_inf <=
    tol, after max_iter steps or when the |c|^2 search needs a step below min_step. The simple bounds
    are not enforced (the augmented Lagrangian handles them). info: iterations, c_inf_start, c_inf
    (of the returned point, the least |c|_inf met), moved (True when x differs from x0)."""
    n, m = nlp.n, nlp.m
    x = np.asarray(x0, float).copy()
    c = nlp.constraints(x)
    info = dict(iterations=0, c_inf_start=float(np.max(np.abs(c), initial=0.0)), moved=False)
    eye_n, reg = sp.identity(n, format="csc"), -EPS * sp.identity(m, format="csc")
    for k in range(max_iter):
        if not np.all(np.isfinite(c)) or np.max(np.abs(c), initial=0.0) <= tol:
            break
        J = sp.csc_matrix((nlp.jacobian(x), (nlp.jac_rows, nlp.jac_cols)), shape=(m, n))
        try:
            dx = spla.splu(sp.bmat([[eye_n, J.T], [J, reg]], format="csc")).solve(
                np.concatenate([np.zeros(n), -c]))[:n]
        except RuntimeError:  # singular even with the regularization
            break
        phi, alpha = float(c @ c), 1.0
        while alpha >= min_step:
            ct = nlp.constraints(x + alpha * dx)
            if np.all(np.isfinite(ct)) and float(ct @ ct) <= (1.0 - 2.0 * armijo * alpha) * phi:
                break
            alpha *= 0.5
        if alpha < min_step:
            break
        x, c = x + alpha * dx, ct
        info.update(iterations=k + 1, moved=True)
    info["c_inf"] = float(np.max(np.abs(c), initial=0.0))
    return x, info
