"""Pinocchio's Model/Data split for pinped's own objects: the Model is frozen and holds no cache,
compiled functions live in ModelFunctions; a Problem has declared fields only and one frozen layout
per set of actuators; a Solution's summary keeps its own fields; the pipeline leaves the caller's
options alone."""
import dataclasses
import logging

import numpy as np
import pytest

from pinped.model.functions import ModelFunctions
from pinped.problem import Problem


def test_model_is_frozen_and_holds_no_compiled_functions(simple_model):
    with pytest.raises(dataclasses.FrozenInstanceError):
        simple_model.independent = [0]
    with pytest.raises(ValueError):
        simple_model.reference_pose[0] = 1.0  # read-only array
    fns = ModelFunctions(simple_model)
    phi, _ = fns.closure(simple_model.reference_pose)
    assert np.max(np.abs(np.asarray(phi))) < 1e-8
    assert fns.closure is fns.closure and fns.closure_rates is fns.closure_rates
    assert not [k for k in vars(simple_model) if k.startswith("_")]


def test_problem_layout_is_built_once_per_set_of_actuators(di_model):
    p = Problem(di_model, duration=1.0, nodes=5)
    first = p.layout
    assert p.layout is first  # not rebuilt on each access
    with pytest.raises(AttributeError, match="frozen"):
        first.size = 3
    p.add_torque(di_model.coordinate_names[0], -1.0, 1.0)
    second = p.layout
    assert second is not first and second.size == first.size + 1 and p.layout is second
    assert isinstance(p.functions, ModelFunctions) and p.functions.model is di_model


def test_problem_rejects_undeclared_fields(di_model):
    p = Problem(di_model, duration=1.0, nodes=5)
    with pytest.raises(AttributeError, match="Problem.setup"):
        p.pedaling = object()
    p.setup = {"what": "a ready-made problem's settings"}
    assert dataclasses.replace(p, nodes=7).setup == p.setup


def test_summary_extra_never_replaces_its_own_fields(caplog):
    from pinped.solution import Solution

    z = np.zeros((2, 1))
    sol = Solution(problem="p", solver="newton", converged=False, status="stalled", nodes=2, iterations=3,
                   objective=1.0, max_constraint_violation=0.1, wall_time_s=0.5, unknowns=4, primal_unknowns=2,
                   residual_history=[1.0], time=np.zeros(2), q=z, v=z, qdd=z, controls=z, coordinate_names=["x"],
                   control_names=["u"], x=np.zeros(4), lam=np.zeros(0), lam_bounds=np.zeros(0),
                   extra={"converged": True, "status": "ok", "note": 1})
    with caplog.at_level(logging.WARNING, logger="pinped.solution"):
        s = sol.summary()
    assert s["converged"] is False and s["status"] == "stalled" and s["note"] == 1
    assert "converged" in caplog.text and "status" in caplog.text


def test_solver_options_copy_the_callers_newton_options():
    from pinped.pipeline import IPOPT_WARM_START, solver_options
    from pinped.solvers.newton import NewtonOptions

    mine = NewtonOptions(tol=1e-7, max_iter=17, verbose=False)
    before = dataclasses.asdict(mine)
    opts = solver_options("newton", mine, verbose=True)
    assert opts.verbose is True and opts.tol == 1e-7 and opts is not mine
    assert dataclasses.asdict(mine) == before
    assert solver_options("ipopt", mine) == {"tol": 1e-7, "max_iter": 17}
    assert set(IPOPT_WARM_START) <= set(solver_options("ipopt", mine, guess=_a_solution()))


def _a_solution():
    from pinped.solution import Solution

    z = np.zeros((1, 1))
    return Solution(problem="p", solver="ipopt", converged=True, status="ok", nodes=1, iterations=0, objective=0.0,
                    max_constraint_violation=0.0, wall_time_s=0.0, unknowns=1, primal_unknowns=1,
                    residual_history=[], time=np.zeros(1), q=z, v=z, qdd=z, controls=z, coordinate_names=["x"],
                    control_names=["u"], x=np.zeros(1), lam=np.zeros(0), lam_bounds=np.zeros(0))


def test_cli_run_solve_leaves_the_callers_newton_options_alone(tmp_path, capfd, caplog):
    from pinped.cli import run_solve
    from pinped.solvers.newton import NewtonOptions

    mine = NewtonOptions(tol=1e-8, max_iter=50, verbose=False)
    before = dataclasses.asdict(mine)
    with caplog.at_level(logging.WARNING, logger="pinped"):
        sol = run_solve("simple-pedaling", str(tmp_path / "out"), quiet=False, newton=mine, nodes=11)
    assert sol.converged and dataclasses.asdict(mine) == before
    assert "left out of the summary" not in caplog.text  # the solver's own copies of fields stay out
    assert "iter" in capfd.readouterr().out  # the CLI printed its progress lines, the options stayed quiet
