"""The Newton solver on problems with known optima, and the simplified pedaling solve."""
import json
import subprocess
import sys

import numpy as np
import pytest

from pinped import goals
from pinped.api import convergence_order, solve
from pinped.problem import Problem
from pinped.problems.simple_pedaling import constant_speed_guess, simple_pedaling
from pinped.solvers.newton import NewtonOptions

QUIET = NewtonOptions(verbose=False)


def test_velocity_transfer_exact_optimum(di_model):
    """min int u^2, v(0)=0 -> v(T)=V: u* = V/T, J* = V^2/T; trapezoidal collocation is exact here."""
    T, V = 2.0, 3.0
    p = Problem(di_model, T, 21)
    p.add_torque("slider")
    p.add_goal(goals.Effort())
    for name, val in (("q:slider", 0.0), ("v:slider", 0.0)):
        p.initial(name, val)
    p.final("v:slider", V)
    sol = solve(p, options=QUIET)
    assert sol.converged
    assert sol.objective == pytest.approx(V ** 2 / T, rel=1e-9)
    np.testing.assert_allclose(sol.controls[:, 0], V / T, atol=1e-8)


def test_rest_to_rest_transfer_converges_to_continuous_optimum(di_model):
    """x: 0 -> 1 at rest, T = 1: u* = 6 - 12 t, J* = 12; the discrete optimum is O(h^2) away."""
    errs = []
    for N in (51, 101):
        p = Problem(di_model, 1.0, N)
        p.add_torque("slider")
        p.add_goal(goals.Effort())
        for name, val in (("q:slider", 0.0), ("v:slider", 0.0)):
            p.initial(name, val)
        p.final("q:slider", 1.0)
        p.final("v:slider", 0.0)
        sol = solve(p, options=QUIET)
        assert sol.converged and sol.max_constraint_violation < 1e-10
        errs.append(abs(sol.objective - 12.0))
        err = sol.controls[:, 0] - (6 - 12 * sol.time)
        assert np.max(np.abs(err[1:-1])) < 30.0 / N ** 2  # O(h^2) inside
        assert np.max(np.abs(err[[0, -1]])) < 6.0 / N  # O(h) at the two end nodes (half weights)
    assert errs[1] < 1e-2 and errs[0] / errs[1] == pytest.approx(4.0, rel=0.1)  # second order


def test_active_control_bound_known_optimum(di_model):
    """min int (u - t)^2 with u <= 0.5 on [0, 1]: u*_k = min(t_k, 0.5) node by node, and J* is the
    quadrature of (t - 0.5)_+^2 (continuous value 1/24)."""
    N = 101
    p = Problem(di_model, 1.0, N)
    p.add_torque("slider", upper=0.5)
    p.add_goal(goals.Track("u:tau_slider", lambda t: t))
    p.initial("q:slider", 0.0)
    p.initial("v:slider", 0.0)
    sol = solve(p, options=QUIET)
    assert sol.converged
    t = sol.time
    np.testing.assert_allclose(sol.controls[:, 0], np.minimum(t, 0.5), atol=1e-8)
    w = np.full(N, t[1]); w[[0, -1]] /= 2
    assert sol.objective == pytest.approx(np.sum(w * np.maximum(t - 0.5, 0) ** 2), rel=1e-8)
    assert sol.objective == pytest.approx(1 / 24, rel=1e-3)
    assert np.all(sol.lam_bounds <= 1e-12)  # sign convention: -lam is the KKT multiplier


@pytest.mark.parametrize("nodes", [21, 101])
def test_simple_pedaling_converges_quadratically(nodes):
    p = simple_pedaling(nodes=nodes)
    sol = solve(p, initial_guess=constant_speed_guess(p), options=QUIET)
    assert sol.converged, sol.status
    assert sol.max_constraint_violation <= 1e-8
    rpm = sol.v[:, 0] * 60 / (2 * np.pi)
    assert np.all(np.abs(rpm - 60) < 3.0)  # documented band: 60 +- 3 rpm
    orders = convergence_order(sol.residual_history)
    e = sol.residual_history
    # quadratic finish: order >= 1.8, or a last step from |E| > 1e-7 onto the rounding floor (its
    # order is then a lower bound: 6.9e-7 -> 9.0e-12 at 101 nodes reads 1.79)
    assert orders and (orders[-1] >= 1.8 or (e[-1] < 1e-11 and orders[-1] >= 1.7)), e
    # the torque bound is active somewhere and respected everywhere (within the tolerance)
    tau = sol.controls[:, 0]
    assert np.max(np.abs(tau)) == pytest.approx(15.0, abs=1e-8)


