"""A small version of the robustness suite (pinped/bench/robustness.py): three problems, three
initial guesses each, 11 nodes. IPOPT solves the reference (its iterations do not depend on the
machine's speed); the wall-time cap is far above any run here, so only iteration counts decide."""
import csv

import numpy as np
import pytest

pytest.importorskip("cyipopt")  # the reference solutions come from IPOPT (the 'ipopt' extra)

from click.testing import CliRunner  # noqa: E402
from conftest import ROOT  # noqa: E402

from pinped.bench import robustness as R  # noqa: E402
from pinped.cli import app  # noqa: E402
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


def _quadratic_finish(row):
    """Order >= 1.8, or a last counted step onto the rounding floor (|E| < 1e-12), whose order is a
    lower bound, >= 1.7 (1.4e-7 -> 3.0e-14 after 7.1e-4 reads 1.797), or the last three steps each
    within |E|_k+1 <= |E|_k^2 or onto the rounding floor (a quadratic rate whose constant the
    order estimate misreads: 8.0e-2 -> 2.9e-4 -> 2.2e-8 -> 3.8e-14 reads 1.69)."""
    tail = [float(e) for e in row["residual_tail"].split()]
    last = tail[-1]
    squared = len(tail) == 4 and all(b <= max(a * a, 1e-12) for a, b in zip(tail, tail[1:]))
    return row["convergence_order"] >= 1.8 or (last < 1e-12 and row["convergence_order"] >= 1.7) or squared


def test_reaching_converges_quadratically_to_the_reference():
    rows = _suite("reaching", ("straight-line", "perturbed-10%", "coarse-grid"), ("pinped",))
    for key, r in rows.items():
        assert r["converged"], (key, r["status"], r["residual_tail"])
        assert _at_reference(r) and r["same_optimum"] and r["saddle"] is False, (key, r["objective"])
        assert _quadratic_finish(r), (key, r["residual_tail"])


def test_pendulum_converges_where_the_plain_iteration_fails():
    """From the straight line, the coarse grid and a perturbed reference pinped converges to a
    minimum with a quadratic finish (from the coarse grid and the perturbed reference: the
    reference optimum or a lower one; from the straight line at 11 nodes: another local minimum);
    the paper's plain iteration from the straight line does not converge."""
    rows = _suite("pendulum-swingup", ("straight-line", "perturbed-10%", "coarse-grid"),
                  ("pinped", "pinped-none"))
    for g in ("straight-line", "perturbed-10%", "coarse-grid"):
        r = rows[(g, "pinped")]
        assert r["converged"] and r["saddle"] is False, (g, r["status"], r["objective"])
        # from the coarse grid and the perturbed reference: the reference optimum or a better one
        assert g == "straight-line" or r["objective"] <= r["reference_objective"] * (1 + 1e-6), \
            (g, r["objective"], r["reference_objective"])
        assert _quadratic_finish(r), (g, r["residual_tail"])
    plain = rows[("straight-line", "pinped-none")]
    assert not plain["converged"] and not plain["same_optimum"], plain["status"]


