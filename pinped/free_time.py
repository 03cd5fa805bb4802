"""Free final time for a transcribed problem: the duration T becomes the last unknown of the NLP.

:class:`FreeTimeNLP` wraps a built :class:`~pinped.transcription.Transcription` (made at a
duration T0) without changing it: x~ = (x, T). The grid stays uniform, h = T / (N - 1):

* cost: the transcription reads the quadrature weights and node times from its parameter buffer,
  so they are set to those of T before every evaluation (the integral terms scale with T / T0);
  dcost/dT = (integral part) / T; optionally the whole cost is divided by the displacement,
  written ``speed * T`` (exact wherever the average-speed row below holds, as in OpenSim Moco's
  effort "divided by displacement" with its average-speed goal);
* constraints: the node rows do not depend on T; the trapezoidal defects
  ``q_{k+1} - q_k - h/2 (v_k + v_{k+1})`` are linear rows A x = b whose h-entries (value -h0/2) are
  scaled by T / T0, which adds the column dc/dT = A_h0 x / T0 and the Hessian row
  d2(lam.c)/dT dx = A_h0^T lam / T0;
* ``average_speed=(coordinate, speed)``: one more linear row
  ``q(end) - q(start) - speed * T = 0`` (OpenSim Moco's MocoAverageSpeedGoal as an endpoint
  constraint);
* ``time_weight``: adds ``time_weight * T`` to the cost (minimum time).

The Jacobian gains one dense column and the Hessian one dense row (an arrowhead): solvers with a
general sparse factorization (IPOPT) take it as it is. Goals and loads must not depend on the time
t itself (their derivative through t_k = k T / (N - 1) is not formed): ProblemError otherwise.
"""
from __future__ import annotations

import dataclasses
import time

import casadi as ca
import numpy as np
import scipy.sparse as sp

from .errors import ProblemError
from .goals import NodeSymbols
from .transcription.nlp import NLP


def _check_time_independent(problem):
    lay = problem.layout
    w, t = ca.SX.sym("w", lay.size), ca.SX.sym("t")
    node = NodeSymbols(lay, w, t)
    for goal, _ in problem.goals:
        for part in (goal.integrand(node), goal.final(node)):
            if part is not None and ca.depends_on(ca.SX(part), t):
                raise ProblemError(f"free final time: goal '{goal.name}' of problem '{problem.name}' depends on the "
                                   "time t; only time-independent goals are supported with a free final time")
    for ld in problem.loads:
        val = ld.torque(node)
        if isinstance(val, ca.SX) and ca.depends_on(val, t):
            raise ProblemError(f"free final time: load '{ld.name}' of problem '{problem.name}' depends on the time t; "
                               "only time-independent loads are supported with a free final time")


