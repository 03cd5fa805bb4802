"""The pedaling problem (eq. 30): reference CSV, load, guess, a reduced solve (one cycle, dt = 0.04 s)
with the benchmark's checks, and the forward-simulation check of `pinped verify`."""
import dataclasses
import functools
import json
import re
import sys

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sp
from conftest import ROOT
from fd import assert_matches_fd

from pinped.errors import InputError
from pinped.goals import fourier
from pinped.model.kinematics import SymbolicKinematics
from pinped.problems import pedaling
from pinped.problems.pedaling_guess import kinematic_pedaling_guess
from pinped.solvers.newton import NewtonOptions
from pinped.transcription import Transcription

REDUCED = dict(cycles=1, dt=0.04)


@functools.lru_cache(maxsize=None)
def reduced():
    """(problem, solution) of the reduced problem, solved with the continuation (cached)."""
    from pinped import pipeline

    p = pedaling.build(**REDUCED)
    return p, pipeline.run("pedaling", problem=p, newton=NewtonOptions(verbose=False))


def _csv(tmp_path, text):
    f = tmp_path / "ref.csv"
    f.write_text(text)
    return f


def _rows(n=20):
    return "".join(f"{a},{-20 + 10 * np.sin(np.radians(a)):.4f}\n" for a in np.linspace(0, 342, n))


@pytest.mark.parametrize("text, message", [
    ("crank_angle_deg,foot\n" + _rows(), "missing column(s) pedal_angle_deg"),
    ("crank_angle_deg,pedal_angle_deg\n" + _rows().replace("-20.0000", "nan", 1), "NaN or infinite value in data row 1"),
    ("crank_angle_deg,pedal_angle_deg\n" + _rows(10) + "0,1\n" + _rows(10), "must increase strictly; data row 11 (0) follows 342"),
    ("crank_angle_deg,pedal_angle_deg\n0,1\n10,2\n", "need at least 13"),
    ("crank_angle_deg,pedal_angle_deg\n" + _rows() + "abc,1\n", "is not two numbers"),
    ("crank_angle_deg,pedal_angle_deg\n" + _rows() + "360,1\n", "one revolution"),
    ("", "empty reference"),
])
def test_reference_csv_errors_are_one_line(tmp_path, text, message):
    f = _csv(tmp_path, text)
    with pytest.raises(InputError) as e:
        pedaling.read_reference(f)
    assert message in str(e.value) and str(f) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(InputError):
        pedaling.build(**REDUCED, reference_csv=f)


def test_missing_reference_file(tmp_path):
    with pytest.raises(InputError, match="cannot read the reference pedal-angle CSV"):
        pedaling.read_reference(tmp_path / "nope.csv")


def test_shipped_reference_is_what_the_tool_builds_and_the_fit_follows_it():
    """The default CSV is reproduced by tools/make_pedal_reference.py (ankle key points +13 deg at
    90, -37 deg at 285 deg; loop closure for hip and knee), and the Fourier fit of the problem
    follows it to 0.5 deg RMS."""
    sys.path.insert(0, str(ROOT / "tools"))
    import make_pedal_reference as mk

    th, beta = pedaling.read_reference()
    assert np.degrees(th[[0, -1]]).tolist() == [0.0, 355.0]
    np.testing.assert_allclose(mk.ankle_profile([90.0, 285.0]), [13.0, -37.0])
    from pinped.model import load_model
    from pinped.problems import model_path

    fine = np.arange(0.0, 360.0, 1.0)
    rebuilt = mk.pedal_profile(load_model(model_path("bicycle_rider.urdf")), fine)
    np.testing.assert_allclose(rebuilt[::5], np.degrees(beta), atol=1e-4)
    fit = fourier(pedaling.fit_reference(th, beta))
    resid = np.degrees(np.array([float(fit(t)) for t in th]) - beta)
    assert np.sqrt(np.mean(resid ** 2)) < 0.5


def test_pedal_angle_is_the_foot_rotation():
    """The tracked pedal angle hip + knee + ankle is the foot frame's absolute angle in the plane."""
    p = pedaling.build(**REDUCED)
    m = p.model
    q = ca.SX.sym("q", m.nq)
    kin = SymbolicKinematics(m, q)
    rng = np.random.default_rng(3)
    for side in ("r", "l"):
        R = kin.rotation(f"foot_{side}")
        f = ca.Function("f", [q], [ca.atan2(R[1, 0], R[0, 0])])
        for _ in range(5):
            qq = rng.uniform(-1, 1, m.nq)
            s = sum(qq[m.coordinate_index(f"{j}_{side}")] for j in ("hip", "knee", "ankle"))
            assert float(f(qq)) == pytest.approx(np.arctan2(np.sin(s), np.cos(s)), abs=1e-12)


