"""Linear algebra for the Newton matrix: reverse Cuthill-McKee + banded LU (as in the paper), or a
sparse LU (SuperLU). Both from scipy."""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import reverse_cuthill_mckee


class SingularMatrix(Exception):
    """The Newton matrix could not be factorized."""


def bandwidth(A) -> tuple:
    """(lower, upper) bandwidth of a sparse matrix."""
    A = sp.coo_matrix(A)
    if A.nnz == 0:
        return 0, 0
    d = A.row - A.col
    return int(max(d.max(), 0)), int(max(-d.min(), 0))


def rcm_permutation(pattern) -> np.ndarray:
    """Reverse Cuthill-McKee ordering of a symmetric pattern (scipy.sparse.csgraph)."""
    P = sp.csr_matrix(pattern)
    P = (abs(P) + abs(P).T).tocsr()
    return reverse_cuthill_mckee(P, symmetric_mode=True)


class LinearSolver:
    """Solves K d = r for the saddle-point Newton matrix K.

    ``method="banded"``: permute by RCM (computed once from ``pattern``) and solve with LAPACK's
    banded LU (``scipy.linalg.solve_banded``), the paper's method. ``method="splu"``: SuperLU with
    COLAMD column ordering on the RCM-permuted matrix (default; faster when the band is wide).
    """

    def __init__(self, pattern, method="splu"):
        if method not in ("splu", "banded"):
            raise ValueError(f"linear solver '{method}': expected 'splu' or 'banded'")
        self.method = method
        self.perm = rcm_permutation(pattern)
        self.iperm = np.empty_like(self.perm)
        self.iperm[self.perm] = np.arange(len(self.perm))
        self.bandwidth_natural = bandwidth(pattern)
        self.bandwidth_rcm = bandwidth(sp.csr_matrix(pattern)[self.perm][:, self.perm])

    def solve(self, K, r):
        Kp = sp.csr_matrix(K)[self.perm][:, self.perm]
        rp = r[self.perm]
        if self.method == "splu":
            try:
                lu = spla.splu(Kp.tocsc(), permc_spec="COLAMD")
            except RuntimeError as e:
                raise SingularMatrix(str(e)) from None
            x = lu.solve(rp)
        else:
            C = Kp.tocoo()
            lo, up = bandwidth(C)
            ab = np.zeros((lo + up + 1, Kp.shape[0]))
            np.add.at(ab, (up + C.row - C.col, C.col), C.data)
            try:
                x = sla.solve_banded((lo, up), ab, rp, check_finite=False)
            except (np.linalg.LinAlgError, ValueError) as e:
                raise SingularMatrix(str(e)) from None
        if not np.all(np.isfinite(x)):
            raise SingularMatrix("non-finite solution of the Newton system")
        return x[self.iperm]


def symmetric_inertia(A):
    """(n_positive, n_negative, n_zero) of a symmetric sparse matrix and its factorization.

    SuperLU with diagonal pivoting in symmetric mode gives P A P^T = L U with U = D L^T, so by
    Sylvester's law the signs of diag(U) are the inertia of A (checked: perm_r == perm_c). Raises
    SingularMatrix when the factorization breaks down (a zero pivot)."""
    A = sp.csc_matrix(A)
    try:
        lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options=dict(SymmetricMode=True))
    except RuntimeError as e:
        raise SingularMatrix(str(e)) from None
    if not np.array_equal(lu.perm_r, lu.perm_c):
        raise SingularMatrix("SuperLU left symmetric mode; inertia unknown")
    d = lu.U.diagonal()
    tiny = 1e-14 * max(np.max(np.abs(d), initial=0.0), 1.0)
    return (int(np.sum(d > tiny)), int(np.sum(d < -tiny)), int(np.sum(np.abs(d) <= tiny))), lu
