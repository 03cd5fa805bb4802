"""Linear algebra for the Newton matrix: reverse Cuthill-McKee + banded LU (as in the paper), or a
sparse LU (SuperLU). Both from scipy."""
from __future__ import annotations

import numpy as np
from scipy.linalg import lapack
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
    banded LU (LAPACK ``dgbtrf``/``dgbtrs``), the paper's method. ``method="splu"`` (default): SuperLU
    on the RCM-permuted matrix in that order (``permc_spec="NATURAL"``, partial pivoting), a banded LU
    that skips the band's zeros. Measured on pedaling's Newton matrix (35,372 unknowns, half-bandwidth
    376 after RCM): 0.125 s and 3.0 M nonzeros in L + U, against 0.34 s and 4.7 M with a COLAMD
    column ordering on top of RCM and 32 s with MMD (docs/ipopt.md).
    """

    def __init__(self, pattern, method="splu"):
        if method not in ("splu", "banded"):
            raise ValueError(f"linear solver '{method}': expected 'splu' or 'banded'")
        self.method = method
        self.perm = rcm_permutation(pattern)  # also the order of the inertia counts (kkt_inertia)
        self.iperm = np.empty_like(self.perm)
        self.iperm[self.perm] = np.arange(len(self.perm))
        self.bandwidth_natural = bandwidth(pattern)
        self.bandwidth_rcm = bandwidth(sp.csr_matrix(pattern)[self.perm][:, self.perm])

    def solve(self, K, r):
        """d with K d = r."""
        return self.factor(K)(r)

    def factor(self, K):
        """Factorize K once; returns solve(r) -> d with K d = r (for several right-hand sides)."""
        Kp = sp.csr_matrix(K)[self.perm][:, self.perm]
        if self.method == "splu":
            try:
                lu = spla.splu(Kp.tocsc(), permc_spec="NATURAL")
            except RuntimeError as e:
                raise SingularMatrix(str(e)) from None
            solve_p = lu.solve
        else:
            # LAPACK's banded LU (dgbtrf), kept for the solves (dgbtrs); storage with lo extra rows
            C = Kp.tocoo()
            lo, up = bandwidth(C)
            ab = np.zeros((2 * lo + up + 1, Kp.shape[0]))
            np.add.at(ab, (lo + up + C.row - C.col, C.col), C.data)
            lub, piv, info = lapack.dgbtrf(ab, lo, up)
            if info != 0:
                raise SingularMatrix(f"banded LU: LAPACK dgbtrf info {info}")

            def solve_p(rp):
                x, info = lapack.dgbtrs(lub, lo, up, rp, piv)
                if info != 0:
                    raise SingularMatrix(f"banded LU: LAPACK dgbtrs info {info}")
                return x

        def solve(r):
            x = solve_p(r[self.perm])
            if not np.all(np.isfinite(x)):
                raise SingularMatrix("non-finite solution of the Newton system")
            return x[self.iperm]

        return solve


#: smallest primal shift of :func:`kkt_inertia`, relative to the largest diagonal entry: reduced-
#: Hessian eigenvalues above -DELTA_FLOOR * scale count as non-negative. Below ~1e-9 the diagonal-
#: pivot factorization of the muscle-pedaling matrix broke down or miscounted (checked against dense
#: eigenvalues along solver runs, tools-free probe of session 2).
DELTA_FLOOR = 1e-8


def _ruiz(M, sweeps=5):
    """Symmetric Ruiz equilibration D M D (every row's largest |entry| near 1); a congruence, so
    the inertia is unchanged, and the diagonal-pivot factorization grows far less. (Rewritten once on
    the CSC arrays, 3x faster but rounding differently: at one iterate of 301-node simplified
    pedaling the count then flipped and the solve took 26 iterations instead of 8; see
    docs/robustness.md on the count's sensitivity at near-singular points.)"""
    M = sp.csc_matrix(M)
    for _ in range(sweeps):
        r = np.sqrt(np.asarray(abs(M).max(axis=0).todense()).ravel())
        r[r == 0] = 1.0
        Dm = sp.diags(1.0 / r)
        M = (Dm @ M @ Dm).tocsc()
    return M


def kkt_inertia(K, n, delta=0.0, eps=1e-9, perm=None):
    """Inertia (positive, negative, zero) of the saddle-point matrix K + diag(delta I_n, -eps I_rest).

    Sylvester's law of inertia on an LDL^T factorization: SuperLU in symmetric mode with diagonal
    pivoting only (``diag_pivot_thresh=0``) gives P K P^T = L U with U = D L^T when every pivot is
    diagonal (checked: perm_r == perm_c), so the signs of diag(U) are the inertia. scipy has no
    symmetric-indefinite sparse factorization with inertia (MUMPS and MA57 do; no wheel of them runs
    with numpy 2 here), so this one is used to *count* only; without 2x2 pivots it can be inaccurate
    as a solver, and the Newton step is solved with the pivoted LU of :class:`LinearSolver`. ``eps``
    keeps every diagonal entry of the dual block nonzero (a rank-deficient constraint Jacobian then
    counts as negative, as for a minimum); ``delta`` (>= a tiny floor, for the same reason) shifts the
    primal block. Raises SingularMatrix when the factorization leaves symmetric mode or breaks down.
    Matrix order: the n primal unknowns first. ``perm``: a symmetric ordering (the Newton matrix's
    RCM order, :attr:`LinearSolver.perm`) factorized as it is first, a banded LDL^T (measured on
    pedaling's Newton matrix at its solution: 0.16 s against 0.36-0.50 s with COLAMD; the same counts),
    with COLAMD and MMD as fallbacks; a symmetric permutation leaves the inertia unchanged."""
    N = K.shape[0]
    scale = max(1.0, float(np.max(np.abs(K.diagonal()), initial=0.0)))
    shift = np.concatenate([np.full(n, max(delta, DELTA_FLOOR * scale)), np.full(N - n, -eps)])
    C = sp.coo_matrix(K)
    M = sp.csc_matrix((np.concatenate([C.data, shift]),
                       (np.concatenate([C.row, np.arange(N)]), np.concatenate([C.col, np.arange(N)]))),
                      shape=K.shape)
    M = _ruiz(M)
    orderings = ("COLAMD", "MMD_AT_PLUS_A")
    if perm is not None:
        M = M[perm][:, perm].tocsc()
        orderings = ("NATURAL",) + orderings
    why = ""
    for ordering in orderings:  # a breakdown in one ordering: try the next
        try:
            lu = spla.splu(M, permc_spec=ordering, diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
        except RuntimeError as e:
            why = str(e)
            continue
        if np.array_equal(lu.perm_r, lu.perm_c):
            break
        why = "SuperLU left symmetric mode; inertia unknown"
    else:
        raise SingularMatrix(why)
    d = lu.U.diagonal()
    if not np.all(np.isfinite(d)):
        raise SingularMatrix("non-finite pivot")
    tiny = 1e-300
    return int(np.sum(d > tiny)), int(np.sum(d < -tiny)), int(np.sum(np.abs(d) <= tiny))