class FreeTimeNLP(NLP):
    """The NLP of ``base`` (a Transcription, with its node links applied) with its duration free in
    [lower, upper] s (see the module docstring)."""

    def __init__(self, base, lower, upper, average_speed=None, divide_by_displacement=False, time_weight=0.0):
        problem = base.problem
        if not (np.isfinite(lower) and np.isfinite(upper) and 0 < lower <= upper):
            raise ProblemError(f"free final time of problem '{problem.name}': bounds [{lower}, {upper}] s; need "
                               "0 < lower <= upper")
        if divide_by_displacement and average_speed is None:
            raise ProblemError(f"free final time of problem '{problem.name}': dividing by the displacement needs "
                               "average_speed=(coordinate, speed) (the displacement is written speed * T)")
        _check_time_independent(problem)
        self.base, self.problem, self.layout = base, problem, base.layout
        self.N, self.nw = base.N, base.nw
        self.T0 = T0 = problem.duration
        h0 = T0 / (base.N - 1)
        if abs(h0 / 2 - 1.0) < 1e-12:
            raise ProblemError(f"free final time of problem '{problem.name}': build it with another duration "
                               f"than {T0} s (h/2 = 1 cannot be told from the unit entries of the defects)")
        self.n0, self.m0 = n0, m0 = base.n, base.m
        self.n, self.m = n0 + 1, m0 + (average_speed is not None)
        self.x_lb = np.append(base.x_lb, lower)
        self.x_ub = np.append(base.x_ub, upper)
        self.tw0 = base.P[1].copy()              # quadrature weights at T0
        self.tau = base.P[0] / T0                # node times / T
        self.divide = bool(divide_by_displacement)
        self.speed = None
        self.time_weight = float(time_weight)
        # the h-entries of the linear rows (the tail of the base Jacobian): value -h0/2 in a defect row
        nb = base.N * base._nnzJ_block
        self._nb = nb
        rows, cols, vals = base.jac_rows[nb:] - base.m_nodes, base.jac_cols[nb:], base._A_vals
        is_h = (rows < base.n_defects) & (vals == -h0 / 2)
        if np.any(np.bincount(rows[is_h], minlength=base.n_defects) != 2):
            raise ProblemError("free final time: the collocation defects are not the trapezoidal rows expected "
                               "(two h-entries each)")
        self._is_h = is_h
        self._A_vals0 = vals.copy()
        self.Ah0 = sp.csr_matrix((vals[is_h], (rows[is_h], cols[is_h])), shape=(m0 - base.m_nodes, n0))
        # the T column: every defect row (and the average-speed row)
        drows = np.arange(base.n_defects)
        extra_r, extra_c = [base.m_nodes + drows], [np.full(base.n_defects, n0)]
        if average_speed is not None:
            coord, speed = average_speed
            j = self.layout.index(f"q:{coord}")
            self.speed = float(speed)
            self._speed_cols = np.array([(base.N - 1) * base.nw + j, j])
            extra_r.append(np.full(3, m0))
            extra_c.append(np.r_[self._speed_cols, n0])
        self.jac_rows = np.concatenate([base.jac_rows, *extra_r])
        self.jac_cols = np.concatenate([base.jac_cols, *extra_c])
        self.hess_rows = np.concatenate([base.hess_rows, np.full(n0 + 1, n0)])
        self.hess_cols = np.concatenate([base.hess_cols, np.arange(n0 + 1)])

    # ---- the base at duration T ----------------------------------------------------------------------
    def _retime(self, T):
        p = self.base._p
        p[0::3] = self.tau * T
        p[1::3] = self.tw0 * (T / self.T0)

    def _integral(self, x):
        """(integral part of the base cost at the current weights, its gradient): final terms off."""
        p = self.base._p
        wf = p[2::3].copy()
        p[2::3] = 0.0
        try:
            return self.base.objective(x), self.base.gradient(x)
        finally:
            p[2::3] = wf

    def _a(self, T):
        """(a, a', a'') of the cost factor a(T) = 1 / (speed T) (1 without the division)."""
        if not self.divide:
            return 1.0, 0.0, 0.0
        s = self.speed
        return 1.0 / (s * T), -1.0 / (s * T ** 2), 2.0 / (s * T ** 3)

    # ---- NLP callbacks --------------------------------------------------------------------------------
    def objective(self, xt):
        x, T = xt[:-1], float(xt[-1])
        self._retime(T)
        return self._a(T)[0] * self.base.objective(x) + self.time_weight * T

    def gradient(self, xt):
        x, T = xt[:-1], float(xt[-1])
        self._retime(T)
        a, da, _ = self._a(T)
        F, g = self.base.objective(x), self.base.gradient(x)
        FI, _ = self._integral(x)
        return np.append(a * g, da * F + a * FI / T + self.time_weight)

    def constraints(self, xt):
        x, T = xt[:-1], float(xt[-1])
        c = self.base.constraints(x)
        c[self.base.m_nodes:] += (T / self.T0 - 1.0) * (self.Ah0 @ x)
        if self.speed is not None:
            c = np.append(c, x[self._speed_cols[0]] - x[self._speed_cols[1]] - self.speed * T)
        return c

    def jacobian(self, xt):
        x, T = xt[:-1], float(xt[-1])
        J = self.base.jacobian(x)
        J[self._nb:] = np.where(self._is_h, self._A_vals0 * (T / self.T0), self._A_vals0)
        col = (self.Ah0 @ x)[: self.base.n_defects] / self.T0
        extra = [col]
        if self.speed is not None:
            extra.append([1.0, -1.0, -self.speed])
        return np.concatenate([J, *extra])

    def hessian(self, xt, lam, sigma=1.0):
        x, T = xt[:-1], float(xt[-1])
        self._retime(T)
        a, da, dda = self._a(T)
        lam = np.asarray(lam, float)
        H = self.base.hessian(x, lam[: self.m0], sigma * a)
        F, g = self.base.objective(x), self.base.gradient(x)
        FI, gI = self._integral(x)
        row = sigma * (da * g + a * gI / T) + self.Ah0.T @ lam[self.base.m_nodes: self.m0] / self.T0
        tt = sigma * (dda * F + 2.0 * da * FI / T)
        return np.concatenate([H, row, [tt]])

    def variable_name(self, i):
        return "T (final time)" if int(i) == self.n0 else self.base.variable_name(i)

    def constraint_name(self, i):
        if int(i) == self.m0:
            return "average speed"
        return self.base.constraint_name(i)


