"""Parts of the Newton solver's globalization (pinped/solvers/newton.py) on problems where each
part is what decides the outcome: inertia control, the filter line search, the second-order
correction, the paper's plain iteration, and the status codes."""
import numpy as np
import pytest

from pinped.solvers.newton import NewtonOptions, Status, saddle_check, solve_newton
from pinped.transcription.nlp import NLP


class Quadratic2D(NLP):
    """min 0.5 x^T Q x + b.x with Q indefinite (eigenvalues a, -1), s.t. x1 = 0 (c = x1): the
    constrained problem is a minimum in x0 when a > 0; its unconstrained one is a saddle."""

    n, m = 2, 1
    x_lb = np.full(2, -np.inf)
    x_ub = np.full(2, np.inf)
    jac_rows, jac_cols = np.array([0]), np.array([1])
    hess_rows, hess_cols = np.array([0, 1]), np.array([0, 1])

    def __init__(self, a=2.0, b=(1.0, 0.5)):
        self.a, self.b = a, np.asarray(b, float)

    def objective(self, x):
        return float(0.5 * (self.a * x[0] ** 2 - x[1] ** 2) + self.b @ x)

    def gradient(self, x):
        return np.array([self.a * x[0], -x[1]]) + self.b

    def constraints(self, x):
        return np.array([x[1]])

    def jacobian(self, x):
        return np.array([1.0])

    def hessian(self, x, lam, sigma=1.0):
        return sigma * np.array([self.a, -1.0])


class PseudoHuber(NLP):
    """min sqrt(1 + x0^2) + x1^2/2  s.t.  x1 = 0: the minimum is x = 0, and from |x0| > 1/sqrt(2)
    the plain Newton step x0 -> -x0^3 overshoots and diverges."""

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


class Circle(NLP):
    """min x0 + x1 s.t. x0^2 + x1^2 = 2 (the minimum (-1, -1), multiplier 1/2), bounds x0 <= 5:
    a curved constraint on which full steps raise the violation (Maratos)."""

    n, m = 2, 1
    x_lb = np.full(2, -np.inf)
    x_ub = np.array([5.0, np.inf])
    jac_rows, jac_cols = np.array([0, 0]), np.array([0, 1])
    hess_rows, hess_cols = np.array([0, 1]), np.array([0, 1])

    def objective(self, x):
        return float(x[0] + x[1])

    def gradient(self, x):
        return np.ones(2)

    def constraints(self, x):
        return np.array([x @ x - 2.0])

    def jacobian(self, x):
        return 2.0 * x

    def hessian(self, x, lam, sigma=1.0):
        return np.full(2, 2.0 * lam[0])


class Maratos(NLP):
    """min 2 (x0^2 + x1^2 - 1) - x0 s.t. x0^2 + x1^2 = 1 (Nocedal & Wright 2006, example 15.4): the
    minimum (1, 0), multiplier -3/2; from a point of the circle near it, the full Newton step raises
    both f and the violation (the Maratos effect)."""

    n, m = 2, 1
    x_lb = np.full(2, -np.inf)
    x_ub = np.full(2, np.inf)
    jac_rows, jac_cols = np.array([0, 0]), np.array([0, 1])
    hess_rows, hess_cols = np.array([0, 1]), np.array([0, 1])

    def objective(self, x):
        return float(2 * (x @ x - 1) - x[0])

    def gradient(self, x):
        return 4 * x - np.array([1.0, 0.0])

    def constraints(self, x):
        return np.array([x @ x - 1.0])

    def jacobian(self, x):
        return 2.0 * x

    def hessian(self, x, lam, sigma=1.0):
        return np.full(2, 4.0 * sigma + 2.0 * lam[0])


QUIET = NewtonOptions(verbose=False)


def test_constrained_minimum_of_an_indefinite_quadratic_in_one_step():
    """The Newton matrix of the equality-constrained quadratic has the inertia of a minimum although
    Q is indefinite: no primal shift; the first step is exact up to the dual regularization mu_min
    (the zero dual pivot of the unpivoted LDL^T asks for it), the second lands on rounding."""
    res = solve_newton(Quadratic2D(), np.array([3.0, 2.0]), options=QUIET)
    assert res.converged and res.code is Status.CONVERGED and res.iterations <= 2
    assert res.residual_history[1] < 1e-6 and res.residual_history[-1] < 1e-14
    np.testing.assert_allclose(res.x, [-0.5, 0.0], atol=1e-14)
    assert res.info["steps"]["corrected"] == 0


