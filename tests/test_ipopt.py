"""The IPOPT adapter on problems with known optima and on simplified pedaling, against the Newton
solver (same NLP, same initial guess): objectives, trajectories and multipliers (sign convention)."""
import csv
import sys

import numpy as np
import pytest

from pinped import goals
from pinped.api import solve
from pinped.errors import SolverError
from pinped.problem import Problem
from pinped.problems.simple_pedaling import constant_speed_guess, simple_pedaling
from pinped.solvers.newton import NewtonOptions, solve_newton
from pinped.transcription import Transcription

try:
    import cyipopt  # noqa: F401

    HAVE_IPOPT = True
except ImportError:
    HAVE_IPOPT = False

needs_ipopt = pytest.mark.skipif(
    not HAVE_IPOPT, reason="cyipopt is not importable (optional extra pinped[ipopt], package cyipopt-wheels)")
QUIET = NewtonOptions(verbose=False)
#: IPOPT's complementarity criterion is z*slack; this makes its stop imply slack <= ~1e-9 here
STRICT = {"compl_inf_tol": 1e-14}


def _velocity_transfer(di_model, T=2.0, V=3.0):
    p = Problem(di_model, T, 21)
    p.add_torque("slider")
    p.add_goal(goals.Effort())
    p.initial("q:slider", 0.0)
    p.initial("v:slider", 0.0)
    p.final("v:slider", V)
    return p


def _active_bound(di_model, N=101):
    p = Problem(di_model, 1.0, N)
    p.add_torque("slider", upper=0.5)
    p.add_goal(goals.Track("u:tau_slider", lambda t: t))
    p.initial("q:slider", 0.0)
    p.initial("v:slider", 0.0)
    return p


@needs_ipopt
def test_velocity_transfer_exact_optimum(di_model):
    """min int u^2, v(0)=0 -> v(T)=V: u* = V/T, J* = V^2/T (trapezoidal collocation is exact)."""
    T, V = 2.0, 3.0
    p = _velocity_transfer(di_model, T, V)
    sol = solve(p, solver="ipopt")
    assert sol.converged, sol.status
    assert sol.solver == "ipopt" and "Solve_Succeeded" in sol.status
    assert sol.objective == pytest.approx(V ** 2 / T, rel=1e-9)
    np.testing.assert_allclose(sol.controls[:, 0], V / T, atol=1e-8)
    ref = solve(p, options=QUIET)
    np.testing.assert_allclose(sol.lam, ref.lam, atol=1e-7 * np.max(np.abs(ref.lam)))
    assert sol.iterations == len(sol.history) - 1 and sol.history[-1]["E_inf"] <= 1e-9


@needs_ipopt
def test_active_control_bound_known_optimum(di_model):
    """min int (u - t)^2 with u <= 0.5: u*_k = min(t_k, 0.5); J* the quadrature of (t - 0.5)_+^2.
    The bound multipliers carry pinped's sign (<= 0) and equal the Newton solver's."""
    p = _active_bound(di_model)
    sol = solve(p, solver="ipopt", options=STRICT)
    assert sol.converged, sol.status
    t = sol.time
    # at t = 0.5 the bound is weakly active (z = 0): the interior point sits O(sqrt(mu)) inside
    np.testing.assert_allclose(sol.controls[:, 0], np.minimum(t, 0.5), atol=1e-5)
    w = np.full(len(t), t[1])
    w[[0, -1]] /= 2
    assert sol.objective == pytest.approx(np.sum(w * np.maximum(t - 0.5, 0) ** 2), rel=1e-8)
    ref = solve(p, options=QUIET)
    assert np.all(sol.lam_bounds <= 0)
    np.testing.assert_allclose(sol.lam_bounds, ref.lam_bounds, atol=1e-7)
    strong = ref.lam_bounds < -1e-4
    assert strong.sum() > 10 and np.all(sol.lam_bounds[strong] < -1e-5)


@pytest.fixture(scope="module")
def pedaling21():
    p = simple_pedaling(nodes=21)
    nlp = Transcription(p)
    x0 = constant_speed_guess(p)
    ref = solve_newton(nlp, x0, options=QUIET)
    assert ref.converged, ref.status
    return nlp, x0, ref


