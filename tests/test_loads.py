"""Loads (Problem.add_load): generalized forces that are not controls, in the multibody residual of
every Transcription. Values, exact derivatives against finite differences (tests/fd.py), closed-form
optima of a loaded double integrator, NodeSymbols.point, and the errors of bad input."""
import dataclasses

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
import scipy.sparse as sp
from conftest import MODELS
from fd import assert_matches_fd
from scipy.integrate import quad

from pinped import goals
from pinped.api import solve
from pinped.errors import InputError, ProblemError
from pinped.goals import NodeSymbols
from pinped.model import load_model
from pinped.problem import Problem
from pinped.solvers.newton import NewtonOptions
from pinped.transcription import Transcription

QUIET = NewtonOptions(verbose=False)
D, T = 1.0, 1.0  # rest-to-rest distance (m) and duration (s) of the double-integrator problems


def _pendulum_load(node):
    """A load of everything a load may depend on: q, v, qdd, t and a link point (N m)."""
    tip = node.point("lower", (0.1, 0.0, -1.0))
    return (-0.7 * node.v("shoulder") * ca.cos(node.q("elbow")) + 0.2 * node.qdd("elbow") * ca.sin(node.t)
            + 3.0 * tip[0] * tip[2])


def _pendulum_problem(nodes=3):
    p = Problem(load_model(MODELS / "double_pendulum.urdf"), duration=0.5, nodes=nodes, name="loaded-pendulum")
    for joint in ("shoulder", "elbow"):
        p.add_torque(joint)
    p.add_goal(goals.Effort())
    p.add_load("elbow", _pendulum_load, name="odd_spring")
    p.add_load("shoulder", lambda node: -1.5 * node.v("shoulder") ** 3, name="cubic_brake")
    return p


def _tip_x_z(model, q):
    data = model.pin.createData()
    pin.framesForwardKinematics(model.pin, data, q)
    return data.oMf[model.frame_id("lower")].act(np.array([0.1, 0.0, -1.0]))[[0, 2]]


def test_load_values_enter_the_residual_rows_of_their_coordinates():
    """constraints(loaded) - constraints(unloaded) = -g(node) on the coordinate rows, 0 elsewhere;
    g evaluated here with numpy and Pinocchio's kinematics."""
    p = _pendulum_problem()
    loaded, plain = Transcription(p), Transcription(dataclasses.replace(p, loads=[]))
    x = np.random.default_rng(0).uniform(-1, 1, loaded.n)
    d = (loaded.constraints(x) - plain.constraints(x))[: loaded.m_nodes].reshape(p.nodes, loaded.nc)
    W, lay, model = loaded.W(x).T, p.layout, p.model
    ish, iel = model.coordinate_index("shoulder"), model.coordinate_index("elbow")
    for k, t in enumerate(p.times):
        q, v, a = W[k, lay.q], W[k, lay.v], W[k, lay.qdd]
        tx, tz = _tip_x_z(model, q)
        g_el = -0.7 * v[ish] * np.cos(q[iel]) + 0.2 * a[iel] * np.sin(t) + 3.0 * tx * tz
        np.testing.assert_allclose(d[k, [iel, ish]], [-g_el, 1.5 * v[ish] ** 3], rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal((loaded.constraints(x) - plain.constraints(x))[loaded.m_nodes:], 0.0)
    F = p.load_function()
    np.testing.assert_allclose(np.asarray(F(W[1], p.times[1])).ravel()[iel], -d[1, iel], rtol=1e-12)


def test_loaded_jacobian_and_hessian_match_fd():
    """Jacobian and Lagrangian Hessian of the loaded NLP (loads on q, v, qdd, t and a link point)
    against central differences."""
    p = _pendulum_problem()
    nlp = Transcription(p)
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.5, 0.5, nlp.n)
    lam = rng.uniform(-1, 1, nlp.m)
    assert_matches_fd(nlp.jacobian_matrix(x).toarray(), nlp.constraints, x, what="loaded constraint Jacobian")
    L = sp.coo_matrix((nlp.hessian(x, lam, 0.7), (nlp.hess_rows, nlp.hess_cols)), shape=(nlp.n, nlp.n)).toarray()
    H = L + np.tril(L, -1).T
    grad = lambda z: 0.7 * nlp.gradient(z) + nlp.jacobian_matrix(z).T @ lam  # noqa: E731
    assert_matches_fd(H, grad, x, what="loaded Lagrangian Hessian")