def _small(load="constant"):
    return pedaling.build(nodes=3, cycles=1, load=load)


def test_constant_load_enters_the_crank_residual_only():
    p = _small()
    loaded, plain = Transcription(p), Transcription(dataclasses.replace(p, loads=[]))
    assert [ld.name for ld in p.loads] == ["crank_load"]
    x = np.random.default_rng(0).uniform(-1, 1, loaded.n)
    d = loaded.constraints(x) - plain.constraints(x)
    rows = np.arange(3) * loaded.nc + p.model.coordinate_index("crank")
    np.testing.assert_allclose(d[rows], 120 / (2 * np.pi), rtol=1e-14)  # residual += -tau_load
    assert np.all(np.delete(d, rows) == 0)
    np.testing.assert_array_equal(loaded.jacobian(x), plain.jacobian(x))


def test_nonlinear_load_derivatives_match_fd():
    """A load depending nonlinearly on q and v: Jacobian and Lagrangian Hessian of the loaded NLP
    against central differences."""
    p = _small(load="ergometer")
    p.add_load("ankle_r", lambda nd: -0.3 * nd.v("crank") ** 2 * ca.sin(nd.q("ankle_r")), name="test_load")
    nlp = Transcription(p)
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.5, 0.5, nlp.n)
    lam = rng.uniform(-1, 1, nlp.m)
    assert_matches_fd(nlp.jacobian_matrix(x).toarray(), nlp.constraints, x, what="loaded constraint Jacobian")
    L = sp.coo_matrix((nlp.hessian(x, lam, 1.0), (nlp.hess_rows, nlp.hess_cols)), shape=(nlp.n, nlp.n)).toarray()
    H = L + np.tril(L, -1).T
    grad = lambda z: nlp.gradient(z) + nlp.jacobian_matrix(z).T @ lam  # noqa: E731
    assert_matches_fd(H, grad, x, what="loaded Lagrangian Hessian")


def test_kinematic_guess_is_consistent():
    """Closures hold at every node, the feet follow the reference pedal angles, and the static
    optimization balances the multibody equations with activations in [0.01, 1]; the pedal angles
    follow the reference up to the Fourier fit of the ankle trajectories (0.1 deg)."""
    p = pedaling.build(**REDUCED)
    nlp = Transcription(p)
    x0 = kinematic_pedaling_guess(p)
    C = nlp.constraints(x0)[: nlp.m_nodes].reshape(p.nodes, nlp.nc)
    n = p.model.nq
    assert np.abs(C[:, n:n + 3 * p.model.n_closure]).max() < 1e-10
    assert np.abs(C[:, :n]).max() < 1e-3  # N m
    W = x0.reshape(p.nodes, -1)
    lay = p.layout
    assert W[:, lay.a].min() >= 0.01 - 1e-9 and W[:, lay.a].max() <= 1 + 1e-9
    ref = fourier(p.setup.reference)
    ix = p.model.coordinate_index
    th = W[:, lay.q][:, ix("crank")]
    beta_r = sum(W[:, lay.q][:, ix(f"{j}_r")] for j in ("hip", "knee", "ankle"))
    np.testing.assert_allclose(beta_r, [float(ref(t)) for t in th], atol=2e-3)  # ankle Fourier fit, rad
    np.testing.assert_allclose(th, p.setup.omega * p.times, rtol=1e-14)


