"""Trapezoidal direct collocation of a :class:`~pinped.problem.Problem` (Kaplan & Heegaard 2001, eq. 5-13).

Decision vector, node by node (all variables of node 0, then node 1, ...): ``x[k*nw + j]`` is
variable ``layout.names[j]`` at node k (k = 0..N-1, nw = layout.size). The Newton matrix is then
banded by construction.

Equality constraints c(x) = 0, in this order:

1. per node k (``nc`` rows each, node-major): the multibody residual
   ``RNEA(q, v, qdd) - B u - Jphi(q)^T f - tau_muscles(q, v, a) - g_loads(q, v, qdd, t) = 0`` (n rows;
   g_loads: the problem's loads, :meth:`~pinped.problem.Problem.add_load`), the loop closures
   at position, velocity and acceleration level ``phi(q) = 0, Jphi v = 0, Jphi qdd + dJphi v = 0``
   (3 x n_closure rows) and the activation dynamics ``adot - g(u, a) = 0`` (n_muscles rows);
2. the trapezoidal defects of every interval (eq. 7): for each *independent* coordinate
   ``q_{k+1} - q_k - h/2 (v_k + v_{k+1})`` and ``v_{k+1} - v_k - h/2 (qdd_k + qdd_{k+1})``, and for
   each activation ``a_{k+1} - a_k - h/2 (adot_k + adot_{k+1})``. The dependent coordinates follow
   from the closures at every node, so the count of equations is exact (index-1 form);
3. boundary conditions: initial, final and periodicity equalities.

All nonlinear terms live in per-node functions, so the Hessian of the Lagrangian is block diagonal.
Derivatives: RNEA and its Jacobian from Pinocchio's analytic ``computeRNEADerivatives``; the
contraction lam . d2(RNEA) by central differences of those analytic Jacobians, all nodes at once
(:mod:`pinped.transcription.rnea`); every other term (closures, muscles, loads, goals) is a CasADi
expression, exact to all orders. With ``dynamics='casadi'`` (or ``PINPED_DYNAMICS``) the multibody
residual is a CasADi expression too (:func:`~pinped.transcription.rnea.symbolic_rnea`): exact
derivatives with their true sparsity, and no Pinocchio call in the callbacks.

Evaluation: the per-node CasADi functions are mapped over the nodes (``Function.map``, serial) and
evaluated on preallocated numpy buffers (``Function.buffer``: no conversion to or from ``DM``),
compiled to C when a compiler is present and it pays (:mod:`pinped.transcription.codegen`;
``codegen_option='none'`` or ``PINPED_CODEGEN=0`` keeps the interpreter). The sparsity patterns
are fixed at set-up; each callback writes the values into a new array through precomputed index
maps, the only per-node Python loop being the Pinocchio calls.

Bounds are simple bounds on x, to be handled as inequalities G(x) >= 0 (eq. 10) by the solver.
Cost: sum_k w_k L(node_k) + phi(node_N-1) with trapezoid weights h(1/2, 1, ..., 1, 1/2) by default or
Simpson's h/3 (1, 4, 2, ..., 4, 1) (eq. 9, odd N).
"""
from __future__ import annotations

import collections
import hashlib
import os
import re

import casadi as ca
import numpy as np
import pinocchio as pin
import scipy.sparse as sp

from ..errors import ProblemError
from ..goals import NodeSymbols
from ..model.kinematics import SymbolicKinematics
from . import codegen
from .nlp import NLP
from .rnea import rnea_hessian, rnea_hessians  # noqa: F401 (rnea_hessian: re-exported for tests)
from .rnea import sym_mass_matrix as _sym_matrix  # noqa: F401 (re-exported for tests)
from .rnea import symbolic_rnea


#: the multibody residual unless told otherwise (``dynamics`` of :class:`Transcription`,
#: ``PINPED_DYNAMICS``): 'pinocchio', 'casadi' or 'auto'
DEFAULT_DYNAMICS = "pinocchio"


def quadrature_weights(kind: str, nodes: int, h: float) -> np.ndarray:
    """Weights w (nodes,) with sum_k w_k L_k approximating the integral of L over the grid."""
    if kind == "trapezoid":
        w = np.full(nodes, h)
        w[[0, -1]] = h / 2
        return w
    if nodes % 2 == 0:
        raise ProblemError(f"Simpson's rule needs an odd node count; got {nodes}")
    w = np.full(nodes, 2.0)
    w[1::2] = 4.0
    w[[0, -1]] = 1.0
    return w * h / 3


