"""A small version of the robustness suite (pinped/bench/robustness.py): three problems, three
initial guesses each, 11 nodes. IPOPT solves the reference (its iterations do not depend on the
machine's speed); the wall-time cap is far above any run here, so only iteration counts decide."""
import csv

import numpy as np
import pytest

pytest.importorskip("cyipopt")  # the reference solutions come from IPOPT (the 'ipopt' extra)

from click.testing import CliRunner  # noqa: E402

from pinped.bench import robustness as R  # noqa: E402
from pinped.cli import main  # noqa: E402
from pinped.errors import InputError  # noqa: E402

CAP_S = 600.0
NODES = 11


def _suite(problem, guesses, solvers):
    rows, notes = R.run_case(R.CASES[problem], NODES, CAP_S, guess_names=guesses, solvers=solvers,
                             reference_solvers=("ipopt",))
    assert notes["reference_solver"] == "ipopt"
    return {(r["guess"], r["solver"]): r for r in rows}


def _at_reference(r):
    return abs(r["objective"] - r["reference_objective"]) <= 1e-6 * abs(r["reference_objective"])


def test_bounded_double_integrator_from_any_guess():
    """A convex QP with active force bounds: every solver converges to the one optimum, which costs
    more than the unbounded transfer's."""
    rows = _suite("di-bounded", ("straight-line", "zeros", "perturbed-100%"), ("pinped", "pinped-none", "ipopt"))
    for key, r in rows.items():
        assert r["converged"] and r["same_optimum"] and _at_reference(r), (key, r["status"])
        assert r["saddle"] is False
    free = _suite("di-transfer", ("straight-line",), ("pinped",))[("straight-line", "pinped")]
    assert free["converged"] and free["iterations"] == 1  # a QP without bounds: one exact Newton step
    assert rows[("zeros", "pinped")]["objective"] > free["objective"] * (1 + 1e-3)


def test_reaching_converges_quadratically_to_the_reference():
    rows = _suite("reaching", ("straight-line", "perturbed-10%", "coarse-grid"), ("pinped",))
    for key, r in rows.items():
        assert r["converged"], (key, r["status"], r["residual_tail"])
        assert _at_reference(r) and r["same_optimum"] and r["saddle"] is False, (key, r["objective"])
        assert r["convergence_order"] >= 1.8, (key, r["residual_tail"])


def test_pendulum_saddle_check_leaves_a_saddle_the_plain_iteration_stops_at():
    """From the coarse-grid guess the iteration without the saddle check converges to a stationary
    point the suite flags as a saddle (a higher objective); with the check pinped leaves it and
    reaches the reference optimum, as from the perturbed references."""
    rows = _suite("pendulum-swingup", ("perturbed-1%", "perturbed-10%", "coarse-grid"),
                  ("pinped", "pinped-no-saddle-check"))
    for g in ("perturbed-1%", "perturbed-10%", "coarse-grid"):
        r = rows[(g, "pinped")]
        assert r["converged"] and _at_reference(r) and r["saddle"] is False, (g, r["status"], r["objective"])
        assert r["convergence_order"] >= 1.8, (g, r["residual_tail"])
    plain, checked = rows[("coarse-grid", "pinped-no-saddle-check")], rows[("coarse-grid", "pinped")]
    assert plain["converged"] and plain["saddle"] is True and not plain["same_optimum"]
    assert plain["objective"] > checked["objective"] * (1 + 1e-3)
    assert "escape=" in checked["steps"] and "escape=0" not in checked["steps"]


def test_own_saddle_check_agrees_with_the_solver_check():
    """The suite's dense QR check (used above the solver's dense-check size) counts the same
    negative curvatures as the solver's SVD check at a saddle, and none at a minimum."""
    from pinped.guess import straight_line_guess
    from pinped.solvers.newton import NewtonOptions, _Saddle, reduced_hessian_inertia
    from pinped.transcription import Transcription

    p = R.CASES["pendulum-swingup"].build(NODES)
    nlp = Transcription(p)
    saddle = R.run(p, nlp, straight_line_guess(p), "pinped-no-saddle-check", CAP_S)
    minimum = R.run(p, nlp, straight_line_guess(p), "ipopt", CAP_S)
    counts = []
    for sol in (saddle, minimum):
        assert sol.converged, sol.status
        S = _Saddle(nlp, NewtonOptions(r_z=0.0, r_u=1.0, verbose=False))
        _, ev = S.evaluate(np.concatenate([sol.x, sol.lam, sol.lam_bounds]))
        P = S.primal_block(ev)
        neg, _, wmin = reduced_hessian_inertia(S, ev, P)
        w = R.dense_reduced_eigenvalues(S, ev, P)
        assert w[0] == pytest.approx(wmin, rel=1e-6, abs=1e-9)
        assert R.reduced_hessian_negative(nlp, sol) == neg
        counts.append(neg)
    assert counts[0] > 0 and counts[1] == 0


def test_cli_writes_the_csv(tmp_path):
    res = CliRunner().invoke(main, ["bench", "robustness", "--out", str(tmp_path), "--quick",
                                    "--problems", "di-transfer"])
    assert res.exit_code == 0, res.output
    with open(tmp_path / "robustness.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(R.CSV_COLUMNS)
    assert len(rows) == len(R.GUESSES) * len(R.SOLVERS)
    assert all(r["converged"] == "True" and r["same_optimum"] == "True" for r in rows)
    assert "median iter" in res.output and "pinped-none" in res.output
    bad = CliRunner().invoke(main, ["bench", "robustness", "--out", str(tmp_path), "--problems", "nope"])
    assert isinstance(bad.exception, InputError) and "unknown problem(s) nope" in str(bad.exception)