@needs_ipopt
def test_simple_pedaling_same_optimum_as_newton(pedaling21):
    from pinped.solvers.ipopt import solve_ipopt

    nlp, x0, ref = pedaling21
    records = []
    res = solve_ipopt(nlp, x0, callback=records.append)
    assert res.converged, res.status
    f_ref = nlp.objective(ref.x)
    assert nlp.objective(res.x) == pytest.approx(f_ref, rel=1e-6)
    assert nlp.max_violation(res.x) <= 1e-9
    # default stop: complementarity z*slack <= 1e-9 with z ~ 3e-4 leaves the torque ~1e-5 inside
    # the bound, which moves accelerations, closure forces and torque by up to ~1e-4
    lay = nlp.layout
    dW = np.abs(nlp.W(res.x) - nlp.W(ref.x))
    assert np.max(dW[lay.q]) < 1e-7 and np.max(dW[lay.v]) < 1e-6
    assert np.max(dW) < 1e-3
    assert records == res.history and [r["iter"] for r in records] == list(range(res.iterations + 1))
    assert {"iter", "E_inf", "phi", "step", "time_s"} <= set(records[-1])


@needs_ipopt
def test_simple_pedaling_multipliers_match_newton(pedaling21):
    """Sign and value of lam (equalities) and lam_bounds (in bound_rows order) against the
    Newton solver, and pinped's stationarity residual E at IPOPT's primal-dual point."""
    from pinped.solvers.ipopt import newton_residual, solve_ipopt

    nlp, x0, ref = pedaling21
    res = solve_ipopt(nlp, x0, STRICT)
    assert res.converged, res.status
    assert nlp.objective(res.x) == pytest.approx(nlp.objective(ref.x), rel=1e-8)
    np.testing.assert_allclose(res.x, ref.x, atol=1e-6)
    np.testing.assert_allclose(res.lam, ref.lam, atol=1e-6 * np.max(np.abs(ref.lam)))
    np.testing.assert_allclose(res.lam_bounds, ref.lam_bounds, atol=1e-9)
    active = ref.lam_bounds < -1e-6
    assert active.any() and np.all(res.lam_bounds[active] < 0)
    assert res.info["E_inf_newton"] == pytest.approx(newton_residual(nlp, res.x, res.lam, res.lam_bounds))
    assert res.info["E_inf_newton"] < 1e-8
    # either sign flipped breaks stationarity: the check can tell
    assert newton_residual(nlp, res.x, -res.lam, res.lam_bounds) > 1e-2
    assert newton_residual(nlp, res.x, res.lam, -res.lam_bounds) > 1e-5


@needs_ipopt
def test_bad_option_is_a_solver_error(pedaling21):
    from pinped.solvers.ipopt import solve_ipopt

    nlp, x0, _ = pedaling21
    with pytest.raises(SolverError, match="not_an_option"):
        solve_ipopt(nlp, x0, {"not_an_option": 1})
    with pytest.raises(SolverError, match="expected a dict"):
        solve_ipopt(nlp, x0, "tol=1e-3")


def test_missing_cyipopt_message(monkeypatch, di_model):
    monkeypatch.setitem(sys.modules, "cyipopt", None)  # import cyipopt -> ImportError
    with pytest.raises(SolverError, match=r"pip install 'pinped\[ipopt\]' \(package cyipopt-wheels\)"):
        solve(_velocity_transfer(di_model), solver="ipopt")


@needs_ipopt
def test_bench_solvers_writes_csv_and_profile(tmp_path):
    from click.testing import CliRunner

    from pinped.bench.solvers import CSV_COLUMNS
    from pinped.cli import _register, main

    _register()
    out = tmp_path / "bench"
    r = CliRunner().invoke(main, ["bench", "solvers", "--problem", "simple-pedaling", "--nodes", "11",
                                  "--out", str(out), "--repeat", "1"])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader((out / "solvers.csv").open()))
    assert [row["solver"] for row in rows] == ["pinped", "ipopt", "ipopt-strict"]
    assert tuple(rows[0]) == CSV_COLUMNS
    assert all(row["converged"] == "True" for row in rows)
    f = [float(row["objective"]) for row in rows]
    assert f[1] == pytest.approx(f[0], rel=1e-6) and f[2] == pytest.approx(f[0], rel=1e-8)
    assert float(rows[2]["E_inf_pinped"]) <= 1e-9
    assert "wall(ipopt)/wall(pinped)" in r.output
    prof = (out / "profile_pinped.txt").read_text()
    assert "NLP callback hessian" in prof and "Newton matrix factorizations" in prof