def _casadi_name(name):
    """A valid CasADi function name from a goal name (letters, digits, single underscores)."""
    s = re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_") or "goal"
    return s if s[0].isalpha() else f"g_{s}"


class _Pattern:
    """Union of sparsity patterns of one block; maps each source's nonzeros into the union."""

    def __init__(self):
        self.index = {}

    def add(self, rows, cols):
        return np.array([self.index.setdefault((int(r), int(c)), len(self.index)) for r, c in zip(rows, cols)], int)

    def arrays(self):
        rc = np.array(list(self.index.keys()), int).reshape(-1, 2)
        return rc[:, 0], rc[:, 1]


class _Batched:
    """A per-node CasADi function mapped over N nodes (serial map), evaluated on bound buffers:
    ``inputs`` are numpy arrays holding each input's nonzeros (column-major, node after node) that
    the caller refills before each call; ``outputs[i]`` receives output i's nonzeros (node after
    node, each node's in CCS order)."""

    def __init__(self, f, N, inputs):
        self.f = f.map(N)
        self._buf, self._eval = self.f.buffer()
        self.inputs = inputs
        for i, a in enumerate(inputs):
            if a.size != self.f.nnz_in(i):
                raise RuntimeError(f"CasADi function {f.name()}: input {i} has {self.f.nnz_in(i)} nonzeros, "
                                   f"buffer {a.size}")
            self._buf.set_arg(i, memoryview(a))
        self.outputs = [np.zeros(self.f.nnz_out(i)) for i in range(self.f.n_out())]
        for i, r in enumerate(self.outputs):
            self._buf.set_res(i, memoryview(r))

    def __call__(self):
        self._eval()
        if self._buf.ret():
            raise RuntimeError(f"CasADi function {self.f.name()} failed (return code {self._buf.ret()})")
        return self.outputs


def node_residual(problem, w, t, symbolic_dynamics=False):
    """(NodeSymbols, z) of one node (eq. 7's z_a at node a, in the node unknowns w of eq. 5-6, SX
    (layout.size,)): the multibody residual RNEA(q, v, qdd) - tau (n rows; without
    ``symbolic_dynamics`` the RNEA term is left out here and added from Pinocchio by the
    callbacks), the loop closures at position, velocity and acceleration level (3 x n_closure) and
    the activation dynamics adot - g(u, a) (eq. 27-29, n_muscles); tau: the problem's loads, the
    torque actuators, the closure forces Jphi^T f and the muscle torques."""
    model, lay = problem.model, problem.layout
    q, v, qdd, f = w[lay.q], w[lay.v], w[lay.qdd], w[lay.f]
    kin = SymbolicKinematics(model, q)
    node = NodeSymbols(lay, w, t, kin)
    tau = problem.load_forces(node)  # generalized forces (n,): loads, then torques, closures, muscles
    for i, tq in enumerate(problem.torques):
        tau[model.coordinate_index(tq.coordinate)] += w[lay.u_torque][i]
    rows = []
    if model.loops:
        phi = kin.closure()
        Jphi = ca.jacobian(phi, q)
        tau += Jphi.T @ f
        vel = Jphi @ v
        acc = ca.jtimes(vel, q, v) + Jphi @ qdd
        rows = [phi, vel, acc]
    if problem.muscles:
        from ..muscles.dynamics import activation_rate, muscle_torques

        tau += muscle_torques(model, kin, q, v, w[lay.a])
        rows.append(w[lay.adot] - activation_rate(model, w[lay.u_muscle], w[lay.a]))
    if symbolic_dynamics:
        tau -= symbolic_rnea(model, q, v, qdd)
    return node, ca.vertcat(-tau, *rows)


def node_cost(problem, node, w, p, wq, wf):
    """(L, goal functions) of one node: the cost term of eq. 8-9, sum over the goals of weight x
    (wq x integrand + wf x final term); wq the node's quadrature weight (:func:`quadrature_weights`),
    wf 1 at the last node (the terminal cost phi(Y_N) of eq. 9). The goal functions: (name, weight,
    CasADi Function (w, p) -> weighted term, mapped over the nodes) for ``goal_values``."""
    L = ca.SX(0)
    goal_funs = []
    for goal, weight in problem.goals:
        li, lf = goal.integrand(node), goal.final(node)
        gi = (wq * li if li is not None else 0) + (wf * lf if lf is not None else 0)
        L += weight * gi
        goal_funs.append((goal.name, weight, ca.Function(_casadi_name(goal.name), [w, p], [gi]).map(problem.nodes)))
    return L, goal_funs


