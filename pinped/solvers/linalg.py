"""Linear algebra of the Newton matrix: one symmetric factorization that gives the step and the
inertia.

``method="auto"`` (default): QDLDL up to :data:`AUTO_LDL_MAX` unknowns, SuperLU above. QDLDL's
counts are the reliable ones (measured at a pedaling minimum, 4,572 unknowns: SuperLU counted two
negative pivots too many at one shift and none at a neighbouring one; QDLDL agreed with dense
eigenvalues), SuperLU the fast one on large banded matrices (below).

``method="superlu"``: SuperLU in symmetric mode with diagonal pivoting only (P K P^T = L D L^T,
an LDL^T that skips zeros); the signs of D are the inertia (Sylvester's law). Its order P: the
caller's (``order``: e.g. the transcription's node order, :meth:`~pinped.solvers.saddle.SaddleSystem.node_order`)
where that one's envelope is no larger than the reverse Cuthill-McKee order's, else RCM. It is the
faster on pedaling's large Newton matrices, whose QDLDL (AMD order) fills L with 1.1 M and 3.1 M
nonzeros at 101 and 201 nodes; docs/method.md has the code that measures it and its figures.

SuperLU leaves symmetric mode where a diagonal entry is zero or nearly so (a variable that enters
the problem linearly); that matrix is then factorized by QDLDL.

``method="ldl"``: QDLDL (the ``qdldl`` package, the LDL^T of OSQP) with its AMD ordering, computed
once per pattern; every later factorization is numeric only (``Solver.update``).

Neither pivots: they factor quasi-definite matrices, which the regularized Newton matrix is
whenever its primal block is positive definite (:mod:`pinped.solvers.saddle`); where the primal
block is indefinite they may still factor (the counts then say so) or break down on a zero pivot
(:class:`SingularMatrix`).

``method="banded"``: the paper's solve (RCM order, LAPACK's banded LU ``dgbtrf``/``dgbtrs``); it has no
inertia, so the inertia comes from a second (QDLDL) factorization.

Each solve refines its solution against the matrix (iterative refinement: one extra solve a pass,
until the residual is at rounding level or stops falling, at most :data:`REFINE` passes), which
recovers the accuracy that a factorization without pivoting can lose. Measured on simplified
pedaling (101 nodes) in scaled variables: one pass left a relative step error of ~1e-3 and the
Newton iteration converged linearly; three passes restore the quadratic rate.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import lapack
from scipy.sparse.csgraph import reverse_cuthill_mckee

METHODS = ("auto", "superlu", "ldl", "banded")
#: ``method="auto"``: QDLDL up to this many unknowns, SuperLU above
AUTO_LDL_MAX = 10000
REFINE = 5  # most refinement passes of a solve (against the matrix without its numerical regularization)
#: refinement stops when the residual is below this times |rhs|_inf
REFINE_TOL = 1e-14


class SingularMatrix(Exception):
    """The Newton matrix could not be factorized."""


def bandwidth(A) -> tuple:
    """(lower, upper) bandwidth of a sparse matrix."""
    A = sp.coo_matrix(A)
    if A.nnz == 0:
        return 0, 0
    d = A.row - A.col
    return int(max(d.max(), 0)), int(max(-d.min(), 0))


def envelope(pattern, perm) -> int:
    """Size of the envelope (profile) of the symmetric ``pattern`` in the order ``perm``: the sum
    over rows of the distance from the row's first nonzero to the diagonal."""
    A = sp.coo_matrix(pattern)
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    r, c = inv[A.row], inv[A.col]
    first = np.arange(A.shape[0])
    np.minimum.at(first, r, c)
    return int(np.sum(np.arange(A.shape[0]) - first))


def rcm_permutation(pattern) -> np.ndarray:
    """Reverse Cuthill-McKee ordering of a symmetric pattern (scipy.sparse.csgraph)."""
    P = sp.csr_matrix(pattern)
    P = (abs(P) + abs(P).T).tocsr()
    return reverse_cuthill_mckee(P, symmetric_mode=True)