def test_node_point_is_pinocchio_frame_placement():
    model = load_model(MODELS / "two_link_arm.urdf")
    p = Problem(model, duration=1.0, nodes=3)
    w = ca.SX.sym("w", p.layout.size)
    node = NodeSymbols(p.layout, w, ca.SX.sym("t"))
    f = ca.Function("pts", [w], [node.point("hand"), node.point("upper_arm", (0.1, -0.05, 0.02))])
    data = model.pin.createData()
    for q in np.random.default_rng(2).uniform(-2, 2, (4, model.nq)):
        pin.framesForwardKinematics(model.pin, data, q)
        hand, off = (np.asarray(z).ravel() for z in f(np.r_[q, np.zeros(p.layout.size - model.nq)]))
        np.testing.assert_allclose(hand, data.oMf[model.frame_id("hand")].translation, atol=1e-14)
        np.testing.assert_allclose(off, data.oMf[model.frame_id("upper_arm")].act(np.array([0.1, -0.05, 0.02])),
                                   atol=1e-14)


def _rest_to_rest(nodes, force=0.0, brake=0.0):
    """Unit mass on a rail, x(0) = v(0) = 0 to x(T) = D, v(T) = 0, min integral u^2, with the loads
    ``force`` (N, constant) and ``-brake * v`` (N)."""
    p = Problem(load_model(MODELS / "double_integrator.urdf"), duration=T, nodes=nodes, name="rail")
    p.add_torque("slider")
    if force:
        p.add_load("slider", lambda node: force, name="push")
    if brake:
        p.add_load("slider", lambda node: -brake * node.v("slider"), name="brake")
    p.add_goal(goals.Effort())
    for var, start, end in (("q:slider", 0.0, D), ("v:slider", 0.0, 0.0)):
        p.initial(var, start)
        p.final(var, end)
    return p


def _solved(p):
    sol = solve(p, options=QUIET)
    assert sol.converged, sol.status
    return sol


def _second_order(errors):
    """Errors at h and h/2 fall by about 4 (second-order convergence to the closed form)."""
    ratio = errors[0] / errors[1]
    assert 3.5 < ratio < 4.5, errors


def test_constant_force_shifts_the_control_by_minus_f():
    """m xdd = u + F. Since integral xdd = 0 rest to rest, J = integral xdd^2 + F^2 T: the optimal
    acceleration is the unloaded one, 6 D / T^2 (1 - 2 t / T), u* = that - F and
    J* = 12 D^2 / T^3 + F^2 T. The discrete problem keeps the identity exactly (trapezoid weights sum
    xdd to v(T) - v(0) = 0); the discrete optimum converges to the closed form at second order."""
    F = 2.0
    free, loaded = _solved(_rest_to_rest(21)), _solved(_rest_to_rest(21, force=F))
    np.testing.assert_allclose(loaded.controls, free.controls - F, atol=1e-10)
    assert loaded.objective == pytest.approx(free.objective + F ** 2 * T, rel=1e-12)
    j_err, u_err = [], []
    for nodes in (21, 41):
        sol = loaded if nodes == 21 else _solved(_rest_to_rest(nodes, force=F))
        u_star = 6 * D / T ** 2 * (1 - 2 * sol.time / T) - F
        j_err.append(abs(sol.objective - (12 * D ** 2 / T ** 3 + F ** 2 * T)))
        u_err.append(np.abs(sol.controls[1:-1, 0] - u_star[1:-1]).max())  # interior nodes; the ends are O(h)
    _second_order(j_err)
    _second_order(u_err)