def test_sparse_inertia_check_agrees_with_dense_eigenvalues():
    """The solver's sparse saddle check (Sylvester inertia of an LDL^T of the Newton matrix, used at
    every size) agrees with dense eigenvalues: at a saddle (q = v = u = 0 of a double-well cost, a
    stationary point) the dense reduced Hessian has negative eigenvalues and the sparse check flags
    it; at IPOPT's swing-up minimum neither; and the sparse inertia equals the dense eigenvalue count
    of the same shifted matrix."""
    import scipy.linalg as sla
    import scipy.sparse as sp

    import pinped
    from pinped import goals
    from pinped.guess import straight_line_guess
    from pinped.solvers.linalg import SymmetricSolver
    from pinped.solvers.newton import NewtonOptions, saddle_check
    from pinped.solvers.saddle import SaddleSystem
    from pinped.transcription import Transcription

    well = pinped.Problem(pinped.load_model(ROOT / "models" / "double_integrator.urdf"), 1.0, NODES)
    well.add_torque("slider")
    well.add_goal(goals.Custom(lambda n: (n.q("slider") ** 2 - 1) ** 2, name="double_well"))
    well.add_goal(goals.Effort(), 0.01)
    swing = R.CASES["pendulum-swingup"].build(NODES)
    minimum = R.run(swing, Transcription(swing), straight_line_guess(swing), "ipopt", CAP_S)
    assert minimum.converged, minimum.status
    flags = []
    for problem, X in ((well, None), (swing, np.concatenate([minimum.x, minimum.lam, minimum.lam_bounds]))):
        nlp = Transcription(problem)
        S = SaddleSystem(nlp)
        X = np.zeros(S.N) if X is None else X
        x, lam, nu = S.split(X)
        ev = S.evaluate(x)
        assert np.max(np.abs(S.kkt_residual(X, ev))) < 1e-8  # a stationary point
        hv = nlp.hessian(x, lam, 1.0)
        active = S.active(X, ev)
        U = S.matrix(hv, ev, active)
        K = (U + sp.triu(U, 1).T).toarray()
        # dense reduced Hessian on the null space of the equality and active-bound rows
        A = np.vstack([K[S.n:S.n + S.m, :S.n], K[S.n + S.m:, :S.n][active]])
        Z = sla.null_space(A) if len(A) else np.eye(S.n)
        w = np.linalg.eigvalsh(Z.T @ K[:S.n, :S.n] @ Z)
        neg = int(np.sum(w < -1e-9 * max(1.0, np.max(np.abs(w)))))
        # the factorization's count equals the dense eigenvalue count of the same shifted matrix
        delta = NewtonOptions().check_shift * max(1.0, float(np.max(np.abs(np.diag(K)[:S.n]))))
        Us = S.matrix(hv, ev, active, mu=1e-8, delta=delta)
        dense = np.linalg.eigvalsh((Us + sp.triu(Us, 1).T).toarray())
        factor = SymmetricSolver(S.pattern()).factor(Us)
        assert factor.inertia == (int(np.sum(dense > 0)), int(np.sum(dense < 0)), 0)
        flag = saddle_check(nlp, x, lam, nu)["saddle"]
        assert flag == (neg > 0)
        flags.append(flag)
    assert flags == [True, False]


def test_cli_writes_the_csv(tmp_path):
    res = CliRunner().invoke(app(), ["bench", "robustness", "--out", str(tmp_path), "--quick",
                                    "--problems", "di-transfer"])
    assert res.exit_code == 0, res.output
    with open(tmp_path / "robustness.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(R.CSV_COLUMNS)
    assert len(rows) == len(R.GUESSES) * len(R.SOLVERS)
    assert all(r["converged"] == "True" and r["same_optimum"] == "True" for r in rows)
    assert "median iter" in res.output and "pinped-none" in res.output
    assert "total wall time" in res.output.strip().splitlines()[-1]
    bad = CliRunner().invoke(app(), ["bench", "robustness", "--out", str(tmp_path), "--problems", "nope"])
    assert isinstance(bad.exception, InputError) and "unknown problem(s) nope" in str(bad.exception)


def test_tiled_two_cycle_row_starts_from_the_continuations_warm_start():
    """The pedaling-tiled problem (two cycles; 51 nodes here) runs one guess, the continuation's
    tiled warm start with its multipliers: both solvers converge from it, Newton in a few
    iterations, and its rows are the reference runs themselves (one continuation, no second solve)."""
    rows, notes = R.run_case(R.CASES["pedaling-tiled"], 51, CAP_S, solvers=("pinped", "ipopt"))
    by = {r["solver"]: r for r in rows}
    assert [r["guess"] for r in rows] == ["tiled-cycle", "tiled-cycle"]
    assert by["pinped"]["converged"] and by["ipopt"]["converged"], (by["pinped"]["status"], by["ipopt"]["status"])
    assert by["pinped"]["iterations"] <= 15
    assert [r["iterations"] for r in notes["reference_runs"]] == [by["pinped"]["iterations"], by["ipopt"]["iterations"]]
