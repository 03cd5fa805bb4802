"""Loads: generalized forces on a coordinate that are not controls (a crank brake, a spring).

INTERIM EXTENSION POINT. :class:`~pinped.problem.Problem` has no "external torque" yet: its
generalized forces are controls (torque actuators), muscles and loop-closure forces only. Until the
core takes this over (``Problem.add_load`` + one line in the transcription's multibody residual), a
load is attached to a problem with :func:`add_load` and honoured by :func:`transcribe`, which returns
a :class:`LoadedTranscription` (a :class:`~pinped.transcription.Transcription` whose multibody
residual, Jacobian and Lagrangian Hessian include the loads). Without loads it is the plain
transcription.

A load's ``torque(node)`` is a CasADi expression of one node's variables (a
:class:`~pinped.goals.NodeSymbols`: ``node.q("crank")``, ``node.v("crank")``, ``node.t``), the
generalized force (N m, or N on a prismatic joint) it applies along its coordinate; negative against
positive motion for a brake. Its derivatives are CasADi's (exact); it may depend on q, v and qdd of
the node (the entries the multibody residual already has), nothing else.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np

from ..errors import ProblemError
from ..goals import NodeSymbols
from ..transcription import Transcription


@dataclass
class Load:
    """A generalized force ``torque(node)`` (SX scalar, N m) on ``coordinate``."""

    name: str
    coordinate: str
    torque: Callable


def add_load(problem, coordinate, torque, name=None) -> Load:
    """Attach a :class:`Load` on ``coordinate`` to ``problem`` (kept in ``problem.loads``)."""
    problem.model.coordinate_index(coordinate)
    if not callable(torque):
        raise ProblemError(f"load on '{coordinate}': torque must be a function of the node symbols")
    load = Load(name or f"load_{coordinate}", coordinate, torque)
    problem.__dict__.setdefault("loads", []).append(load)
    return load


def loads_of(problem) -> list:
    return list(getattr(problem, "loads", []))


def load_function(problem) -> ca.Function:
    """CasADi Function (w (nw,), t) -> generalized forces (n,) of all loads of ``problem``."""
    lay, model = problem.layout, problem.model
    w, t = ca.SX.sym("w", lay.size), ca.SX.sym("t")
    node = NodeSymbols(lay, w, t)
    g = ca.SX.zeros(model.nq)
    for ld in loads_of(problem):
        g[model.coordinate_index(ld.coordinate)] += ld.torque(node)
    return ca.Function("loads", [w, t], [g])


def _positions(rows, cols, want_rows, want_cols, what):
    """Positions of the (want_rows, want_cols) entries in a sparsity pattern (rows, cols)."""
    ncol = int(max(cols.max(initial=0), want_cols.max(initial=0))) + 1
    key = rows.astype(np.int64) * ncol + cols
    order = np.argsort(key, kind="stable")
    want = want_rows.astype(np.int64) * ncol + want_cols
    pos = np.searchsorted(key[order], want)
    ok = (pos < len(key)) & (key[order][np.minimum(pos, len(key) - 1)] == want)
    if not np.all(ok):
        raise ProblemError(f"a load depends on node variables outside the multibody residual's {what} pattern "
                           "(only q, v and qdd of the same node are allowed)")
    return order[pos]


class LoadedTranscription(Transcription):
    """The transcription with the problem's loads added to the multibody residual:
    ``RNEA - B u - Jphi^T f - tau_muscles - g_loads(node) = 0``."""

    def __init__(self, problem):
        super().__init__(problem)
        N, nw, nc, n = self.N, self.nw, self.nc, self.n_coord
        w, t, lam = ca.SX.sym("w", nw), ca.SX.sym("t"), ca.SX.sym("lam", n)
        r = -load_function(problem)(w, t)  # contribution to the residual rows 0..n-1
        J = ca.jacobian(r, w)
        H = ca.tril(ca.hessian(ca.dot(lam, r), w)[0])
        self._ld_r = ca.Function("ld_r", [w, t], [r]).map(N)
        self._ld_J = ca.Function("ld_J", [w, t], [J]).map(N)
        self._ld_H = ca.Function("ld_H", [w, t, lam], [H]).map(N)
        ko = np.arange(N)[:, None]
        jr, jc = (np.asarray(a, int) for a in J.sparsity().get_triplet())
        hr, hc = (np.asarray(a, int) for a in H.sparsity().get_triplet())
        self._ld_nJ, self._ld_nH = len(jr), len(hr)
        self._ld_Jpos = _positions(self.jac_rows, self.jac_cols, (ko * nc + jr).ravel(), (ko * nw + jc).ravel(),
                                   "Jacobian") if len(jr) else np.zeros(0, int)
        self._ld_Hpos = _positions(self.hess_rows, self.hess_cols, (ko * nw + hr).ravel(), (ko * nw + hc).ravel(),
                                   "Hessian") if len(hr) else np.zeros(0, int)
        self._ld_rows = (ko * nc + np.arange(n)).ravel()

    def _triplet_values(self, dm, nnz):
        vals = dm.tocsc().data if dm.nnz() else np.zeros(0)
        if len(vals) != nnz:
            raise RuntimeError("unexpected sparsity in a CasADi output")
        return vals

    def constraints(self, x):
        c = super().constraints(x)
        c[self._ld_rows] += np.asarray(self._ld_r(self.W(x), self.times)).T.ravel()
        return c

    def jacobian(self, x):
        v = super().jacobian(x)
        if self._ld_nJ:
            v[self._ld_Jpos] += self._triplet_values(self._ld_J(self.W(x), self.times), self._ld_nJ * self.N)
        return v

    def hessian(self, x, lam, sigma=1.0):
        v = super().hessian(x, lam, sigma)
        if self._ld_nH:
            Lam = np.asarray(lam[: self.m_nodes], float).reshape(self.N, self.nc).T[: self.n_coord]
            v[self._ld_Hpos] += self._triplet_values(self._ld_H(self.W(x), self.times, Lam), self._ld_nH * self.N)
        return v


def transcribe(problem):
    """The NLP of ``problem``, its loads included."""
    return LoadedTranscription(problem) if loads_of(problem) else Transcription(problem)