#: the per-node functions of the last few distinct node expressions (:func:`node_functions`)
_NODE_FUNCTIONS = collections.OrderedDict()
_NODE_FUNCTIONS_KEPT = 8


def node_functions(w, p, c, L, codegen_option, N):
    """({name: Function}, codegen info) of the per-node functions c, L, g (gradient of L), J
    (Jacobian of c) and H (lower triangle of the Hessian of sigma L + lam . c), inputs (w, p) and
    for H also (sigma, lam), compiled as :func:`~pinped.transcription.codegen.compile_functions`
    says. The node expressions do not depend on the node count, so the problems of a grid
    continuation share them: the functions of the same c and L (the same serialization) are
    derived, compiled and loaded once per process and reused (the same objects, hence the same
    values), and each function is compiled or loaded once (``info["reused"]``: how many came from
    this process's earlier builds)."""
    key = hashlib.sha256(ca.Function("node", [w, p], [c, L]).serialize().encode()).hexdigest()
    entry = _NODE_FUNCTIONS.get(key)
    if entry is None:
        lam = ca.SX.sym("lam", c.shape[0])
        sigma = ca.SX.sym("sigma")
        Hl = ca.tril(ca.hessian(sigma * L + ca.dot(lam, c), w)[0])
        entry = dict(symbolic=dict(c=ca.Function("c", [w, p], [c]), L=ca.Function("L", [w, p], [L]),
                                   g=ca.Function("g", [w, p], [ca.densify(ca.gradient(L, w))]),
                                   J=ca.Function("J", [w, p], [ca.jacobian(c, w)]),
                                   H=ca.Function("H", [w, p, sigma, lam], [Hl])),
                     compiled={})  # name -> compiled Function, or None where compiling failed
        _NODE_FUNCTIONS[key] = entry
        while len(_NODE_FUNCTIONS) > _NODE_FUNCTIONS_KEPT:
            _NODE_FUNCTIONS.popitem(last=False)
    _NODE_FUNCTIONS.move_to_end(key)
    symbolic, compiled = entry["symbolic"], entry["compiled"]
    chosen = codegen.chosen_functions(symbolic, codegen_option, N)
    missing = {k: symbolic[k] for k in chosen if k not in compiled}
    out, info = codegen.compile_functions(missing, "all", N) if missing else ({}, dict(cache_hits=0, compile_s=0.0))
    compiled.update({k: out[k] if info["compiled"][k] else None for k in missing})
    use = {k for k in chosen if compiled[k] is not None}
    funs = {k: compiled[k] if k in use else f for k, f in symbolic.items()}
    return funs, dict(mode=codegen.mode(codegen_option), compiled={k: k in use for k in symbolic},
                      cache_hits=info["cache_hits"], compile_s=info["compile_s"], reused=len(chosen) - len(missing))


class LinearRows:
    """Rows of the linear constraints A x = b, in triplets (``rows``, ``cols``, ``vals``) and ``b``."""

    def __init__(self):
        self.rows, self.cols, self.vals, self.b = [], [], [], []

    def add(self, terms, rhs):
        """One row sum_j val_j x[col_j] = rhs; ``terms``: (col, val) pairs."""
        r = len(self.b)
        for col, val in terms:
            self.rows.append(r)
            self.cols.append(col)
            self.vals.append(val)
        self.b.append(rhs)


def trapezoid_defects(rows, model, lay, N, h):
    """The trapezoidal defects of eq. 7 on every interval (the linear part of Z), node-major: for
    each independent coordinate q_{k+1} - q_k - h/2 (v_k + v_{k+1}) and v_{k+1} - v_k - h/2 (qdd_k +
    qdd_{k+1}), for each activation a_{k+1} - a_k - h/2 (adot_k + adot_{k+1}); the dependent
    coordinates follow from the closures at every node."""
    nw = lay.size
    for k in range(N - 1):
        o0, o1 = k * nw, (k + 1) * nw
        for i in model.independent:
            iq, iv, ia = lay.q.start + i, lay.v.start + i, lay.qdd.start + i
            rows.add([(o1 + iq, 1.0), (o0 + iq, -1.0), (o0 + iv, -h / 2), (o1 + iv, -h / 2)], 0.0)
            rows.add([(o1 + iv, 1.0), (o0 + iv, -1.0), (o0 + ia, -h / 2), (o1 + ia, -h / 2)], 0.0)
        for j in range(lay.nm):
            ia, id_ = lay.a.start + j, lay.adot.start + j
            rows.add([(o1 + ia, 1.0), (o0 + ia, -1.0), (o0 + id_, -h / 2), (o1 + id_, -h / 2)], 0.0)


