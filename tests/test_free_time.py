"""Free final time (pinped.free_time): derivatives of the wrapped NLP against finite differences, a
minimum-time problem with a known optimum, and the refusals."""
import numpy as np
import pytest

from fd import assert_matches_fd, assert_nlp_derivatives_match_fd
from pinped import goals, links
from pinped.errors import ProblemError
from pinped.free_time import FreeTimeNLP, solve_free_time
from pinped.problem import Problem
from pinped.transcription import Transcription


def _rest_to_rest(model, nodes=21, duration=0.8):
    p = Problem(model, duration=duration, nodes=nodes, name="rest-to-rest")
    p.add_torque("slider")
    p.add_goal(goals.Effort())
    for var, a, b in (("q:slider", 0.0, 1.0), ("v:slider", 0.0, 0.0)):
        p.initial(var, a)
        p.final(var, b)
    return p


def test_minimum_time_with_effort_has_the_known_optimum(di_model):
    """min int u^2 dt + c T, rest to rest over 1 m: J(T) = 12 / T^3 + c T, T* = (36 / c)^(1/4); c = 36
    gives T* = 1 s (trapezoidal collocation on 41 nodes: within 1%)."""
    p = _rest_to_rest(di_model, nodes=41, duration=0.7)
    sol = solve_free_time(p, 0.2, 5.0, time_weight=36.0)
    assert sol.converged, sol.status
    T = sol.extra["final_time_s"]
    assert T == pytest.approx(1.0, rel=0.01)
    assert sol.time[-1] == pytest.approx(T) and sol.q[-1, 0] == pytest.approx(1.0, abs=1e-8)
    assert sol.objective == pytest.approx(12 / T ** 3 + 36 * T, rel=0.01)


def test_average_speed_row_and_division_by_displacement_match_fd(di_model):
    p = Problem(di_model, duration=0.6, nodes=5, name="speed")
    p.add_torque("slider")
    p.add_goal(goals.Effort(exponent=3))
    p.add_goal(goals.Final(lambda n: n.v("slider") ** 2 + n.q("slider") ** 2, name="end"), 0.3)
    p.initial("q:slider", 0.0)
    links.link(p, [(4, "v:slider", 1.0), (0, "v:slider", -1.0)])
    base = links.apply(Transcription(p))
    nlp = FreeTimeNLP(base, 0.1, 2.0, average_speed=("slider", 1.2), divide_by_displacement=True, time_weight=0.1)
    assert (nlp.n, nlp.m) == (base.n + 1, base.m + 1)
    rng = np.random.default_rng(7)
    x = np.append(rng.uniform(-1, 1, base.n), 0.73)
    assert_matches_fd(nlp.gradient(x), nlp.objective, x, what="free-time gradient")
    assert_nlp_derivatives_match_fd(nlp, x, rng.standard_normal(nlp.m), what="free time")
    # at T = T0 the wrapped NLP is the transcription plus the speed row and the time term
    x0 = np.append(x[:-1], 0.6)
    np.testing.assert_allclose(nlp.constraints(x0)[: base.m], base.constraints(x0[:-1]), rtol=0, atol=1e-12)
    row = x0[4 * base.nw + base.layout.index("q:slider")] - x0[base.layout.index("q:slider")] - 1.2 * 0.6
    assert nlp.constraints(x0)[-1] == pytest.approx(row)
    assert nlp.objective(x0) == pytest.approx(base.objective(x0[:-1]) / (1.2 * 0.6) + 0.1 * 0.6)


def test_time_dependent_goal_is_refused(di_model):
    p = _rest_to_rest(di_model)
    p.add_goal(goals.Track("q:slider", lambda t: t))
    with pytest.raises(ProblemError, match="goal 'track_q:slider' .* depends on the time t"):
        FreeTimeNLP(links.apply(Transcription(p)), 0.5, 2.0)


def test_bad_bounds_are_refused(di_model):
    p = _rest_to_rest(di_model)
    base = links.apply(Transcription(p))
    with pytest.raises(ProblemError, match="need 0 < lower <= upper"):
        FreeTimeNLP(base, 2.0, 1.0)
    with pytest.raises(ProblemError, match="needs average_speed"):
        FreeTimeNLP(base, 0.5, 2.0, divide_by_displacement=True)
