"""The numerical-gradient (shooting) baseline against the collocation it is compared with: same
discrete equations, same cost, and its forward-difference gradient against the collocation's
reduced gradient (from the transcription's analytic derivatives) and central differences."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from fd import fd_jacobian
from pinped.api import solve
from pinped.errors import ProblemError
from pinped.problems.simple_pedaling import constant_speed_guess, simple_pedaling
from pinped.solvers.newton import NewtonOptions
from pinped.bench.shooting import Shooting, ShootingOptions, initial_controls, solve_shooting

NODES = 11


@pytest.fixture(scope="module")
def pedal():
    problem = simple_pedaling(nodes=NODES)
    sh = Shooting(problem)
    U0 = initial_controls(problem, constant_speed_guess(problem))
    return problem, sh, U0


def reduced_gradient(sh, U):
    """dJ/dU along the manifold c(x) = 0, from the transcription's analytic gradient and Jacobian:
    grad_U f - dc/dU^T (dc/dY)^-T grad_Y f, Y all non-control unknowns (dc/dY is square)."""
    nlp, lay = sh.nlp, sh.layout
    x = sh.collocation_point(U)
    ui = np.array([k * lay.size + j for k in range(sh.N) for j in range(lay.u.start, lay.u.stop)])
    yi = np.setdiff1d(np.arange(nlp.n), ui)
    J = nlp.jacobian_matrix(x).tocsc()
    assert J.shape[0] == len(yi)
    g = nlp.gradient(x)
    lam = spla.spsolve(J[:, yi].T.tocsc(), g[yi])
    return g[ui] - J[:, ui].T @ lam


def test_trajectory_satisfies_every_collocation_constraint_and_costs_agree(pedal):
    problem, sh, U0 = pedal
    x = sh.collocation_point(U0)
    assert sh.nlp.max_violation(x) <= 1e-9  # node equations, defects, initial conditions, bounds
    assert np.allclose(x.reshape(NODES, -1)[:, problem.layout.u], U0, rtol=0, atol=0)
    assert sh.cost(U0) == pytest.approx(sh.nlp.objective(x), rel=1e-13)


def test_collocation_optimum_is_reproduced_by_integrating_its_controls(pedal):
    problem, sh, _ = pedal
    sol = solve(problem, initial_guess=constant_speed_guess(problem), options=NewtonOptions(verbose=False))
    assert sol.converged
    x = sh.collocation_point(sol.controls)
    assert np.max(np.abs(x - sol.x)) <= 1e-6  # the same trajectory (collocation solved to |E| 1e-9)
    assert sh.cost(sol.controls) == pytest.approx(sol.objective, rel=1e-9)
    # first-order optimality in the shooting variables: projected reduced gradient ~ 0
    g = reduced_gradient(sh, sol.controls).ravel()
    u = sol.controls.ravel()
    free = (u > sh.lower + 1e-6) & (u < sh.upper - 1e-6)
    assert free.sum() >= NODES - 2
    assert np.max(np.abs(g[free])) <= 1e-8


def test_central_differences_of_shooting_cost_match_collocation_reduced_gradient(pedal):
    """The discrepancy is the O(h^2) truncation error of central differences: it falls 100-fold
    from h = 1e-5 to 1e-6 (a different cost would leave a floor), down to 1e-5 of the gradient."""
    _, sh, U0 = pedal
    red = reduced_gradient(sh, U0)
    scale = np.max(np.abs(red))
    assert scale > 1e-6  # a point with a real gradient, not the optimum
    err = {h: np.max(np.abs(fd_jacobian(sh.cost, U0.ravel(), h=h).ravel() - red)) for h in (1e-5, 1e-6)}
    assert err[1e-6] <= 1e-5 * scale
    assert 50 <= err[1e-5] / err[1e-6] <= 200


def test_forward_difference_gradient_error_is_its_first_order_term(pedal):
    """eq. 4 at step h_i: error = h_i/2 H_ii + O(h_i^2), H the Hessian of the reduced cost (its
    diagonal by the shared FD helper on the analytic reduced gradient)."""
    _, sh, U0 = pedal
    u = U0.ravel()
    red = reduced_gradient(sh, U0)
    H = fd_jacobian(lambda v: reduced_gradient(sh, v.reshape(U0.shape)), u, h=1e-4)
    hstep = sh.fd_step * np.maximum(1.0, np.abs(u))
    hstep = np.where(u + hstep > sh.upper, -hstep, hstep)
    fwd = sh.gradient(U0)
    err = fwd - red
    bound = 0.6 * np.abs(hstep * np.diag(H)) + 1e-10
    assert np.all(np.abs(err) <= bound), np.c_[err, bound]
    assert np.max(bound) < 0.1 * np.max(np.abs(red))  # the bound is tight enough to mean something


def test_solve_shooting_stops_at_the_target_or_at_its_time_cap(pedal):
    problem, sh, U0 = pedal
    sol = solve(problem, initial_guess=constant_speed_guess(problem), options=NewtonOptions(verbose=False))
    target = sol.objective * (1 + 1e-3)
    res = solve_shooting(problem, U0, ShootingOptions(target=target, ftol=0.0, gtol=0.0), nlp=sh.nlp)
    assert res.reached_target and res.status == "target reached" and not res.capped
    assert sol.objective * (1 - 1e-3) <= res.objective <= target
    assert res.objective == pytest.approx(sh.cost(res.U), rel=1e-12)
    assert res.unknowns == NODES and res.iterations >= 1 and res.history[-1][1] == res.objective
    capped = solve_shooting(problem, U0, ShootingOptions(target=target, max_time_s=1e-9, ftol=0.0, gtol=0.0))
    assert capped.status == "time cap" and capped.capped and capped.iterations == 1


def test_unsupported_problems_are_refused_with_a_problem_error():
    p = simple_pedaling(nodes=5)
    p.final("v:crank", 6.0)
    with pytest.raises(ProblemError, match="final or periodicity"):
        Shooting(p)
    p = simple_pedaling(nodes=5)
    del p.initial_values["v:crank"]
    with pytest.raises(ProblemError, match="initial values of v:crank"):
        Shooting(p)
    p = simple_pedaling(nodes=5)
    p.add_load("crank", lambda node: -2.0 * node.v("crank"), name="brake")
    with pytest.raises(ProblemError, match=r"does not apply loads \(brake\)"):
        Shooting(p)


def test_bench_scaling_quick_writes_a_wellformed_csv(tmp_path):
    r = subprocess.run([sys.executable, "-m", "pinped", "bench", "scaling", "--quick", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "scaling.csv") as f:
        rows = list(csv.DictReader(f))
    from pinped.bench.scaling import CSV_COLUMNS

    assert tuple(rows[0].keys()) == CSV_COLUMNS
    assert [int(r["nodes"]) for r in rows] == [21, 31]
    for row in rows:
        n = int(row["nodes"])
        assert int(row["shooting_unknowns"]) == n
        assert int(row["collocation_primal_unknowns"]) == 20 * n
        assert row["collocation_converged"] == "True"
        ratio = float(row["ratio"])
        assert ratio == pytest.approx(float(row["shooting_s"]) / float(row["collocation_s"]))
        assert ratio > 1
        target = float(row["shooting_target"])
        assert target == pytest.approx(float(row["collocation_objective"]) * (1 + 1e-3))
        if row["shooting_reached_target"] == "True":
            assert row["shooting_status"] == "target reached"
            assert float(row["shooting_objective"]) <= target
        else:  # stopped at a cap or L-BFGS-B gave up: reported as such
            assert row["shooting_capped"] == "True" or row["shooting_status"].startswith("L-BFGS-B:")
    assert (tmp_path / "scaling.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert np.isfinite(summary["collocation_loglog_slope"])
    assert "ratio" in r.stdout and "nodes^" in r.stdout