def boundary_conditions(rows, problem, N):
    """The problem's initial, final and periodicity equalities as rows (on independent coordinates
    and node variables; ProblemError on a dependent coordinate, which would make the Jacobian rank
    deficient); returns their names ("initial q:x", "final v:y", "periodic a:z"), one per row."""
    model, lay = problem.model, problem.layout
    nw, ind = lay.size, model.independent
    dep = set(range(model.nq)) - set(ind)
    dep_names = {f"{kind}:{model.coordinate_names[i]}" for i in dep for kind in ("q", "v", "qdd")}

    def check_cond(name, what):
        if name in dep_names:
            raise ProblemError(
                f"{what} on '{name}': that coordinate is determined by the loop closures; put "
                f"conditions on the independent coordinates ({', '.join(model.coordinate_names[i] for i in ind)})")
        return lay.index(name)

    names = []
    for name, val in problem.initial_values.items():
        rows.add([(check_cond(name, "initial condition"), 1.0)], val)
        names.append(f"initial {name}")
    for name, val in problem.final_values.items():
        rows.add([((N - 1) * nw + check_cond(name, "final condition"), 1.0)], val)
        names.append(f"final {name}")
    for name, off in problem.periodic_offsets.items():
        j = check_cond(name, "periodicity")
        rows.add([((N - 1) * nw + j, 1.0), (j, -1.0)], off)
        names.append(f"periodic {name}")
    return names