def _full(U):
    """The symmetric matrix whose upper triangle is U."""
    return (U + sp.triu(U, 1).T).tocsc()


class Factor:
    """A factorized Newton matrix: ``solve(r)`` -> d with K d = r, and ``inertia`` (positive,
    negative, zero) pivot counts. ``regularization`` (diagonal, or None): the part of the factorized
    matrix's diagonal that only makes the factorization exist; ``solve`` then refines d against the
    matrix without it (iterative refinement), so that d solves the unregularized system wherever
    that one is nonsingular."""

    def __init__(self, U, solve_raw, inertia, regularization=None):
        self._U, self._solve, self.inertia = U, solve_raw, inertia
        self.regularization = regularization
        # K d = U d + U^T d - diag(U) d; U^T is U's arrays read as CSR (no copy)
        self._UT = sp.csr_matrix((U.data, U.indices, U.indptr), shape=U.shape[::-1])
        self._diag = U.diagonal()

    def _residual(self, r, d):
        res = r - (self._U @ d + self._UT @ d - self._diag * d)
        return res if self.regularization is None else res + self.regularization * d

    def solve(self, r):
        d = self._solve(r)
        res = self._residual(r, d)
        size, floor = np.max(np.abs(res), initial=0.0), REFINE_TOL * np.max(np.abs(r), initial=0.0)
        for _ in range(REFINE):
            if not size > floor:
                break
            d_new = d + self._solve(res)
            res_new = self._residual(r, d_new)
            size_new = np.max(np.abs(res_new), initial=0.0)
            if not size_new < size:  # no longer falling: keep the better one
                break
            d, res, size = d_new, res_new, size_new
        if not np.all(np.isfinite(d)):
            raise SingularMatrix("non-finite solution of the Newton system")
        return d