def test_simple_pedaling_no_odd_even_oscillation():
    p = simple_pedaling(nodes=101)
    sol = solve(p, initial_guess=constant_speed_guess(p), options=QUIET)
    u = sol.controls[:, 0]
    du = np.diff(u)
    flips = np.sign(du[1:]) != np.sign(du[:-1])  # at interior nodes 1..N-2
    active = np.flatnonzero(np.abs(u) > 15.0 - 1e-6)
    far = np.min(np.abs(np.arange(1, len(u) - 1)[:, None] - active[None, :]), axis=1) > 8
    assert np.mean(flips[far]) < 0.15  # away from the kinks where the bound switches on and off


def test_convergence_order_measure():
    """log(E_k+1/E_k) / log(E_k/E_k-1) on the steps from 1e-7 <= |E_k| <= 0.1: quadratic steps read
    2 whatever their constant, a linear tail reads 1, an exact last step (a QP) reads as the lower
    bound it gives, and steps from below 1e-7 (rounding) are left out."""
    for C in (1e-3, 1.0, 10.0):  # E_k+1 = C E_k^2
        e = [1e-2 / C]
        while e[-1] > 1e-14:
            e.append(C * e[-1] ** 2)
        orders = convergence_order(e)
        assert orders and orders == pytest.approx([2.0] * len(orders), rel=1e-9), (C, e)
    assert max(convergence_order([1e-1 * 0.5 ** k for k in range(20)])) == pytest.approx(1.0)
    qp = convergence_order([1e-1, 6.4e-2, 3.2e-2, 2.6e-2, 3.6e-15])
    assert qp[-1] > 8 and min(qp) < 1.0
    assert convergence_order([1e-2, 1e-3, 1e-5, 1e-6, 1e-14]) == pytest.approx([2.0, 0.5, 8.0], rel=1e-12)
    assert convergence_order([1e-2, 1e-3, 1e-5, 1e-8, 1e-14]) == pytest.approx([2.0, 1.5], rel=1e-12)  # from 1e-8: left out
    # only the terminal phase, the final run of decreasing |E|: the rise to 1e-2 starts it
    assert convergence_order([1e-2, 1e-3, 1e-2, 1e-3, 1e-5, 1e-9]) == pytest.approx([2.0, 2.0], rel=1e-12)
    assert convergence_order([1e-8, 1e-14]) is None and convergence_order([1.0, 0.5]) is None


def test_simpson_rule_weights_and_odd_nodes(di_model):
    from pinped.errors import ProblemError
    from pinped.transcription.collocation import quadrature_weights

    w = quadrature_weights("simpson", 5, 0.5)
    np.testing.assert_allclose(w, np.array([1, 4, 2, 4, 1]) * 0.5 / 3)
    t = np.linspace(0, 2, 5)
    assert np.sum(w * t ** 3) == pytest.approx(4.0)  # exact for cubics
    with pytest.raises(ProblemError, match="odd node count"):
        Problem(di_model, 1.0, 20, quadrature="simpson")


def test_cli_solve_writes_summary(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "pinped", "solve", "simple-pedaling", "--nodes", "21",
                        "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    for key in ("problem", "solver", "converged", "status", "nodes", "iterations", "residual_history",
                "unknowns", "primal_unknowns", "objective", "max_constraint_violation", "wall_time_s"):
        assert key in s
    assert s["converged"] is True and s["nodes"] == 21 and len(s["residual_history"]) == s["iterations"] + 1
    z = np.load(out / "solution.npz")
    assert z["q"].shape == (21, 5) and list(z["control_names"]) == ["tau_crank"]


def _double_well(di_model, nodes=21):
    """Cost int (q^2 - 1)^2 + 0.01 u^2 with q free: q = v = u = 0 is a stationary point where the
    reduced Hessian is negative along q (a saddle of the NLP); the minima are near q = +-1."""
    p = Problem(di_model, 1.0, nodes)
    p.add_torque("slider")
    p.add_goal(goals.Custom(lambda n: (n.q("slider") ** 2 - 1) ** 2, name="double_well"))
    p.add_goal(goals.Effort(), 0.01)
    return p