def test_inertia_control_refuses_the_maximum_the_plain_step_goes_to():
    """With a < 0 the only stationary point in x0 is a maximum. The plain iteration (no inertia
    control) jumps there in one step and the final check reports a saddle; the default run shifts
    the primal block (its steps descend) and never reports that point as a minimum."""
    nlp = Quadratic2D(a=-1.0)
    plain = solve_newton(nlp, np.array([0.3, 0.2]), options=NewtonOptions(verbose=False, globalization="none"))
    assert plain.code is Status.SADDLE and not plain.converged
    assert plain.info["inertia"][1] > nlp.m
    run = solve_newton(nlp, np.array([0.3, 0.2]), options=NewtonOptions(verbose=False, max_iter=20))
    assert not run.converged
    assert run.info["steps"]["corrected"] == run.iterations > 0
    assert nlp.objective(run.x) < nlp.objective(np.array([0.3, 0.0]))  # it went downhill


def test_filter_line_search_damps_the_overshooting_newton_step():
    """From x0 = 3 the full Newton step goes to x0 = -27 (f rises, theta stays 0): refused."""
    nlp = PseudoHuber()
    res = solve_newton(nlp, np.array([3.0, 0.0]), options=QUIET)
    assert res.converged, res.status
    assert res.info["steps"]["damped"] >= 1
    np.testing.assert_allclose(res.x, 0.0, atol=1e-9)


def test_second_order_correction_on_a_curved_constraint():
    """Maratos's example from (cos 0.3, sin 0.3), multiplier -3/2: the full step is refused (f and
    theta rise); the correction keeps it full, and the run converges quadratically to (1, 0)."""
    nlp = Maratos()
    x0 = np.array([np.cos(0.3), np.sin(0.3)])
    full = x0 + np.linalg.solve(np.array([[1.0, 0, 2 * x0[0]], [0, 1.0, 2 * x0[1]], [2 * x0[0], 2 * x0[1], 0]]),
                                -np.r_[nlp.gradient(x0) - 1.5 * nlp.jacobian(x0), 0.0])[:2]
    assert nlp.objective(full) > nlp.objective(x0) and abs(nlp.constraints(full)[0]) > 1e-3
    res = solve_newton(nlp, x0, np.array([-1.5]), options=QUIET)
    assert res.converged, res.status
    np.testing.assert_allclose(res.x, [1.0, 0.0], atol=1e-10)
    np.testing.assert_allclose(res.lam, [-1.5], atol=1e-10)
    assert res.info["steps"]["soc"] >= 1 and res.info["steps"]["damped"] == 0
    e = res.residual_history
    assert e[-2] < 1e-4 and e[-1] <= max(10 * e[-2] ** 2, 1e-14)


def test_saddle_check_tells_the_two_stationary_points_of_the_circle():
    """(-1, -1) with lam = 1/2 is the minimum; (1, 1) with lam = -1/2 the maximum."""
    nlp = Circle()
    nu = np.zeros(1)
    assert saddle_check(nlp, np.array([-1.0, -1.0]), np.array([0.5]), nu)["saddle"] is False
    assert saddle_check(nlp, np.array([1.0, 1.0]), np.array([-0.5]), nu)["saddle"] is True


@pytest.mark.parametrize("method", ["superlu", "ldl", "banded"])
def test_every_linear_solver_gives_the_same_run(method):
    nlp = Circle()
    res = solve_newton(nlp, np.array([0.5, -2.0]), options=NewtonOptions(verbose=False, linear_solver=method))
    ref = solve_newton(nlp, np.array([0.5, -2.0]), options=QUIET)
    assert res.converged and res.iterations == ref.iterations
    np.testing.assert_allclose(res.x, ref.x, atol=1e-12)


