"""The numerical-gradient (single-shooting) baseline of Kaplan & Heegaard 2001, section 3, eq. 4.

Unknowns: only the controls at the N nodes, ``U`` of shape (N, nu) (torques in N m, node by node;
flattened row-major for the optimizer), with the problem's control bounds. The states come from
integrating the closed-chain equations of motion forward from the initial state.

Integrator: the SAME implicit trapezoidal rule as the collocation (:mod:`pinped.transcription.collocation`).
Node 0 solves the node equations (multibody residual via Pinocchio ``rnea``, loop closures at
position, velocity and acceleration level) for every variable the initial conditions leave free;
step k -> k+1 solves the node equations of node k+1 together with the trapezoidal defects of
interval k (rows taken from the transcription's linear constraints ``A``) for every non-control
variable of node k+1. Each step is solved to a scaled residual <= ``newton_tol`` (1e-11, relative
to the largest terms, see ``_Residual.error``), then corrected once more (to rounding level). The
trajectory is then a point x(U) where every collocation constraint holds to that tolerance, and the
cost is the transcription's objective at x(U) (same goals and quadrature weights): the shooting
method and the collocation minimize the same discrete cost over the same feasible set, only the
unknowns differ. The tests check both (constraint violation <= 1e-9, costs equal to rounding).

Step solvers. A plain integration (:meth:`Shooting.simulate`) uses Newton on the independent
coordinate and speed only, every iterate projected on the node equations (position closure by
Newton, then the linear velocity closure and the linear system for accelerations and closure
forces), with backtracking: robust near the legs' near-singular full extension, where the
trapezoidal step equations are badly conditioned on coarse grids; if that fails, a scan of the
independent speed brackets the root of the step equations nearest the prediction (on 11- and
21-node grids the step across full extension can have no root near it: a fold). The motion must
stay on the assembly branch of the initial configuration (sign of det dphi/dq_dep of each leg; a
leg through full extension into hyperextension is rejected). The exact step Jacobians (CasADi for closures and defects,
Pinocchio's ``computeRNEADerivatives`` for the multibody rows) are inverted and kept.

Gradient: forward differences (eq. 4), one extra integration per control value, with step
h_i = ``fd_step`` * max(1, |U_i|), fd_step = sqrt(machine epsilon) (backwards where a forward step
would leave the bounds). A perturbation of the control at node k changes nodes k..N-1 only, so that
integration restarts from the stored node k-1, predicts each node from the unperturbed trajectory
and corrects it by simplified Newton with the stored inverse Jacobians (the robust solver where
that does not contract). This is what a careful implementation of the method does; it makes the
baseline faster, never slower. Minimizer: scipy L-BFGS-B with 100 correction pairs (at 51 nodes,
fd step 1e-6, it needed 223 iterations against 368 with 30 and 925 with scipy's default 10),
restarted from its last iterate if it stops on its own with progress. Controls without a trajectory
(no root of a step on the branch) get FAILED_OBJECTIVE, so that the line search backs off.

Supported problems: torque-driven (no muscles), initial values on all independent coordinates and
speeds, no final or periodicity conditions and no state bounds (shooting would need penalties there).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin
from scipy.optimize import brentq, minimize

from ..errors import ProblemError, SolverError
from ..goals import NodeSymbols
from ..model.kinematics import SymbolicKinematics
from ..transcription import Transcription


def _node_residual(problem, w):
    """CasADi node equations without the RNEA term (added from Pinocchio): ``-B u - Jphi^T f`` (n),
    then ``phi, Jphi v, Jphi qdd + dJphi v`` (3 n_closure); the same rows as the transcription's."""
    model, lay = problem.model, problem.layout
    q, v, qdd, f = w[lay.q], w[lay.v], w[lay.qdd], w[lay.f]
    tau = ca.SX.zeros(model.nq)
    for i, tq in enumerate(problem.torques):
        tau[model.coordinate_index(tq.coordinate)] += w[lay.u_torque][i]
    rows = []
    if model.loops:
        phi = SymbolicKinematics(model, q).closure()
        J = ca.jacobian(phi, q)
        tau += J.T @ f
        vel = J @ v
        rows = [phi, vel, ca.jtimes(vel, q, v) + J @ qdd]
    return ca.vertcat(-tau, *rows)