def test_timed_nlp_passes_values_through_and_counts(pedaling21):
    """The one timing wrapper: unchanged values, attributes passed through, calls and time per
    callback accumulated (the bench's pinped runs go through it directly)."""
    from pinped.solvers.ipopt import CALLBACKS, TimedNLP

    nlp, x0, _ = pedaling21
    timed = TimedNLP(nlp)
    assert timed.n == nlp.n and timed.layout is nlp.layout and timed.seconds == 0.0
    lam = np.linspace(-1.0, 1.0, nlp.m)
    np.testing.assert_array_equal(timed.constraints(x0), nlp.constraints(x0))
    np.testing.assert_array_equal(timed.hessian(x0, lam, 0.5), nlp.hessian(x0, lam, 0.5))
    np.testing.assert_array_equal(timed.hessian(x0, lam), nlp.hessian(x0, lam, 1.0))
    assert timed.objective(x0) == nlp.objective(x0)
    assert timed.count == dict(objective=1, gradient=0, constraints=1, jacobian=0, hessian=2)
    assert set(timed.time_s) == set(CALLBACKS) and timed.time_s["gradient"] == 0.0
    assert timed.time_s["hessian"] > 0 and timed.seconds == pytest.approx(sum(timed.time_s.values()))


@needs_ipopt
def test_ipopt_callback_counts_are_the_wrappers(pedaling21):
    """solve_ipopt times through the same wrapper: its info counts equal those of a TimedNLP
    around the NLP it was given (as the bench does), its callback time contains that wrapper's, and
    pinped's residual at IPOPT's point (one more c, J, grad f) is evaluated only when asked for."""
    from pinped.solvers.ipopt import TimedNLP, solve_ipopt

    nlp, x0, _ = pedaling21
    outer = TimedNLP(nlp)
    res = solve_ipopt(outer, x0, report_residual=False)
    assert res.converged, res.status
    assert "E_inf_newton" not in res.info
    assert res.info["callback_count"] == outer.count and outer.count["hessian"] >= res.iterations
    assert sum(res.info["callback_time_s"].values()) >= outer.seconds > 0
    outer = TimedNLP(nlp)
    res = solve_ipopt(outer, x0)
    more = {c: outer.count[c] - res.info["callback_count"][c] for c in outer.count}
    assert more == dict(objective=0, gradient=1, constraints=1, jacobian=1, hessian=0)


@needs_ipopt
def test_warm_start_from_newton_multipliers(pedaling21):
    """lam0 / lam_bounds0 in pinped's conventions reach IPOPT as mult_g, z_L, z_U: from Newton's
    primal-dual optimum with a small barrier IPOPT stops at once, and sooner than from x alone."""
    from pinped.solvers.ipopt import solve_ipopt

    nlp, _, ref = pedaling21
    small = {"mu_init": 1e-9, "warm_start_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9}
    warm = solve_ipopt(nlp, ref.x, small, lam0=ref.lam, lam_bounds0=ref.lam_bounds)
    cold = solve_ipopt(nlp, ref.x, small)
    assert warm.converged and cold.converged, (warm.status, cold.status)
    assert warm.info["ipopt_options"]["warm_start_init_point"] == "yes"
    assert warm.iterations <= 3 < cold.iterations
    np.testing.assert_allclose(warm.lam_bounds, ref.lam_bounds, atol=1e-6)
    with pytest.raises(SolverError, match="both lam0 and lam_bounds0"):
        solve_ipopt(nlp, ref.x, lam0=ref.lam)


@needs_ipopt
def test_solve_hands_a_solutions_multipliers_to_ipopt():
    """``pinped.solve(..., solver="ipopt", initial_guess=Solution)`` starts IPOPT from the Solution's
    multipliers too (as the Newton solver): from Newton's optimum it stops at once, sooner than
    from the same x alone."""
    problem = simple_pedaling(nodes=21)
    small = {"mu_init": 1e-9, "warm_start_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9}
    newton = solve(problem, initial_guess=constant_speed_guess(problem), options=QUIET)
    assert newton.converged
    warm = solve(problem, solver="ipopt", initial_guess=newton, options=small)
    cold = solve(problem, solver="ipopt", initial_guess=newton.x, options=small)
    assert warm.converged and cold.converged, (warm.status, cold.status)
    assert warm.iterations <= 3 < cold.iterations


@needs_ipopt
def test_bench_guess_multipliers_need_a_solution(tmp_path):
    from pinped.bench.solvers import run_bench
    from pinped.errors import InputError

    with pytest.raises(InputError, match="carries no multipliers"):
        run_bench("simple-pedaling", str(tmp_path), nodes=11, repeat=1, echo=lambda s: None, multipliers="guess")
    assert not (tmp_path / "solvers.csv").exists()
