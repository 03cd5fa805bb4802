"""``pinped bench iteration``: the timing proxy, the CasADi + IPOPT referee of the swing-up, the table."""
import json

import numpy as np
import pytest
from cli_run import cli

from pinped.bench.iteration import TimingProxy, callback_times
from pinped.bench.referee_swingup import chain_dynamics, solve_referee, swingup_problem


class _Counting:
    """A stand-in NLP whose callbacks only count."""

    m = 1

    def __init__(self):
        self.seen = []

    def objective(self, x):
        self.seen.append("objective")
        return 0.0

    def gradient(self, x):
        return x

    def constraints(self, x):
        return x

    def jacobian(self, x):
        return x

    def hessian(self, x, lam, sigma=1.0):
        return x


def test_proxy_files_calls_after_the_first_of_a_kind_in_an_iteration_as_line_search():
    p = TimingProxy(_Counting())
    x = np.zeros(2)
    p.constraints(x), p.constraints(x), p.jacobian(x)  # initial point: no mark yet, all counted
    assert p.calls == dict(evaluation=2, derivatives=1, line_search=0)
    p.mark()
    p.constraints(x), p.jacobian(x), p.hessian(x, x)
    p.constraints(x), p.objective(x), p.jacobian(x)  # trial point: c and J again, f first time
    assert p.calls == dict(evaluation=4, derivatives=3, line_search=2)
    assert p.per_kind["constraints"][0] == 4 and p.per_kind["objective"][0] == 1
    assert p.nlp.seen == ["objective"] and p.m == 1  # forwarded, attributes too
    assert sum(p.seconds.values()) == pytest.approx(sum(s for _, s in p.per_kind.values()))


def test_referee_dynamics_are_pinocchios():
    """The referee's hand-written Lagrange equations equal Pinocchio's RNEA on the URDF."""
    import pinocchio as pin

    pm = swingup_problem(5).model.pin
    tau = chain_dynamics(pm)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q, v, a = rng.normal(size=(3, pm.nv))
        np.testing.assert_allclose(np.asarray(tau(q, v, a)).ravel(), pin.rnea(pm, pm.createData(), q, v, a),
                                   rtol=1e-12, atol=1e-12)


def test_referee_optimum_is_pinpeds():
    """Same NLP: from the same straight-line guess the referee (CasADi + IPOPT) reaches the optimum
    that IPOPT reaches on pinped's transcription, and pinped's Newton method accepts it."""
    import pinped
    from pinped.guess import straight_line_guess
    from pinped.solvers.newton import NewtonOptions

    p = swingup_problem(31)
    sol = pinped.solve(p, solver="ipopt")
    newton = pinped.solve(p, initial_guess=sol, options=NewtonOptions(verbose=False))
    assert newton.converged and newton.iterations <= 3, newton.status
    ref = solve_referee(31, straight_line_guess(p))
    assert sol.converged and ref["converged"], (sol.status, ref["status"])
    assert ref["objective"] == pytest.approx(sol.objective, rel=1e-6)
    np.testing.assert_allclose(ref["x"].reshape(31, -1)[:, :2], sol.q, atol=1e-4)


def test_callback_times_are_positive_and_cover_every_callback():
    from pinped.guess import straight_line_guess
    from pinped.transcription import Transcription

    p = swingup_problem(7)
    t = callback_times(Transcription(p), straight_line_guess(p), repeat=2)
    assert set(t) == {"objective", "gradient", "constraints", "jacobian", "hessian"}
    assert all(0 < v < 1 for v in t.values())


def test_bench_iteration_prints_the_table_and_writes_json(tmp_path, capfd):
    pytest.importorskip("cyipopt")
    out = tmp_path / "it.json"
    code, text, err = cli(capfd, "bench", "iteration", "--problem", "swing-up", "--nodes", "21", "--json", out)
    assert code == 0, err
    for label in ("time per iteration (ms)", "evaluation (f, grad f, c)", "derivatives (J, H)", "assembly",
                  "factorization", "solves", "line-search evaluations", "rest", "pinped Newton",
                  "IPOPT (pinped NLP)", "referee, hand-written CasADi", "newton / referee"):
        assert label in text, label
    res = json.loads(out.read_text())
    assert [s["solver"] for s in res["solvers"]] == ["newton", "ipopt"]
    for s in res["solvers"]:
        assert s["converged"] and s["iterations"] > 0
        assert sum(s["parts_s"].values()) == pytest.approx(s["wall_s"])
        assert s["calls"]["derivatives"] >= s["iterations"]  # a Jacobian and a Hessian per iteration at least
    assert res["referee"]["objective"] == pytest.approx(res["solvers"][1]["objective"], rel=1e-6)
    assert "Total wall time" in text.strip().splitlines()[-1]
    assert "bench iteration swing-up" in err  # the progress bar (stderr)


def test_bench_iteration_reports_each_phase_it_announces():
    from pinped.bench.iteration import phases, run

    labels = []
    run("swing-up", 11, ("newton",), max_iter=200, referee=False, progress=labels.append)
    assert labels == ["initial guess", "newton"] and len(labels) == phases("swing-up", ("newton",), False)


def test_bench_iteration_rejects_bad_input(capfd):
    code, _, err = cli(capfd, "bench", "iteration", "--problem", "swing-up", "--solvers", "newton,snopt")
    assert code == 2 and err.startswith("pinped: error:") and "snopt" in err and "Traceback" not in err
    code, _, err = cli(capfd, "bench", "iteration", "--problem", "swing-up", "--nodes", "2")
    assert code == 2 and "--nodes 2" in err
