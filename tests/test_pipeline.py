"""The solve pipeline (pinped.pipeline): one sequence for the CLI, the sweeps and the benchmarks."""
import json

import numpy as np

from pinped import pipeline


def test_run_builds_guesses_solves_packages_and_writes(tmp_path):
    sol = pipeline.run("simple-pedaling", tmp_path / "out", nodes=11)
    assert sol.converged and sol.nodes == 11
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["converged"] is True and s["total_iterations"] == sol.iterations
    assert 0 < s["setup_time_s"] <= s["guess_time_s"] <= s["total_wall_time_s"]


def test_start_takes_a_built_problem_and_the_stages_match_run():
    from pinped.problems.simple_pedaling import simple_pedaling

    p = simple_pedaling(nodes=9, cadence_rpm=50.0)
    r = pipeline.start("simple-pedaling", problem=p)
    assert r.problem is p and r.entry.build is simple_pedaling
    guess = pipeline.initial_guess(r)
    np.testing.assert_array_equal(guess, r.entry.guess(p))
    sol = pipeline.solve(r, guess)
    assert pipeline.package(r, sol) == {}  # simple-pedaling has no summary figures of its own
    again = pipeline.run("simple-pedaling", nodes=9, cadence_rpm=50.0)
    assert again.iterations == sol.iterations and again.objective == sol.objective
