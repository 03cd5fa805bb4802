"""Parts of the Newton solver's globalization (pinped/solvers/newton.py) on problems
where each part is what decides the outcome."""
import numpy as np
import pytest

from pinped.guess import repair_closures
from pinped.problems.simple_pedaling import simple_pedaling
from pinped.solvers.newton import (LM_START, LOCAL_DECREASE, NewtonOptions, _lm_step, _merit_step,
                                   _near_step, _Saddle, solve_newton)
from pinped.transcription import Transcription
from pinped.transcription.nlp import NLP


class PseudoHuber(NLP):
    """min sqrt(1 + x0^2) + x1^2/2  s.t.  x1 = 0: the minimum is x = 0, and from |x0| > 1/sqrt(2)
    the plain Newton step x0 -> -x0^3 overshoots (|E| does not halve)."""

    n, m = 2, 1
    x_lb = np.full(2, -np.inf)
    x_ub = np.full(2, np.inf)
    jac_rows, jac_cols = np.array([0]), np.array([1])
    hess_rows, hess_cols = np.array([0, 1]), np.array([0, 1])

    def objective(self, x):
        return float(np.sqrt(1 + x[0] ** 2) + 0.5 * x[1] ** 2)

    def gradient(self, x):
        return np.array([x[0] / np.sqrt(1 + x[0] ** 2), x[1]])

    def constraints(self, x):
        return np.array([x[1]])

    def jacobian(self, x):
        return np.array([1.0])

    def hessian(self, x, lam, sigma=1.0):
        return sigma * np.array([(1 + x[0] ** 2) ** -1.5, 1.0])


def _at(nlp, x):
    S = _Saddle(nlp, NewtonOptions(verbose=False))
    X = np.concatenate([x, np.zeros(S.m + S.p)])
    E, ev = S.evaluate(X)
    P = S.primal_block(ev)
    return S, S.linear_solver(), X, E, ev, S.matrix(ev, P), P


def test_near_step_shift_cuts_the_residual_where_the_newton_step_overshoots():
    nlp = PseudoHuber()
    S, lin, X, E, ev, K, P = _at(nlp, np.array([0.9, 0.0]))
    e_inf = float(np.max(np.abs(E)))
    newton, _ = S.evaluate(X + lin.factor(K)(-E))
    assert np.max(np.abs(newton)) > LOCAL_DECREASE * e_inf  # the uncorrected step is refused
    near = _near_step(S, lin, X, ev, E, K, P, e_inf)
    assert near is not None
    Xt, Et, _, delta = near
    assert delta == e_inf and np.array_equal(Et, S.evaluate(Xt)[0])
    assert np.max(np.abs(Et)) <= LOCAL_DECREASE * e_inf
    # the shift delta = |E|_inf: x0 - g / (h + delta), the Levenberg-Marquardt step
    g, h = nlp.gradient(X[:2])[0], nlp.hessian(X[:2], None)[0]
    assert Xt[0] == pytest.approx(0.9 - g / (h + e_inf), rel=1e-12)


def test_near_step_keeps_the_plain_newton_step_when_it_converges():
    nlp = PseudoHuber()
    S, lin, X, E, ev, K, P = _at(nlp, np.array([0.3, 0.1]))
    Xt, _, _, delta = _near_step(S, lin, X, ev, E, K, P, float(np.max(np.abs(E))))
    assert delta == 0.0
    np.testing.assert_allclose(Xt, X + lin.factor(K)(-E), rtol=0, atol=1e-15)


def test_failed_run_restarts_with_the_safeguards_and_converges():
    """Simplified pedaling at 41 nodes from zeros: the first run diverges (multipliers run away
    along merit steps) and stops; the safeguarded restart from the same guess converges."""
    p = simple_pedaling(nodes=41)
    nlp = Transcription(p)
    x0, _ = repair_closures(p, np.zeros(nlp.n))
    res = solve_newton(nlp, x0, options=NewtonOptions(verbose=False, max_iter=1000))
    info = res.info["restart"]
    assert info["restarted"] and info["after"].startswith(("diverged", "line search failed"))
    assert res.converged, res.status
    assert "safeguarded run restarted" in res.status
    # both runs' records, each with its start
    assert res.iterations == len(res.history) - 2
    assert nlp.max_violation(res.x) < 1e-9
    assert np.max(np.abs(res.lam)) <= NewtonOptions().multiplier_box
    no_restart = solve_newton(nlp, x0, options=NewtonOptions(verbose=False, max_iter=1000, restart=False))
    assert not no_restart.converged and "restart" not in no_restart.info


def test_merit_step_keeps_the_multipliers_in_the_box():
    nlp = PseudoHuber()
    S, lin, X, E, ev, K, P = _at(nlp, np.array([0.9, 0.0]))
    S.box = 1e-3
    d = lin.factor(K)(-E)
    d[2:] = 10.0  # a multiplier step far outside the box
    Xt, alpha, _ = _merit_step(S, X, ev, E, d, 1.0, NewtonOptions(verbose=False))
    assert np.all(np.abs(Xt[2:]) <= 1e-3) and np.array_equal(Xt[:2], X[:2] + alpha * d[:2])


def test_levenberg_marquardt_step_lowers_the_merit_where_the_newton_step_overshoots():
    """PseudoHuber from x0 = 3: the Newton step overshoots to -27; the shifted full step is taken
    after raising the shift, and it lowers the objective."""
    nlp = PseudoHuber()
    S, lin, X, E, ev, K, P = _at(nlp, np.array([3.0, 0.0]))
    o = NewtonOptions(verbose=False)
    Xt, alpha, _, shift = _lm_step(S, lin, X, ev, E, P, LM_START, 1.0, o)
    assert alpha == 1.0 and shift > LM_START
    assert nlp.objective(Xt[:2]) < nlp.objective(X[:2])
    d_newton = lin.factor(K)(-E)
    assert abs(Xt[0] - X[0]) < abs(d_newton[0])