def solve_free_time(problem, lower, upper, average_speed=None, divide_by_displacement=False, time_weight=0.0,
                    initial_guess=None, options=None, callback=None, should_stop=None, nlp=None):
    """Solve ``problem`` with its duration free in [lower, upper] s with IPOPT (the start value of T is
    ``problem.duration``; ``initial_guess`` a node-major x0 for that grid, default the straight-line
    guess; ``nlp`` the problem's Transcription if already built). Returns the
    :class:`~pinped.solution.Solution` of the problem at the optimal duration
    (``solution.extra['final_time_s']``)."""
    from . import links
    from .api import _initial_x, package
    from .guess import repair_closures
    from .solvers.ipopt import solve_ipopt
    from .transcription import Transcription

    t0 = time.perf_counter()
    base = links.apply(nlp or Transcription(problem))
    nlp = FreeTimeNLP(base, lower, upper, average_speed, divide_by_displacement, time_weight)
    x0, _ = repair_closures(problem, _initial_x(problem, base, initial_guess))
    T0 = float(np.clip(problem.duration, lower, upper))
    res = solve_ipopt(nlp, np.append(x0, T0), options, callback, should_stop)
    T = float(res.x[-1])
    # the problem at the optimal duration: the base retimed to T is its transcription
    at_T = dataclasses.replace(problem, duration=T)
    if "node_links" in problem.__dict__:
        at_T.__dict__["node_links"] = problem.__dict__["node_links"]
    nlp._retime(T)
    base.times = base.P[0] = nlp.tau * T
    base.P[1] = nlp.tw0 * (T / nlp.T0)
    base.h = T / (base.N - 1)
    base._A_vals = np.where(nlp._is_h, nlp._A_vals0 * (T / nlp.T0), nlp._A_vals0)
    base.A = (base.A + (T / nlp.T0 - 1.0) * nlp.Ah0).tocsr()
    base.problem = at_T
    n_lo = int(np.sum(np.isfinite(nlp.x_lb)))  # T's bounds are the last lower and the last upper one
    lamb = None if res.lam_bounds is None else np.delete(np.asarray(res.lam_bounds), [n_lo - 1, -1])
    inner = dataclasses.replace(res, x=res.x[:-1], lam=None if res.lam is None else res.lam[: nlp.m0],
                                lam_bounds=lamb)
    sol = package(at_T, base, inner, "ipopt", time.perf_counter() - t0)
    sol.objective = float(nlp.objective(res.x))
    sol.extra["final_time_s"] = T
    if average_speed is not None:
        sol.extra["average_speed_m_s"] = float((res.x[nlp._speed_cols[0]] - res.x[nlp._speed_cols[1]]) / T)
    return sol