def test_statuses_are_codes():
    nlp = PseudoHuber()
    capped = solve_newton(nlp, np.array([3.0, 0.0]), options=NewtonOptions(verbose=False, max_iter=1))
    assert capped.code is Status.MAX_ITER and capped.status.startswith("maximum iterations (1)")
    stopped = solve_newton(nlp, np.array([3.0, 0.0]), options=QUIET, should_stop=lambda: True)
    assert stopped.code is Status.INTERRUPTED and stopped.iterations == 0
    with pytest.raises(ValueError, match="globalization"):
        solve_newton(nlp, np.zeros(2), options=NewtonOptions(globalization="al"))


def test_theta_max_refuses_the_first_step_that_multiplies_the_violation():
    """Simplified pedaling (41 nodes) from the straight line: the first full Newton step multiplies
    theta by thousands while f falls. The filter's ceiling theta_max (theta_max_factor x theta(x0))
    refuses it by default; with IPOPT's 1e4 it is taken and the multipliers run away. (At 21 nodes
    whether the default run then converges changes with rounding-level changes of the evaluation.)"""
    from pinped.guess import repair_closures, straight_line_guess
    from pinped.problems.simple_pedaling import simple_pedaling
    from pinped.transcription import Transcription

    problem = simple_pedaling(nodes=41)
    nlp = Transcription(problem)
    x0, _ = repair_closures(problem, straight_line_guess(problem))
    res = solve_newton(nlp, x0, options=NewtonOptions(verbose=False, max_iter=100))
    assert res.converged, res.status
    lax = solve_newton(nlp, x0, options=NewtonOptions(verbose=False, max_iter=100, theta_max_factor=1e4))
    assert not lax.converged and lax.residual_history[-1] > 1e6


def test_watchdog_leaves_the_short_step_trap():
    """The double-pendulum swing-up (51 nodes) from x = 0: every filter step is cut to ~1/128 and
    theta creeps down by 1 % a step. The watchdog's full steps on trust get out; without it the
    run is still at |E| ~ 3 after 150 iterations."""
    from pinped.problems.swingup import build
    from pinped.transcription import Transcription

    nlp = Transcription(build(51))
    x0 = np.zeros(nlp.n)
    res = solve_newton(nlp, x0, options=NewtonOptions(verbose=False, max_iter=300))
    assert res.converged, res.status
    assert res.info["steps"]["watchdog"] > 0
    without = solve_newton(nlp, x0, options=NewtonOptions(verbose=False, max_iter=150, watchdog_trigger=10 ** 9))
    assert not without.converged and without.residual_history[-1] > 1.0


@pytest.mark.parametrize("how", ["breakdown", "zero pivots"])
def test_a_singular_unshifted_matrix_is_not_factorized_again(monkeypatch, how):
    """A primal block whose unshifted Newton matrix is singular (simulated: every factorization
    without a curvature shift breaks down, as SuperLU's does on pedaling at 101 and 201 nodes, or
    reports zero pivots, as QDLDL's does at 26 and 51): after the first local step whose unshifted
    trial failed, later local steps start shifted instead of repeating the failing factorization;
    the run still converges to the circle's minimum."""
    from pinped.solvers import newton
    from pinped.solvers.linalg import SingularMatrix

    real = newton._Run.factor
    unshifted = []

    def degenerate(run, hv, st, mu, delta, numerical_delta=0.0):
        F = real(run, hv, st, mu, delta, numerical_delta)
        if numerical_delta:  # the trial with only the tiny shift
            unshifted.append(st.local)
            if how == "breakdown":
                raise SingularMatrix("simulated zero pivot")
            pos, neg, _ = F.inertia
            F.inertia = (pos - 1, neg, 1)
        return F

    monkeypatch.setattr(newton._Run, "factor", degenerate)
    res = solve_newton(Circle(), np.array([0.5, -2.0]), options=QUIET)
    assert res.converged, res.status
    np.testing.assert_allclose(res.x, [-1.0, -1.0], atol=1e-9)
    local_steps = sum(h["step"] == 1.0 for h in res.history[1:])
    assert local_steps >= 4
    assert unshifted == [False, True]  # the first step's trial and one local step's, no more