def test_refined_warm_start_solves_the_node_rows_at_the_new_nodes():
    """A guess interpolated to a finer grid has its accelerations, closure forces and activation
    rates solved from the node rows (multibody, acceleration closure, activation dynamics) at every
    node; q, v, a and the excitations stay as interpolated."""
    from pinped.transcription.refine import consistent_node_rates, refine_primal

    coarse = pedaling.build(**REDUCED)
    x0 = kinematic_pedaling_guess(coarse)
    fine = pedaling.build(cycles=1, dt=0.02)
    nlp = Transcription(fine)
    lay = fine.layout
    x = refine_primal(x0.reshape(coarse.nodes, lay.size), fine.duration, lay, fine.nodes).ravel()
    n, nl = fine.model.nq, fine.model.n_closure
    rows = np.r_[0:n, n + 2 * nl:nlp.nc]
    before = np.abs(nlp.constraints(x)[: nlp.m_nodes].reshape(fine.nodes, nlp.nc)[:, rows])
    assert before[1::2].max() > 1.0  # the new nodes: interpolated rates do not balance
    y = consistent_node_rates(nlp, x)
    after = np.abs(nlp.constraints(y)[: nlp.m_nodes].reshape(fine.nodes, nlp.nc)[:, rows])
    assert after.max() < 1e-8 * max(1.0, before.max())
    W, V = x.reshape(fine.nodes, -1), y.reshape(fine.nodes, -1)
    for kept in (lay.q, lay.v, lay.a, lay.u):
        np.testing.assert_array_equal(V[:, kept], W[:, kept])


def test_reduced_solve_meets_the_targets():
    """One cycle at dt = 0.04 s: converged, constraints to 1e-8, cadence and work on target, a
    quadratic finish, and no odd-even oscillation of the excitations."""
    p, sol = reduced()
    assert sol.converged, sol.status
    assert sol.max_constraint_violation <= 1e-8
    e = sol.extra
    assert e["cadence_rpm"] == pytest.approx(60.0, abs=0.5)
    assert e["work_last_cycle_J"] == pytest.approx(120.0, abs=1.0)
    assert e["work_per_revolution_J"] == pytest.approx(120.0, rel=1e-12)  # constant torque x 2 pi
    ic = sol.coordinate_names.index("crank")
    assert e["steady_state_gap"]["v_rad_s"] == pytest.approx(
        max(abs(sol.v[-1, i] - sol.v[0, i]) for i in p.model.independent))
    assert e["steady_state_gap"]["q_rad"] >= abs(sol.q[-1, ic] - sol.q[0, ic] - 2 * np.pi)
    # a superlinear finish: each of the last three contraction ratios |E_k+1| / |E_k| at most half the
    # one before (the order measure of summary.json reads about 1.4 here: a quadratic rate with a
    # large constant, docs/pedaling.md)
    r = np.array(sol.residual_history[-4:])
    ratios = r[1:] / r[:-1]
    assert np.all(ratios[1:] <= 0.5 * ratios[:-1]) and r[-1] <= 1e-9, sol.residual_history[-6:]
    steps = [r["step"] for r in e["continuation"]]
    assert steps[:2] == ["kinematic guess", "linear"] and all(r["converged"] is not False for r in e["continuation"])
    assert 0 < e["pedal_angle_rms_deg"] < 20 and 0 <= e["symmetry_error"] < 0.2
    du = np.diff(sol.excitation, axis=0)
    big = np.abs(du[:-1]) > 1e-3
    flips = (np.sign(du[1:]) != np.sign(du[:-1])) & big & (np.abs(du[1:]) > 1e-3)
    assert flips.sum() <= 0.5 * big.sum()


def test_work_follows_from_the_load_and_the_crank_angle():
    p, sol = reduced()
    k = pedaling.last_cycle(p)
    ic = sol.coordinate_names.index("crank")
    turned = sol.q[k[-1], ic] - sol.q[k[0], ic]
    e = sol.extra
    assert e["work_last_cycle_J"] == pytest.approx(120 / (2 * np.pi) * turned, rel=1e-12)
    assert e["revolutions_last_cycle"] == pytest.approx(turned / (2 * np.pi), rel=1e-12)
    assert e["mean_power_W"] == pytest.approx(e["work_last_cycle_J"] / p.setup.cycle, rel=1e-12)