class Transcription(NLP):
    """The NLP of a Problem. Build once; evaluate many times (preallocated patterns)."""

    def __init__(self, problem, codegen_option=None, dynamics=None):
        """``codegen_option``: compile the CasADi functions to C: True (all), False (none), 'auto'
        (where it pays), or None (default): the ``PINPED_CODEGEN`` environment variable (default
        'auto'; no compilation without a compiler). See :mod:`pinped.transcription.codegen`.
        ``dynamics``: 'pinocchio' (RNEA and its Jacobian from Pinocchio, its Hessian by
        :func:`~pinped.transcription.rnea.rnea_hessians`) or 'casadi' (the whole residual a CasADi
        expression, :func:`~pinped.transcription.rnea.symbolic_rnea`, exact derivatives, no
        per-node Python loop), 'auto' (CasADi when C code generation is available, else Pinocchio);
        None: ``PINPED_DYNAMICS``, default :data:`DEFAULT_DYNAMICS`."""
        self.problem = problem
        self._init_args = (problem, codegen_option, dynamics)
        model = problem.model
        self.model = model
        self.layout = lay = problem.layout
        self.N = N = problem.nodes
        self.nw = nw = lay.size
        self.n_coord = n = model.nq
        self.h = h = problem.duration / (N - 1)
        self.times = problem.times
        self._pin_data = model.pin.createData()
        dynamics = (dynamics or os.environ.get("PINPED_DYNAMICS", DEFAULT_DYNAMICS)).strip().lower()
        if dynamics not in ("pinocchio", "casadi", "auto"):
            raise ProblemError(f"dynamics '{dynamics}': expected 'pinocchio', 'casadi' or 'auto' (PINPED_DYNAMICS)")
        if dynamics == "auto":  # CasADi's exact residual pays only compiled
            dynamics = "casadi" if codegen.enabled(codegen_option) else "pinocchio"
        self.dynamics = dynamics
        self._pin_dynamics = dynamics == "pinocchio"

        # ---- per-node CasADi functions -------------------------------------------------------
        w = ca.SX.sym("w", nw)
        t = ca.SX.sym("t")
        wq = ca.SX.sym("wq")  # quadrature weight of the node
        wf = ca.SX.sym("wf")  # 1 at the last node, else 0
        p = ca.vertcat(t, wq, wf)
        node, c_cas = node_residual(problem, w, t, symbolic_dynamics=not self._pin_dynamics)
        self.nc = nc = c_cas.shape[0]
        L, self._goal_funs = node_cost(problem, node, w, p, wq, wf)
        funs, self.codegen_info = node_functions(w, p, c_cas, L, codegen_option, N)
        Jc, Hl = funs["J"].sparsity_out(0), funs["H"].sparsity_out(0)
        self._nnz_J = Jc.nnz()
        self._nnz_H = Hl.nnz()

        tw = quadrature_weights(problem.quadrature, N, h)
        wfin = np.zeros(N)
        wfin[-1] = 1.0
        self.P = np.vstack([self.times, tw, wfin])
        # evaluation buffers (node-major = column-major (size, N)), bound once to the mapped functions
        self._x = np.zeros(N * nw)
        self._p = np.ascontiguousarray(self.P.T).ravel()
        self._sigma = np.ones(N)
        self._lam = np.zeros(N * nc)
        self._ev = {k: _Batched(f, N, [self._x, self._p] + ([self._sigma, self._lam] if k == "H" else []))
                    for k, f in funs.items()}
        X = self._x.reshape(N, nw)
        self._X = X
        self._node_views = [(X[k, lay.q], X[k, lay.v], X[k, lay.qdd]) for k in range(N)]
        self._tau = np.empty((N, n))
        self._G = np.empty((N, 3, n, n))  # Pinocchio's (dtau/dq, dtau/dv, M) at every node

        # ---- node-block patterns (CasADi part U Pinocchio dynamics block) --------------------
        pj = _Pattern()
        jr, jc_ = Jc.get_triplet()
        self._map_J_cas = pj.add(jr, jc_)
        dyn_cols = np.r_[lay.q.start:lay.qdd.stop]
        rr, cc = np.meshgrid(np.arange(n), dyn_cols, indexing="ij")
        if not self._pin_dynamics:  # no Pinocchio block
            rr, cc = rr[:0], cc[:0]
        self._map_J_pin = pj.add(rr.ravel(), cc.ravel())
        bjr, bjc = pj.arrays()
        # gather of the dynamics block [dtau/dq, dtau/dv, M] (row-major, M mirrored) from self._G
        blk, col = np.divmod(cc.ravel() - dyn_cols[0], n)
        row = rr.ravel()
        sym_r, sym_c = np.where(blk == 2, np.minimum(row, col), row), np.where(blk == 2, np.maximum(row, col), col)
        self._gather_J_pin = (blk * n + sym_r) * n + sym_c
        ph = _Pattern()
        hr, hc = Hl.get_triplet()
        self._map_H_cas = ph.add(hr, hc)
        rr, cc = np.meshgrid(dyn_cols, dyn_cols, indexing="ij")
        low = (rr >= cc) & self._pin_dynamics
        self._pin_H_sel = (rr[low] - dyn_cols[0], cc[low] - dyn_cols[0])
        self._map_H_pin = ph.add(rr[low], cc[low])
        bhr, bhc = ph.arrays()
        self._nnzJ_block, self._nnzH_block = len(bjr), len(bhr)

        # ---- linear constraints A x = b: the defects (eq. 7), then the boundary conditions ----------
        rows = LinearRows()
        trapezoid_defects(rows, model, lay, N, h)
        self.n_defects = len(rows.b)
        self.boundary_names = boundary_conditions(rows, problem, N)
        self.A = sp.csr_matrix((rows.vals, (rows.rows, rows.cols)), shape=(len(rows.b), N * nw))
        self.b = np.array(rows.b)

        # ---- global NLP description ----------------------------------------------------------
        self.n = N * nw
        self.m_nodes = N * nc
        self.m = self.m_nodes + len(self.b)
        lo, hi = problem.variable_bounds()
        self.x_lb = np.tile(lo, N)
        self.x_ub = np.tile(hi, N)
        ko = np.arange(N)[:, None]
        Acoo = self.A.tocoo()
        self.jac_rows = np.concatenate([(ko * nc + bjr[None, :]).ravel(), self.m_nodes + Acoo.row])
        self.jac_cols = np.concatenate([(ko * nw + bjc[None, :]).ravel(), Acoo.col])
        self._A_vals = Acoo.data
        self.hess_rows = (ko * nw + bhr[None, :]).ravel()
        self.hess_cols = (ko * nw + bhc[None, :]).ravel()

    def __reduce__(self):
        """Pickled as its problem and options (the CasADi buffers are not picklable): unpickling
        rebuilds the transcription (compiled functions come from the cache)."""
        return (type(self), self._init_args)

    # ---- helpers ------------------------------------------------------------------------------
    def W(self, x):
        """Node-major x -> (nw, N) array of node vectors."""
        return np.asarray(x, float).reshape(self.N, self.nw).T

    # ---- NLP callbacks --------------------------------------------------------------------------
    # Each callback copies x into the bound buffer, runs the mapped CasADi function and returns a new
    # array (the caller's to keep).
    def _load(self, x):
        self._x[:] = x

    def objective(self, x):
        self._load(x)
        return float(np.sum(self._ev["L"]()[0]))

    def gradient(self, x):
        self._load(x)
        return self._ev["g"]()[0].copy()

    def constraints(self, x):
        self._load(x)
        out = np.empty(self.m)
        C = out[: self.m_nodes].reshape(self.N, self.nc)
        C[:] = self._ev["c"]()[0].reshape(self.N, self.nc)
        if self._pin_dynamics:
            pm, d, tau, rnea = self.model.pin, self._pin_data, self._tau, pin.rnea
            for k, (q, v, a) in enumerate(self._node_views):
                tau[k] = rnea(pm, d, q, v, a)
            C[:, : self.n_coord] += tau
        out[self.m_nodes:] = self.A @ self._x - self.b
        return out

    def jacobian(self, x):
        self._load(x)
        N, nb = self.N, self._nnzJ_block
        out = np.empty(N * nb + len(self._A_vals))
        vals = out[: N * nb].reshape(N, nb)
        vals.fill(0.0)
        vals[:, self._map_J_cas] = self._ev["J"]()[0].reshape(N, -1)
        if self._pin_dynamics:
            pm, d, G, deriv = self.model.pin, self._pin_data, self._G, pin.computeRNEADerivatives
            for k, (q, v, a) in enumerate(self._node_views):
                G[k] = deriv(pm, d, q, v, a)
            vals[:, self._map_J_pin] += G.reshape(N, -1)[:, self._gather_J_pin]
        out[N * nb:] = self._A_vals
        return out

    def hessian(self, x, lam, sigma=1.0):
        self._load(x)
        self._lam[:] = np.asarray(lam, float)[: self.m_nodes]
        self._sigma.fill(sigma)
        N, n = self.N, self.n_coord
        out = np.zeros(N * self._nnzH_block)
        vals = out.reshape(N, -1)
        vals[:, self._map_H_cas] = self._ev["H"]()[0].reshape(N, -1)
        if self._pin_dynamics:
            lay, X = self.layout, self._X
            Lam = self._lam.reshape(N, self.nc)[:, :n].T
            r, c = self._pin_H_sel
            H = rnea_hessians(self.model.pin, self._pin_data, X[:, lay.q].T, X[:, lay.v].T, X[:, lay.qdd].T, Lam)
            vals[:, self._map_H_pin] += H[:, r, c]
        return out

    # ---- inspection -------------------------------------------------------------------------------
    def goal_values(self, x):
        """Value of each goal term (weighted) at x: {name: value}."""
        W = self.W(x)
        return {name: float(weight * np.sum(np.asarray(f(W, self.P)))) for name, weight, f in self._goal_funs}

    def variable_scale(self, x):
        """One factor per variable kind (a column of the node layout): max(1, largest |value| of
        that kind over the nodes of x), tiled over the nodes; e.g. the pedal forces' factor is
        their peak in newtons, the excitations' 1."""
        W = np.abs(np.asarray(x, float).reshape(self.N, self.nw))
        return np.tile(np.maximum(1.0, W.max(axis=0)), self.N)

    def variable_name(self, i):
        """'name@node' of decision variable i."""
        k, j = divmod(int(i), self.nw)
        return f"{self.layout.names[j]}@{k}"

    def constraint_name(self, i):
        """What constraint row i is: 'dynamics <coordinate>', 'closure <k>' (position, velocity,
        acceleration), 'activation <muscle>' at 'node k (t = ... s)', or a linear row (collocation
        defect, initial, final or periodic condition) by its number."""
        i = int(i)
        if i >= self.m_nodes:
            r = i - self.m_nodes
            what = "collocation defect" if r < self.n_defects else "initial, final or periodic condition"
            return f"linear row {r} ({what})"
        k, r = divmod(i, self.nc)
        model, n = self.model, self.n_coord
        nl = model.n_closure if model.loops else 0
        if r < n:
            name = f"dynamics {model.coordinate_names[r]}"
        elif r < n + 3 * nl:
            name = f"{('position', 'velocity', 'acceleration')[(r - n) // nl]} closure {(r - n) % nl}"
        else:
            name = f"activation {model.muscles[r - n - 3 * nl].name}"
        return f"{name} at node {k} (t = {self.times[k]:.4g} s)"

    def jacobian_matrix(self, x):
        return sp.csr_matrix((self.jacobian(x), (self.jac_rows, self.jac_cols)), shape=(self.m, self.n))