def _objective_function(problem, P):
    """CasADi Function x (N*nw, node-major) -> sum_k L(node_k, P[:, k]), the transcription's cost:
    each goal's integrand times the node's quadrature weight P[1, k], its final term times P[2, k]."""
    lay = problem.layout
    w, t, wq, wf = ca.SX.sym("w", lay.size), ca.SX.sym("t"), ca.SX.sym("wq"), ca.SX.sym("wf")
    node = NodeSymbols(lay, w, t)
    L = ca.SX(0)
    for goal, weight in problem.goals:
        li, lf = goal.integrand(node), goal.final(node)
        L += weight * ((wq * li if li is not None else 0) + (wf * lf if lf is not None else 0))
    per_node = ca.Function("L", [w, ca.vertcat(t, wq, wf)], [L]).map(problem.nodes)
    x = ca.MX.sym("x", lay.size * problem.nodes)
    total = ca.sum2(per_node(ca.reshape(x, lay.size, problem.nodes), ca.DM(P)))
    return ca.Function("shooting_cost", [x], [total])


def _check_supported(problem):
    where = f"problem '{problem.name}'"
    if problem.muscles:
        raise ProblemError(f"{where}: the shooting baseline supports torque-driven problems only (no muscles)")
    if problem.final_values or problem.periodic_offsets:
        raise ProblemError(f"{where}: the shooting baseline cannot impose final or periodicity conditions")
    if problem.loads:
        raise ProblemError(f"{where}: the shooting baseline does not apply loads "
                           f"({', '.join(ld.name for ld in problem.loads)}); use the collocation solvers")
    lay = problem.layout
    state_bounds = [nm for nm in problem.bounds if not nm.startswith("u:")]
    if state_bounds:
        raise ProblemError(f"{where}: the shooting baseline cannot impose state bounds "
                           f"({', '.join(state_bounds)})")
    names = problem.model.coordinate_names
    need = {f"{k}:{names[i]}" for i in problem.model.independent for k in ("q", "v")}
    missing = sorted(need - set(problem.initial_values))
    if missing:
        raise ProblemError(f"{where}: the shooting baseline needs initial values of {', '.join(missing)}")
    if not lay.nt:
        raise ProblemError(f"{where}: no controls to optimize")


#: relative forward-difference step: sqrt(machine epsilon), the textbook choice for forward differences
FD_STEP = float(np.sqrt(np.finfo(float).eps))
#: objective (with a zero gradient) reported to L-BFGS-B for controls whose implicit steps have no
#: solution (e.g. the crank driven backwards so fast that a step folds): its line search then backs off
FAILED_OBJECTIVE = 1e10
#: last-resort scan of a step (see Shooting._step_scan): half-width (rad/s or m/s) and points a side
SCAN_SPAN, SCAN_POINTS = 20.0, 80
#: a trusted prediction must land within this distance of the solution (rad or m), else the robust path
TRUST_RADIUS = 1e-2


class _Buffered:
    """A CasADi Function called through preallocated numpy buffers (``Function.buffer``): about
    10x less call overhead than ``fun(*args)`` with numpy inputs. Returns copies of the outputs,
    each dense in numpy's layout."""

    def __init__(self, fun):
        self.buf, self.trigger = fun.buffer()
        self.args = [np.zeros(fun.nnz_in(i)) for i in range(fun.n_in())]
        self.res = [np.zeros(fun.nnz_out(i)) for i in range(fun.n_out())]
        self.shapes = [fun.size_out(i) for i in range(fun.n_out())]
        for i, a in enumerate(self.args):
            self.buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            if fun.nnz_out(i) != self.shapes[i][0] * self.shapes[i][1]:
                raise RuntimeError("buffered CasADi outputs must be dense")
            self.buf.set_res(i, memoryview(r))

    def __call__(self, *inputs):
        for a, x in zip(self.args, inputs):
            a[:] = x
        self.trigger()
        return [r.reshape(sh[::-1]).T.copy() if sh[1] > 1 else r.copy() for r, sh in zip(self.res, self.shapes)]