def test_saddle_start_is_detected(di_model):
    """x0 = 0 of the double well is a stationary point (E = 0 exactly) on the hump: without the
    inertia check it counts as converged; with it the run reports the saddle, and from a start
    just off it the inertia-controlled steps go down into a well."""
    p = _double_well(di_model)
    from pinped.transcription import Transcription

    x0 = np.zeros(Transcription(p).n)
    plain = solve(p, initial_guess=x0, options=NewtonOptions(verbose=False, check_inertia=False))
    assert plain.converged and plain.iterations == 0 and np.all(plain.q == 0)
    sol = solve(p, initial_guess=x0, options=QUIET)
    assert not sol.converged and sol.extra["status_code"] == "saddle point", sol.status
    assert sol.extra["saddle"] is True
    off = solve(p, initial_guess=x0 + 1e-3, options=QUIET)
    assert off.converged, off.status
    assert off.extra["saddle"] is False
    assert off.extra["inertia"] == [off.primal_unknowns, off.unknowns - off.primal_unknowns, 0]
    assert np.all(np.abs(np.abs(off.q[:, 0]) - 1.0) < 0.1)  # in a well, not on the hump
    assert off.objective < plain.objective


def test_linear_solvers_agree():
    """The symmetric-mode SuperLU LDL^T (default), QDLDL and the paper's banded LU after RCM (LAPACK
    dgbtrf/dgbtrs) solve the same Newton systems: a random banded symmetric quasi-definite matrix to
    rounding, with the same inertia, and simplified pedaling to the same solution and iteration
    count."""
    import scipy.sparse as sp

    from pinped.solvers.linalg import SymmetricSolver

    rng = np.random.default_rng(3)
    n = 200
    off = [rng.normal(size=n - k) for k in (1, 3)]
    diag = np.where(np.arange(n) < 120, 5.0, -5.0) + rng.normal(size=n) * 0.1
    A = sp.diags([off[1], off[0], diag, off[0], off[1]], [-3, -1, 0, 1, 3], format="csc")
    U = sp.triu(A, format="csc")
    r = rng.normal(size=n)
    want = (int(np.sum(np.linalg.eigvalsh(A.toarray()) > 0)), int(np.sum(np.linalg.eigvalsh(A.toarray()) < 0)), 0)
    for method in ("superlu", "ldl", "banded"):
        factor = SymmetricSolver(A, method).factor(U)
        assert factor.inertia == want, method
        for rhs in (r, 2 * r + 1):  # one factorization, several right-hand sides
            assert np.max(np.abs(A @ factor.solve(rhs) - rhs)) < 1e-12
    p = simple_pedaling(nodes=21)
    runs = [solve(p, initial_guess=constant_speed_guess(p), options=NewtonOptions(verbose=False, linear_solver=m))
            for m in ("superlu", "ldl", "banded")]
    assert all(s.converged for s in runs)
    assert runs[0].iterations == runs[1].iterations == runs[2].iterations
    for other in runs[1:]:
        np.testing.assert_allclose(runs[0].x, other.x, atol=1e-9)


def test_node_order_keeps_nodes_together_and_factorizes_exactly():
    """The Newton matrix's node order (``SaddleSystem.node_order``) of a transcription (one pedaling
    cycle, 11 nodes) is a permutation in which the nodes come one after another, with an envelope
    smaller than RCM's; SuperLU in it gives the dense inertia and solves to rounding; a given order
    with a larger envelope than RCM's is not used."""
    import scipy.sparse as sp

    from pinped.problems.pedaling import build
    from pinped.problems.pedaling_guess import kinematic_pedaling_guess
    from pinped.solvers.linalg import SymmetricSolver, envelope, rcm_permutation
    from pinped.solvers.saddle import SaddleSystem
    from pinped.transcription import Transcription

    problem = build(nodes=11, periodic=True, cycles=1)
    nlp = Transcription(problem)
    S = SaddleSystem(nlp)
    name, perm = S.node_order()
    assert name == "node" and np.array_equal(np.sort(perm), np.arange(S.N))
    primal = perm[perm < S.n]
    assert np.all(np.diff(primal // nlp.nw) >= 0)  # the variables node by node
    rng = np.random.default_rng(5)
    x = kinematic_pedaling_guess(problem)
    ev = S.evaluate(x)
    U = S.matrix(nlp.hessian(x, rng.normal(size=S.m), 1.0), ev, rng.random(S.p) < 0.3, mu=1e-3, delta=50.0)
    K = (U + sp.triu(U, 1).T).toarray()
    w = np.linalg.eigvalsh(K)
    lin = SymmetricSolver(S.pattern(), "superlu", S.node_order)
    assert lin.ordering == "node"
    F = lin.factor(U)
    assert F.inertia == (int(np.sum(w > 0)), int(np.sum(w < 0)), 0)
    r = rng.normal(size=S.N)
    assert np.max(np.abs(K @ F.solve(r) - r)) < 1e-10 * np.max(np.abs(r))
    scrambled = rng.permutation(S.N)
    assert envelope(S.pattern(), scrambled) > envelope(S.pattern(), rcm_permutation(S.pattern()))
    assert SymmetricSolver(S.pattern(), "superlu", lambda: ("scrambled", scrambled)).ordering == "rcm"
