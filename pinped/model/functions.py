"""Compiled CasADi functions of a model, kept in an object made from it (Pinocchio's Model/Data
split for pinped's own objects): a :class:`~pinped.model.Model` is immutable and holds no cache;
``ModelFunctions(model)`` compiles each function on first use and keeps it. A
:class:`~pinped.problem.Problem` holds one (``problem.functions``); code that has a model only makes
its own and reuses it.
"""
from __future__ import annotations

from functools import cached_property

import casadi as ca

from ..muscles.dynamics import muscle_torques
from ..muscles.path import path_kinematics
from .kinematics import SymbolicKinematics, closure_function, closure_rates_function


def muscle_path_function(model) -> ca.Function:
    """A new CasADi Function q (n,) -> (l (n_m,) m, R (n_m, n) moment arms, m)."""
    q = ca.SX.sym("q", model.nq)
    l, _, R = path_kinematics(model, SymbolicKinematics(model, q), ca.SX.zeros(model.nq))
    return ca.Function("muscle_paths", [q], [l, R], ["q"], ["length", "moment_arms"])


def muscle_torque_function(model) -> ca.Function:
    """A new CasADi Function (q, v, a) -> tau (n,) N m: the muscles' generalized forces."""
    n, nm = model.nq, len(model.muscles)
    q, v, a = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("a", nm)
    tau = muscle_torques(model, SymbolicKinematics(model, q), q, v, a)
    return ca.Function("muscle_torques", [q, v, a], [tau], ["q", "v", "a"], ["tau"])


class ModelFunctions:
    """The compiled functions of one model, each built on first use:

    * ``closure``: q -> (phi (n_closure,) m, dphi/dq);
    * ``closure_rates``: (q, v, qdd) -> (phi, Jphi, Jphi v, Jphi qdd + dJphi v);
    * ``muscle_paths``: q -> (lengths (n_m,) m, moment arms (n_m, n) m);
    * ``muscle_torques``: (q, v, a) -> muscle generalized forces (n,) N m.
    """

    def __init__(self, model):
        self.model = model

    @cached_property
    def closure(self) -> ca.Function:
        return closure_function(self.model)

    @cached_property
    def closure_rates(self) -> ca.Function:
        return closure_rates_function(self.model)

    @cached_property
    def muscle_paths(self) -> ca.Function:
        return muscle_path_function(self.model)

    @cached_property
    def muscle_torques(self) -> ca.Function:
        return muscle_torque_function(self.model)