def test_symmetric_solve_has_the_left_leg_half_a_cycle_behind():
    """symmetric=True on one periodic cycle of 24 intervals: converged with Newton; every left
    excitation is the right one 12 nodes (half a cycle) away and within [0, 1] without bounds of its
    own; the left activations follow the shifted right ones (they differ only through the node at
    the wrap, where the left leg takes u_r(0) and the right one ends with u_r(T)): RMS difference
    under 3 % of the RMS activation (the free problem on this grid: 9.9 %, docs/pedaling.md)."""
    from pinped import pipeline

    p = pedaling.build(periodic=True, cycles=1, nodes=25, symmetric=True)
    sol = pipeline.run("pedaling", problem=p, newton=NewtonOptions(verbose=False))
    assert sol.converged, sol.status
    mus = list(sol.muscle_names)
    k = np.arange(p.nodes)
    shifted = np.where(k >= 12, k - 12, k + 12)
    u, a = np.asarray(sol.excitation), np.asarray(sol.activation)
    da = []
    for m in (m for m in mus if m.endswith("_r")):
        r, l = mus.index(m), mus.index(m[:-2] + "_l")
        np.testing.assert_allclose(u[:, l], u[shifted, r], atol=1e-9, err_msg=m)
        assert u[:, l].min() >= -1e-9 and u[:, l].max() <= 1 + 1e-9
        da.append(a[:, l] - a[shifted, r])
    rel = np.sqrt(np.mean(np.square(da))) / np.sqrt(np.mean(a ** 2))
    assert rel < 0.03
    assert sol.extra["asymmetry_relative"] < 0.03


def test_joint_work_adds_up_to_the_load_work_and_the_energy_change():
    """The muscles' work at the six leg joints equals the work the load absorbed plus the change
    of kinetic and potential energy over the cycle, up to the trapezoidal quadrature of the node
    powers (2 % at dt = 0.04 s); the shares add up to one."""
    import pinocchio as pin

    p, sol = reduced()
    e = sol.extra
    jw = e["joint_work"]
    pm, d = p.model.pin, p.model.pin.createData()

    def energy(k):
        return (pin.computeKineticEnergy(pm, d, sol.q[k], sol.v[k])
                + pin.computePotentialEnergy(pm, d, sol.q[k]))

    dE = (energy(-1) - energy(0)) / e["revolutions_last_cycle"]
    assert e["muscle_work_per_revolution_J"] == pytest.approx(e["work_per_revolution_J"] + dE, abs=2.4)
    assert sum(jw[j]["share_net"] for j in ("hip", "knee", "ankle")) == pytest.approx(1.0)
    for j in ("hip", "knee", "ankle"):
        assert jw[j]["net_J"] == pytest.approx(jw[j]["positive_J"] + jw[j]["negative_J"])
        assert jw[j]["positive_J"] == pytest.approx(jw[j]["positive_extensor_J"] + jw[j]["positive_flexor_J"])
    assert e["asymmetry_relative"] == pytest.approx(
        e["symmetry_error"] / np.sqrt(np.mean(sol.activation ** 2)))


def test_local_check_measures_the_collocation_error(tmp_path):
    """pinped verify's local check: every interval re-integrated from its start node; the errors
    are the trapezoid's local errors (small against the motion); moving one node's ankle by 0.05 rad
    raises the local error of the interval ending there to about 0.05 rad and fails the check."""
    from pinped.verify import local_errors

    p, sol = reduced()
    rep = local_errors(p, sol)
    assert rep["intervals"] == p.nodes - 1 and len(rep["error_by_interval_rad"]) == p.nodes - 1
    assert 0 < rep["q_median_rad"] <= rep["q_max_rad"] < 0.05
    assert rep["passed"] == (rep["q_max_rad"] <= rep["tol_q_rad"] and rep["activation_max"] <= rep["tol_activation"])
    bad = dataclasses.replace(sol, q=sol.q.copy())
    ia = sol.coordinate_names.index("ankle_r")
    bad.q[10, ia] += 0.05
    rep2 = local_errors(p, bad, tol_q=1e-3)
    assert rep2["error_by_interval_rad"][9] > 0.04 > 2 * rep["error_by_interval_rad"][9] and not rep2["passed"]