class _Residual:
    """Residual (CasADi rows + Pinocchio RNEA on the first n rows) of one node and its exact
    Jacobian with respect to the node variables ``cols``; ``fun`` returns (rows, Jacobian) of the
    CasADi part, ``fun_r`` (optional) the rows only."""

    def __init__(self, fun, cols, n, pm, fun_r=None):
        self.fun = _Buffered(fun)
        self.fun_r = _Buffered(fun_r) if fun_r is not None else None
        self.cols, self.n, self.pm = np.asarray(cols), n, pm
        self.data = pm.createData()
        pos = {c: i for i, c in enumerate(self.cols)}
        self.dyn_src = np.array([j for j in range(3 * n) if j in pos], int)  # columns of [dq dv M]
        self.dyn_dst = np.array([pos[j] for j in self.dyn_src], int)  # their positions among cols
        self.lower = np.tril_indices(n, -1)
        self.evaluations = 0

    def __call__(self, w, *args):
        """(residual, Jacobian)."""
        n, d = self.n, self.data
        r, J = self.fun(w, *args)
        dq, dv, M = pin.computeRNEADerivatives(self.pm, d, w[:n], w[n:2 * n], w[2 * n:3 * n])
        r[:n] += d.tau
        M[self.lower] = M.T[self.lower]  # Pinocchio fills the upper triangle only
        J[:n, self.dyn_dst] += np.hstack([dq, dv, M])[:, self.dyn_src]
        self.evaluations += 1
        return r, J

    def error(self, r, w):
        """Scaled |r|_inf: |r|_inf / max(1, |w|_inf, |v|_inf^2), the size of the largest terms the
        rows sum (closure forces and torques in the multibody rows, v^2 terms at acceleration level),
        so that the test is not below their rounding error."""
        n = self.n
        return np.abs(r).max() / max(1.0, np.abs(w).max(), np.abs(w[n:2 * n]).max() ** 2)

    def residual(self, w, *args):
        n = self.n
        (r,) = self.fun_r(w, *args)
        r[:n] += pin.rnea(self.pm, self.data, w[:n], w[n:2 * n], w[2 * n:3 * n])
        self.evaluations += 1
        return r