class SymmetricSolver:
    """Factorizes Newton matrices of one fixed pattern (given by their upper triangle, CSC).

    ``pattern``: the structural pattern of the full matrix (for the orders and the bandwidths
    reported in the summary); ``order``: a function returning (name, permutation) or None, an order
    SuperLU may use instead of RCM (module docstring), called only where SuperLU factorizes;
    ``ordering``: the name of the order SuperLU uses ('rcm' or order's)."""

    def __init__(self, pattern, method="auto", order=None):
        if method not in METHODS:
            raise ValueError(f"linear solver '{method}': expected one of {', '.join(METHODS)}")
        if method == "auto":
            method = "ldl" if pattern.shape[0] <= AUTO_LDL_MAX else "superlu"
        self.method = method
        rcm = rcm_permutation(pattern)
        self.bandwidth_natural = bandwidth(pattern)
        self.bandwidth_rcm = bandwidth(sp.csr_matrix(pattern)[rcm][:, rcm])
        # SuperLU's order: ``order()`` = (name, permutation), e.g. the NLP's node order, where its
        # envelope is no larger than RCM's (the fill of an LDL^T without pivoting lies within the
        # envelope); else, and for the banded LU, whose cost is the bandwidth, RCM
        given = order() if method == "superlu" and order is not None else None
        use = given is not None and envelope(pattern, given[1]) <= envelope(pattern, rcm)
        self.ordering = given[0] if use else "rcm"
        self.perm = np.asarray(given[1]) if use else rcm
        self._qdldl = None
        self._permuted = None  # (indices, indptr, source, U.nnz): P K P^T's CSC gathered from U's values

    def factor(self, U, regularization=None) -> Factor:
        """Factorize the matrix with upper triangle U (the pattern of every call must be the same);
        ``regularization``: see :class:`Factor`."""
        if self.method == "superlu":
            try:
                solve, inertia = self._superlu(U)
            except SingularMatrix:  # SuperLU needed an off-diagonal pivot (a zero diagonal entry)
                solve, inertia = self._ldl(U)
        else:
            solve, inertia = self._ldl(U)
            if self.method == "banded":
                solve = self._banded(U)
        return Factor(U, solve, inertia, regularization)

    def _ldl(self, U):
        import qdldl

        try:
            if self._qdldl is None:
                self._qdldl = qdldl.Solver(U, upper=True)
            else:
                self._qdldl.update(U, upper=True)
            d = self._qdldl.factors()[1]
        except RuntimeError as e:
            raise SingularMatrix(f"LDL^T: {e}") from None
        if not np.all(np.isfinite(d)):
            raise SingularMatrix("LDL^T: non-finite pivot")
        return self._qdldl.solve, _counts(d)

    def _permute(self, U):
        """P K P^T (CSC) of the full matrix with upper triangle U. The gather of U's values into it is
        computed on the first call (U's pattern is the same in every call) and reused."""
        if self._permuted is None or self._permuted[3] != U.nnz:
            p = self.perm
            tag = U.copy()
            tag.data = np.arange(1, U.nnz + 1, dtype=float)  # U's value positions, + 1 (no zeros)
            Kt = _full(tag)[p][:, p].tocsc()
            Kt.sort_indices()
            self._permuted = (Kt.indices, Kt.indptr, Kt.data.astype(np.int64) - 1, U.nnz)
        indices, indptr, source, _ = self._permuted
        K = sp.csc_matrix((U.data[source], indices.copy(), indptr.copy()), shape=U.shape)
        K.eliminate_zeros()  # as the sum U + U^T does (SuperLU then sees a zero diagonal as missing);
        # in place, hence the copies of the cached pattern
        return K

    def _superlu(self, U):
        p = self.perm
        Kp = self._permute(U)
        try:
            lu = spla.splu(Kp, permc_spec="NATURAL", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
        except RuntimeError as e:
            raise SingularMatrix(f"SuperLU: {e}") from None
        if not np.array_equal(lu.perm_r, lu.perm_c):
            raise SingularMatrix("SuperLU left symmetric mode; inertia unknown")
        d = _pivots(lu.U)
        if not np.all(np.isfinite(d)):
            raise SingularMatrix("SuperLU: non-finite pivot")
        ip = np.empty_like(p)
        ip[p] = np.arange(len(p))
        return (lambda r: lu.solve(r[p])[ip]), _counts(d)

    def _banded(self, U):
        p = self.perm
        C = _full(U)[p][:, p].tocoo()
        lo, up = bandwidth(C)
        ab = np.zeros((2 * lo + up + 1, C.shape[0]))
        np.add.at(ab, (lo + up + C.row - C.col, C.col), C.data)
        lub, piv, info = lapack.dgbtrf(ab, lo, up)
        if info != 0:
            raise SingularMatrix(f"banded LU: LAPACK dgbtrf info {info}")
        ip = np.empty_like(p)
        ip[p] = np.arange(len(p))

        def solve(r):
            x, info = lapack.dgbtrs(lub, lo, up, r[p], piv)
            if info != 0:
                raise SingularMatrix(f"banded LU: LAPACK dgbtrs info {info}")
            return x[ip]

        return solve


def _pivots(Uf):
    """Diagonal of SuperLU's U factor (CSC). SuperLU writes each column's diagonal entry last; that
    is checked, and read from there (about half the time of ``diagonal()`` at 35,000 unknowns)."""
    last = Uf.indptr[1:] - 1
    if len(last) and np.all(last >= Uf.indptr[:-1]) and np.array_equal(Uf.indices[last], np.arange(len(last))):
        return Uf.data[last]
    return Uf.diagonal()


def _counts(d, tiny=1e-300):
    return int(np.sum(d > tiny)), int(np.sum(d < -tiny)), int(np.sum(np.abs(d) <= tiny))