def test_brake_changes_the_solution_as_the_equations_say():
    """m xdd = u - k v: at every node u = qdd + k v (the residual), and the optimum of
    integral (xdd + k v)^2 = integral xdd^2 + k^2 v^2 (the cross term integrates to k [v^2] = 0).
    Euler-Lagrange with the constraint integral v = D: v'' - k^2 v = const; with v(0) = v(T) = 0,
    v = alpha + beta cosh(k (t - T/2)), alpha = -beta cosh(k T/2),
    beta = D / (2 sinh(k T/2) / k - T cosh(k T/2)); u* = v' + k v and J* = integral u*^2."""
    k = 2.0
    beta = D / (2 * np.sinh(k * T / 2) / k - T * np.cosh(k * T / 2))
    alpha = -beta * np.cosh(k * T / 2)

    def u_star(t):
        s = t - T / 2
        return beta * k * np.sinh(k * s) + k * (alpha + beta * np.cosh(k * s))

    J_star = quad(lambda t: u_star(t) ** 2, 0.0, T, epsabs=1e-13, epsrel=1e-13)[0]
    assert J_star > 12 * D ** 2 / T ** 3  # the brake costs effort
    j_err, u_err = [], []
    for nodes in (21, 41):
        sol = _solved(_rest_to_rest(nodes, brake=k))
        np.testing.assert_allclose(sol.controls[:, 0], sol.qdd[:, 0] + k * sol.v[:, 0], atol=1e-10)
        j_err.append(abs(sol.objective - J_star))
        u_err.append(np.abs(sol.controls[1:-1, 0] - u_star(sol.time[1:-1])).max())
    _second_order(j_err)
    _second_order(u_err)


def test_forward_simulation_applies_the_loads():
    """pinped verify's simulator uses the same load expressions: it reproduces the collocated rates
    of a braked solution at every node; a load of qdd is refused there."""
    from pinped.verify import forward_simulation

    p = _rest_to_rest(21, brake=2.0)
    rep = forward_simulation(p, _solved(p))
    assert rep["node_rate_residual"] < 1e-10
    p.add_load("slider", lambda node: -0.1 * node.qdd("slider"), name="added_mass")
    with pytest.raises(InputError, match="depends on qdd"):
        forward_simulation(p, _solved(p))


@pytest.mark.parametrize("coordinate, torque, match", [
    ("wrist", lambda n: 1.0, "no coordinate named 'wrist'"),
    ("slider", 3.0, "must be a function"),
    ("slider", lambda n: -n.u("tau_slider"), "depends on u:tau_slider"),
    ("slider", lambda n: ca.vertcat(n.q("slider"), n.v("slider")), "must return a CasADi SX scalar"),
    ("slider", lambda n: "1", "must return a CasADi SX scalar"),
    ("slider", lambda n: n.point("wheel")[0], "no link named 'wheel'"),
    ("slider", lambda n: n.v("elbow"), "no variable named 'v:elbow'"),
    ("slider", lambda n: float("nan"), "not finite"),
])
def test_bad_loads_are_refused_with_one_line(coordinate, torque, match):
    p = _rest_to_rest(5)
    with pytest.raises(ProblemError, match=match) as err:
        p.add_load(coordinate, torque, name="bad")
    msg = str(err.value)
    assert msg.startswith("load 'bad' of problem 'rail': ") and "\n" not in msg
    assert p.loads == []


def test_load_names_are_unique():
    p = _rest_to_rest(5, brake=1.0)
    with pytest.raises(ProblemError, match="load 'brake' of problem 'rail': a load of that name exists"):
        p.add_load("slider", lambda n: 1.0, name="brake")
    assert p.add_load("slider", lambda n: 1.0).name == "load_slider"