def test_verify_on_a_solved_reduced_problem(tmp_path):
    """pinped verify: the simulated equations give the collocated rates at every node, the
    simulation starts on the collocated state and stays near it over the first step, and its figure
    lands in summary.json. (Over the whole cycle at dt = 0.04 s the open-loop simulation drifts far:
    docs/pedaling.md, "Forward simulation".)"""
    from click.testing import CliRunner

    from pinped.cli import _register, main
    from pinped.verify import forward_simulation

    p, sol = reduced()
    rep = forward_simulation(p, sol)
    sim = rep["simulated"]
    assert rep["node_rate_residual"] < 1e-8  # same equations as the collocation at every node
    np.testing.assert_allclose(sim["q"][0], sol.q[0], atol=1e-12)
    assert rep["error_by_node_rad"][1] < 0.05  # after one 0.04 s step
    assert rep["forward_simulation_error"] == pytest.approx(np.abs(sim["q"] - sol.q).max())
    sol.save(tmp_path)
    _register()
    res = CliRunner().invoke(main, ["verify", str(tmp_path), "--quiet"])
    assert res.exit_code in (0, 1), res.output
    last = res.output.strip().splitlines()[-1]
    assert re.fullmatch(r"local check: (PASS|FAIL); total wall time \d+\.\d s", last), last
    assert (res.exit_code == 0) == last.startswith("local check: PASS")
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["forward_simulation_error"] == pytest.approx(rep["forward_simulation_error"], rel=1e-6)
    assert s["local_check"]["passed"] == last.startswith("local check: PASS")
    assert "sensitivity" in s["forward_simulation"]["meaning"]
    assert s["cadence_rpm"] == pytest.approx(sol.extra["cadence_rpm"])


def test_tiled_cycle_is_continuous_and_advances_the_crank():
    """The multi-cycle warm start repeats a periodic cycle: node values of cycle 2 are those of
    cycle 1, the crank angle one revolution further, and a periodic cycle stays periodic."""
    import types

    from pinped.problems.pedaling_continuation import grids, tile_cycles

    P = pedaling.build(nodes=9, cycles=2)
    lay = P.layout
    W = np.random.default_rng(2).uniform(-1, 1, (5, lay.size))
    W[:, lay.index("q:crank")] = np.linspace(0, 2 * np.pi, 5)
    X = tile_cycles(types.SimpleNamespace(x=W.ravel(), nodes=5), P).reshape(9, lay.size)
    np.testing.assert_allclose(X[:, lay.index("q:crank")], np.linspace(0, 4 * np.pi, 9), atol=1e-15)
    other = [j for j in range(lay.size) if j != lay.index("q:crank")]
    np.testing.assert_array_equal(X[5:, other], W[1:, other])
    assert grids(201, 2.0) == [51, 101, 201] and grids(101, 1.0) == [26, 51, 101] and grids(26, 1.0) == [26]


def test_tiled_cycle_is_made_feasible_at_the_junction():
    """A periodic cycle's solution repeated over two cycles violates the activation defects where the
    copies meet (its excitations, hence its activation rates, are not periodic); restore_feasibility
    meets every row that touches the nodes around the junction and moves no other variable."""
    import types

    from pinped.problems.pedaling_continuation import tile_cycles
    from pinped.transcription.refine import restore_feasibility

    from pinped import pipeline

    sol = pipeline.run("pedaling", problem=pedaling.build(periodic=True, cycles=1, dt=0.04))
    assert sol.converged, sol.status
    two = pedaling.build(cycles=2, dt=0.04)
    nlp = Transcription(two)
    x = tile_cycles(types.SimpleNamespace(x=sol.x, nodes=sol.nodes), two)
    junction = sol.nodes - 1
    nodes = np.arange(junction - 3, junction + 4)
    cols = (nodes[:, None] * nlp.nw + np.arange(nlp.nw)).ravel()
    rows = np.unique(nlp.jacobian_matrix(x).tocsc()[:, cols].tocoo().row)
    before = np.abs(nlp.constraints(x)[rows]).max()
    assert before > 1e-3
    y = restore_feasibility(nlp, x, nodes)
    assert np.abs(nlp.constraints(y)[rows]).max() < 1e-9
    outside = np.setdiff1d(np.arange(nlp.n), cols)
    np.testing.assert_array_equal(y[outside], x[outside])


def test_the_continuation_is_newton_only_and_never_imports_ipopt():
    """Every step of the default continuation is a Newton solve, and IPOPT is not even imported."""
    import subprocess

    code = ("import sys, json\n"
            "from pinped.problems import pedaling\n"
            "from pinped.problems.pedaling_continuation import continuation\n"
            "p = pedaling.build(cycles=1, dt=0.04)\n"
            "continuation(p)\n"
            "print(json.dumps([[r['solver'], r['converged']] for r in p.setup.continuation]))\n"
            "print('cyipopt' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    steps, imported = r.stdout.strip().splitlines()
    assert json.loads(steps) == [[None, None], ["newton", True]] and imported == "False"