def _square_blocks(A):
    """(rows, cols) index pairs of the connected components of the nonzero pattern of A (square
    blocks, e.g. one per loop of independent legs); [(all rows, all cols)] if a block is not square."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    m, n = A.shape
    nz = np.abs(A) > 1e-12 * max(1.0, np.abs(A).max())
    graph = csr_matrix(np.block([[np.zeros((m, m)), nz], [nz.T, np.zeros((n, n))]]))
    k, label = connected_components(graph, directed=False)
    blocks = [(np.flatnonzero(label[:m] == i), np.flatnonzero(label[m:] == i)) for i in range(k)]
    blocks = [(r, c) for r, c in blocks if len(r) or len(c)]
    if any(len(r) != len(c) for r, c in blocks):
        return [(np.arange(m), np.arange(n))]
    return blocks


def _newton(res, w, args, tol, max_iter):
    """Newton on res(w, *args) = 0 over res.cols from w (a copy); None if it does not converge."""
    w = w.copy()
    r, J = res(w, *args)
    for _ in range(max_iter):
        if res.error(r, w) <= tol:
            return w
        w[res.cols] -= np.linalg.solve(J, r)
        r, J = res(w, *args)
    return w if res.error(r, w) <= tol else None


class Shooting:
    """Control-only formulation of a Problem: ``simulate(U)`` -> node trajectory, ``cost(U)``,
    ``gradient(U)`` by forward differences. ``nlp`` (a Transcription) supplies the defect rows and
    the objective; built from ``problem`` when not given."""

    def __init__(self, problem, nlp=None, newton_tol=1e-11, newton_max_iter=20, fd_step=FD_STEP):
        _check_supported(problem)
        self.problem = problem
        self.nlp = nlp or Transcription(problem)
        lay = self.layout = problem.layout
        self.N, self.nw = problem.nodes, lay.size
        self.nu = lay.u.stop - lay.u.start
        self.ctrl = np.arange(lay.u.start, lay.u.stop)
        lo, hi = problem.variable_bounds()
        self.lower = np.tile(lo[self.ctrl], self.N)
        self.upper = np.tile(hi[self.ctrl], self.N)
        self.fd_step = fd_step
        model = problem.model
        n = model.nq
        free = np.setdiff1d(np.arange(self.nw), self.ctrl)
        self.initial = {lay.index(nm): val for nm, val in problem.initial_values.items()}
        free0 = np.setdiff1d(free, list(self.initial))

        w1, w0 = ca.SX.sym("w1", self.nw), ca.SX.sym("w0", self.nw)
        c = _node_residual(problem, w1)
        nd = self.nlp.n_defects // (self.N - 1)  # defect rows of one interval (interval 0 first)
        A = self.nlp.A[:nd].toarray()
        if A.shape[1] > 2 * self.nw and np.any(A[:, 2 * self.nw:]):
            raise RuntimeError("transcription defects of interval 0 reach beyond nodes 0 and 1")
        D0, D1 = A[:, :self.nw], A[:, self.nw:2 * self.nw]
        if nd and np.any(self.nlp.b[:nd]):
            raise RuntimeError("unexpected right-hand side of the trapezoidal defects")
        r = ca.vertcat(c, ca.mtimes(ca.DM(D0), w0) + ca.mtimes(ca.DM(D1), w1))
        if r.shape[0] != len(free) or c.shape[0] != len(free0):
            raise ProblemError(f"problem '{problem.name}': {r.shape[0]} step equations for {len(free)} "
                               f"unknowns; the shooting step is not square")
        self._step = _Residual(
            ca.Function("shoot_step", [w1, w0], [r, ca.densify(ca.jacobian(r, w1[free.tolist()]))]),
            free, n, model.pin, fun_r=ca.Function("shoot_step_r", [w1, w0], [r]))
        self._init = _Residual(
            ca.Function("shoot_init", [w1], [c, ca.densify(ca.jacobian(c, w1[free0.tolist()]))]),
            free0, n, model.pin)
        self._base = None  # (U, W, inverse step Jacobians) of the last full integration
        self._cost = _Buffered(_objective_function(problem, self.nlp.P))
        self.tol, self.max_iter = newton_tol, newton_max_iter
        self._pin_data = model.pin.createData()
        self._kin = None
        if model.loops:
            qs, vs = ca.SX.sym("q", n), ca.SX.sym("v", n)
            phi = SymbolicKinematics(model, qs).closure()
            Jphi = ca.jacobian(phi, qs)
            self._kin = _Buffered(ca.Function("shoot_closure", [qs, vs], [
                phi, ca.densify(Jphi), ca.densify(ca.jtimes(Jphi @ vs, qs, vs))]))
            self._closure_jacobian = _Buffered(ca.Function("shoot_closure_jacobian", [qs], [ca.densify(Jphi)]))
        self._lower = np.tril_indices(n, -1)
        self._branch = self._blocks = None  # assembly branch of the initial node (see _check_branch)
        self._B = np.zeros((n, lay.nt))
        for j, tq in enumerate(problem.torques):
            self._B[model.coordinate_index(tq.coordinate), j] = 1.0
        self._ind = np.asarray(model.independent, int)
        self._dep = np.setdiff1d(np.arange(n), self._ind)
        self.integrations = 0  # forward integrations (full or partial)
        self.node_solves = 0  # node solves, summed over all integrations
        self.fallbacks = 0  # perturbed steps that needed the robust solver
        self.scans = 0  # steps that needed the last-resort scan

    # ---- one node ---------------------------------------------------------------------------------
    def _project(self, w):
        """Fill the dependent coordinates, their speeds, all accelerations and the closure forces
        of node vector w (in place) from its independent coordinates, speeds and controls: the
        node equations solved exactly. Position closure by Newton on the dependent coordinates from
        w's configuration (steps limited to 0.5 rad, as :func:`~pinped.model.kinematics.solve_closure`,
        so the branch is kept), then the linear velocity closure and the linear system
        [M -Jphi^T; Jphi 0] [qdd; f] = [B u - nle; -dJphi v]."""
        lay, model, d = self.layout, self.problem.model, self._pin_data
        pm, dep, ind = model.pin, self._dep, self._ind
        q, v = w[lay.q].copy(), w[lay.v].copy()
        J, dJv = np.zeros((0, model.nq)), np.zeros(0)
        if self._kin is not None:
            err = np.inf
            for _ in range(50):
                phi, J, _ = self._kin(q, v)
                err = np.max(np.abs(phi))
                if err <= 1e-13:
                    break
                step = np.linalg.solve(J[:, dep], -phi)
                q[dep] += step * min(1.0, 0.5 / max(np.max(np.abs(step)), 1e-300))
            if err > 1e-10:
                raise SolverError(f"shooting integrator: loop closures fail (residual {err:.2e} m)")
            self._check_branch(J)
            v[dep] = -np.linalg.solve(J[:, dep], J[:, ind] @ v[ind])
            _, J, dJv = self._kin(q, v)
        M = pin.crba(pm, d, q)
        M[self._lower] = M.T[self._lower]
        rhs = np.concatenate([self._B @ w[lay.u_torque] - pin.nonLinearEffects(pm, d, q, v), -dJv])
        nf = J.shape[0]
        sol = np.linalg.solve(np.block([[M, -J.T], [J, np.zeros((nf, nf))]]), rhs)
        w[lay.q], w[lay.v], w[lay.qdd], w[lay.f] = q, v, sol[:model.nq], sol[model.nq:]
        return w

    def _check_branch(self, J):
        """Raise SolverError if the closure Jacobian J shows another assembly branch than the
        initial node's. The branch is the sign of det dphi/dq_dep of each independent block (each
        leg's loop here): a sign flips only through a singular configuration (a leg at full
        extension, then hyperextended). The first call (at the initial node) records the signs."""
        Jd = J[:, self._dep]
        if self._branch is None:
            self._blocks = _square_blocks(Jd)
            self._branch = self._block_signs(Jd)
        elif self._block_signs(Jd) != self._branch:
            raise SolverError("shooting integrator: the motion leaves the initial assembly branch")

    def _block_signs(self, Jd):
        signs = []
        for r, c in self._blocks:
            B = Jd[r][:, c]
            det = B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0] if B.shape == (2, 2) else np.linalg.det(B)
            signs.append(np.sign(det))
        return signs

    def _initial_node(self, u0):
        model, lay = self.problem.model, self.layout
        self._branch = None  # set by the first projection: the branch of the reference pose
        w = np.zeros(self.nw)
        w[lay.q] = model.reference_pose
        for j, val in self.initial.items():
            w[j] = val
        w[self.ctrl] = u0
        w = _newton(self._init, self._project(w), (), self.tol, self.max_iter)
        if w is None:
            raise SolverError(f"shooting integrator: the initial node equations do not converge to {self.tol:g}")
        return w

    def _step_robust(self, w_pred, w_prev):
        """Node k+1 from node k = w_prev: Newton on the independent coordinates and speeds only,
        every iterate projected on the node equations (:meth:`_project`), the defects of the
        interval as the outer residual, backtracking on |residual|_2. Robust near the legs'
        near-singular full extension; the closures stay on the branch of the previous node.
        Returns (w, step Jacobian at w)."""
        args = (w_prev,)
        w = self._project(w_pred.copy())
        r, J = self._step(w, *args)
        nr = np.linalg.norm(r)
        for _ in range(self.max_iter):
            if self._step.error(r, w) <= self.tol:  # one more Newton correction: down to rounding
                w[self._step.cols] -= np.linalg.solve(J, r)
                return w, J
            dz = np.linalg.solve(J, r)
            alpha = 1.0
            while True:
                wt = w.copy()
                wt[self._step.cols] -= alpha * dz
                try:
                    rt, Jt = self._step(self._project(wt), *args)
                    nt = np.linalg.norm(rt)
                except SolverError:  # the closures cannot follow this trial step: shorten it
                    nt = np.inf
                if nt < (1 - 1e-4 * alpha) * nr:
                    break
                alpha *= 0.5
                if alpha < 1e-6:
                    raise SolverError(f"shooting integrator: no step decreases the residual "
                                      f"(scaled residual {self._step.error(r, w):.2e})")
            w, r, J, nr = wt, rt, Jt, nt
        err = self._step.error(r, w)
        if err <= self.tol:
            return w, J
        raise SolverError(f"shooting integrator: a step did not converge to a scaled residual <= {self.tol:g} "
                          f"in {self.max_iter} iterations (residual {err:.2e})")

    def _step_solve(self, w_pred, w_prev):
        """:meth:`_step_robust` from w_pred; failing that, from w_pred's independent coordinates
        and speeds with node k's dependent coordinates; failing that, :meth:`_step_scan`."""
        try:
            return self._step_robust(w_pred, w_prev)
        except SolverError:
            pass
        lay = self.layout
        ind = np.concatenate([lay.q.start + self._ind, lay.v.start + self._ind, self.ctrl])
        w2 = w_prev.copy()
        w2[ind] = w_pred[ind]
        try:
            return self._step_robust(w2, w_prev)
        except SolverError:
            self.scans += 1
            return self._step_scan(w_pred, w_prev)

    def _step_scan(self, w_pred, w_prev):
        """Last resort, one independent coordinate: the defects reduce to one equation in the
        independent speed v of node k+1 (q = q_k + h/2 (v_k + v) solves the position defect). March v
        outward from the prediction on both sides (each point projected from its neighbour, so the
        closures follow continuously), over +-SCAN_SPAN in SCAN_POINTS steps a side, bracket the sign
        changes of the speed defect and take the root nearest the prediction (brentq), then polish
        by :meth:`_step_robust`. On coarse grids the step across a leg's full extension can have its
        only root far from the prediction (a fold of the step equations)."""
        if len(self._ind) != 1:
            raise SolverError("shooting integrator: a step did not converge (no scan with several "
                              "independent coordinates)")
        lay, h = self.layout, self.nlp.h
        iq, iv, ia = (sl.start + self._ind[0] for sl in (lay.q, lay.v, lay.qdd))
        qk, vk, ak = w_prev[iq], w_prev[iv], w_prev[ia]

        def point(v, start):
            w = start.copy()
            w[iv], w[iq] = v, qk + 0.5 * h * (vk + v)
            w = self._project(w)
            return w, v - vk - 0.5 * h * (ak + w[ia])

        v0 = w_pred[iv]
        dv = SCAN_SPAN / SCAN_POINTS
        w0, r0 = point(v0, w_pred)
        sides = [[v0, w0, r0], [v0, w0, r0]]  # last point marched on the + and - side
        for i in range(1, SCAN_POINTS + 1):
            for side, sign in zip(sides, (1.0, -1.0)):
                if side is None or side[0] is None:
                    continue
                v = v0 + sign * i * dv
                try:
                    w, r = point(v, side[1])
                except SolverError:
                    side[0] = None  # the closures cannot follow further on this side
                    continue
                if np.sign(r) != np.sign(side[2]):
                    start = side[1]
                    root = brentq(lambda x: point(x, start)[1], min(v, side[0]), max(v, side[0]), xtol=1e-13)
                    return self._step_robust(point(root, start)[0], w_prev)
                side[:] = [v, w, r]
        raise SolverError(f"shooting integrator: the step equations have no root within {SCAN_SPAN:g} rad/s "
                          f"of the predicted speed")

    def _step_near(self, w_pred, w_prev, Jinv):
        """Node k+1 predicted from a neighbouring trajectory: simplified Newton on all non-control
        variables with that trajectory's inverse step Jacobian ``Jinv``, always at least one
        correction (so that a perturbation below the tolerance still propagates); None unless the
        scaled residual at least halves every iteration and the configuration stays within
        TRUST_RADIUS of the prediction."""
        w = w_pred.copy()
        lay = self.layout
        prev = np.inf
        for _ in range(self.max_iter):
            r = self._step.residual(w, w_prev)
            err = self._step.error(r, w)
            if err > 0.5 * prev:
                return None
            w[self._step.cols] -= Jinv @ r
            if err <= self.tol:
                if np.max(np.abs(w[lay.q] - w_pred[lay.q])) > TRUST_RADIUS:
                    return None
                if self._kin is not None:
                    self._check_branch(self._closure_jacobian(w[lay.q])[0])
                return w
            prev = err
        return None

    # ---- integration ----------------------------------------------------------------------------
    def simulate(self, U):
        """Node trajectory W (N, nw) for controls U (N, nu): the initial node, then every step by
        :meth:`_step_robust` from a Taylor predictor. Keeps (U, W, inverse step Jacobians) for the
        perturbed integrations of :meth:`gradient`."""
        U = np.array(U, float).reshape(self.N, self.nu)
        lay, h = self.layout, self.nlp.h
        W = np.empty((self.N, self.nw))
        nf = len(self._step.cols)
        Jinv = np.zeros((self.N, nf, nf))
        W[0] = self._initial_node(U[0])
        for k in range(1, self.N):
            w = W[k - 1].copy()
            w[lay.q] += h * W[k - 1, lay.v] + 0.5 * h * h * W[k - 1, lay.qdd]
            w[lay.v] += h * W[k - 1, lay.qdd]
            w[self.ctrl] = U[k]
            W[k], J = self._step_solve(w, W[k - 1])
            Jinv[k] = np.linalg.inv(J)
        self.integrations += 1
        self.node_solves += self.N
        self._base = (U, W, Jinv)
        return W

    def _simulate_near(self, U, start):
        """Trajectory for controls U that differ from the last :meth:`simulate` call's only at
        nodes >= start: nodes < start copied, later ones predicted from the stored trajectory and
        solved by :meth:`_step_near` (robust step where that fails)."""
        _, B, Jinv = self._base
        W = np.empty_like(B)
        if start > 0:
            W[:start] = B[:start]
        else:
            W[0] = self._initial_node(U[0])
        for k in range(max(start, 1), self.N):
            w = B[k] + (W[k - 1] - B[k - 1])
            w[self.ctrl] = U[k]
            wk = self._step_near(w, W[k - 1], Jinv[k])
            if wk is None:
                self.fallbacks += 1
                wk = self._step_solve(w, W[k - 1])[0]
            W[k] = wk
        self.integrations += 1
        self.node_solves += self.N - max(start, 1) + (start == 0)
        return W

    def objective_of(self, W):
        """The objective at the node trajectory W (N, nw): the transcription's, evaluated by one
        buffered CasADi call (the tests check it equals ``nlp.objective``)."""
        return float(self._cost(W.ravel())[0][0])

    def cost(self, U):
        """The objective of controls U (N, nu): integrate, then evaluate."""
        return self.objective_of(self.simulate(U))

    def gradient(self, U, f0=None):
        """Forward-difference gradient (N*nu,) of the cost at U (eq. 4); f0: the cost at U if the
        last :meth:`simulate` call was at U."""
        U = np.array(U, float).reshape(self.N, self.nu)
        if f0 is None or self._base is None or not np.array_equal(self._base[0], U):
            f0 = self.objective_of(self.simulate(U))
        u = U.ravel()
        g = np.empty(u.size)
        for i in range(u.size):
            h = self.fd_step * max(1.0, abs(u[i]))
            if u[i] + h > self.upper[i]:
                h = -h
            up = u.copy()
            up[i] += h
            Wp = self._simulate_near(up.reshape(self.N, self.nu), i // self.nu)
            g[i] = (self.objective_of(Wp) - f0) / h
        return g

    def collocation_point(self, U):
        """Node-major x for the transcription: the shooting trajectory with controls U."""
        return self.simulate(U).ravel()


@dataclass
class ShootingOptions:
    """max_iter: L-BFGS-B iterations; max_time_s: wall-clock cap (checked after each iteration, so
    it may be exceeded by one iteration); target: stop once the objective is <= target; ftol, gtol:
    L-BFGS-B's own tests (0 disables them); fd_step: relative forward-difference step;
    newton_tol: absolute residual tolerance of each implicit step."""

    max_iter: int = 1000
    max_time_s: float = float("inf")
    target: float | None = None
    ftol: float = 1e-12
    gtol: float = 1e-9
    fd_step: float = FD_STEP
    newton_tol: float = 1e-11
    memory: int = 100


@dataclass
class ShootingResult:
    """U (N, nu) the last iterate; objective there; status one of 'target reached', 'iteration cap',
    'time cap' or 'L-BFGS-B: <its message>' (it converged by its own tests, or gave up and a restart
    made no progress); iterations (L-BFGS-B, over all restarts), evaluations (cost + gradient
    evaluations), failed_evaluations (controls without a trajectory, see FAILED_OBJECTIVE), restarts
    (of L-BFGS-B from its last iterate after it stopped on its own with progress),
    integrations (forward integrations incl. partial ones); history [(s, objective)] per iteration."""

    U: np.ndarray
    objective: float
    status: str
    reached_target: bool
    capped: bool
    iterations: int
    evaluations: int
    failed_evaluations: int
    restarts: int
    integrations: int
    wall_time_s: float
    unknowns: int
    history: list = field(default_factory=list)


def initial_controls(problem, x0):
    """Controls (N, nu) of a node-major collocation vector x0, clipped to the control bounds."""
    lay = problem.layout
    U = np.asarray(x0, float).reshape(problem.nodes, lay.size)[:, lay.u]
    lo, hi = problem.variable_bounds()
    return np.clip(U, lo[lay.u], hi[lay.u])


def solve_shooting(problem, U0, options=None, nlp=None, progress=None) -> ShootingResult:
    """Minimize the problem's cost over the controls from U0 (N, nu) by L-BFGS-B with
    forward-difference gradients; when L-BFGS-B stops on its own (e.g. its line search fails at
    controls without a trajectory) short of the target and caps, it is restarted from its last
    iterate with a fresh memory, as long as that makes progress. Wall time includes building the
    shooting functions. ``progress(elapsed_s, objective)``, if given, is called after every
    L-BFGS-B iteration."""
    o = options or ShootingOptions()
    t0 = time.perf_counter()
    sh = Shooting(problem, nlp, newton_tol=o.newton_tol, fd_step=o.fd_step)
    u0 = np.clip(np.asarray(U0, float).ravel(), sh.lower, sh.upper)
    if u0.size != sh.N * sh.nu:
        raise ProblemError(f"initial controls: {u0.size} values, the problem has {sh.N * sh.nu}")
    evals, failures = [0], [0]
    restarts = 0
    history = []
    state = {"stop": None}

    def fun(u):
        evals[0] += 1
        try:
            f = sh.objective_of(sh.simulate(u))
            return f, sh.gradient(u, f)
        except SolverError:  # no trajectory for these controls: make the line search back off
            failures[0] += 1
            return FAILED_OBJECTIVE, np.zeros_like(u)

    def callback(intermediate_result):
        f = float(intermediate_result.fun)
        el = time.perf_counter() - t0
        history.append((el, f))
        if progress is not None:
            progress(el, f)
        if o.target is not None and f <= o.target:
            state["stop"] = "target reached"
        elif el >= o.max_time_s:
            state["stop"] = "time cap"
        if state["stop"]:
            raise StopIteration

    f0 = sh.cost(u0)
    history.append((time.perf_counter() - t0, f0))
    x, f, nit, status = u0, f0, 0, None
    if o.target is not None and f0 <= o.target:
        status = "target reached"
    while status is None:  # L-BFGS-B, restarted from its last iterate while a restart makes progress
        res = minimize(fun, x, jac=True, method="L-BFGS-B", bounds=list(zip(sh.lower, sh.upper)),
                       callback=callback, options=dict(maxiter=o.max_iter - nit, maxfun=10 ** 9,
                                                       ftol=o.ftol, gtol=o.gtol, maxcor=o.memory))
        nit += int(res.nit)
        progress = float(res.fun) < f
        if float(res.fun) <= f:
            x, f = np.asarray(res.x), float(res.fun)
        if state["stop"]:
            status = state["stop"]
        elif nit >= o.max_iter:
            status = "iteration cap"
        elif res.success or not progress or time.perf_counter() - t0 >= o.max_time_s:
            status = f"L-BFGS-B: {res.message}" if res.success or not progress else "time cap"
        else:
            restarts += 1
    wall = time.perf_counter() - t0
    return ShootingResult(U=x.reshape(sh.N, sh.nu), objective=f, status=status,
                          reached_target=status == "target reached",
                          capped=status in ("iteration cap", "time cap"), iterations=nit,
                          evaluations=evals[0] + 1, failed_evaluations=failures[0], restarts=restarts,
                          integrations=sh.integrations, wall_time_s=wall, unknowns=sh.N * sh.nu,
                          history=history)
