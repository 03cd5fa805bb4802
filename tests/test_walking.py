"""The predictive walking problem (pinped.problems.walking): its conditions, the guess it builds
from nothing, and short solves (fixed and free final time) that converge to a periodic gait."""
import json

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from pinped import links
from pinped.problems import walking
from pinped.transcription import Transcription

GROUPS = ("PSOAS", "RF", "VAS", "GMAX", "HAMS", "BFsh", "GAS", "SOL", "TA")


@pytest.fixture(scope="module")
def problem():
    return walking.build(nodes=5)


def test_conditions_are_mocos(problem):
    rows = links.links(problem)
    assert len(rows) == 2 * 6 + 18  # sided coordinate values and speeds, activations
    lay = problem.layout
    pairs = {(lay.names[a[1]], lay.names[b[1]]) for (a, b), _ in rows}
    assert ("q:hip_r", "q:hip_l") in pairs and ("q:hip_l", "q:hip_r") in pairs and ("a:VAS_l", "a:VAS_r") in pairs
    assert all(a[0] == 4 and b[0] == 0 and a[2] == 1.0 and b[2] == -1.0 for (a, b), _ in rows)
    assert problem.periodic_offsets["q:pelvis_tx"] == pytest.approx(1.2 * 0.5)
    assert set(problem.periodic_offsets) == {"q:pelvis_tilt", "v:pelvis_tilt", "q:pelvis_ty", "v:pelvis_ty", "q:lumbar",
                                             "v:lumbar", "v:pelvis_tx", "u:lumbarAct", "q:pelvis_tx"}
    assert problem.bounds["q:knee_r"] == pytest.approx((np.radians(-50), 0.0))
    assert problem.bounds["q:pelvis_ty"] == (0.75, 1.25)
    (effort, weight), = problem.goals
    assert effort.exponent == 3 and weight == pytest.approx(10 / (1.2 * 0.5))
    assert [ld.name for ld in problem.loads if ld.name.startswith("contact_")]  # the floor acts


def test_guess_meets_the_linear_conditions(problem):
    """The guess built from nothing satisfies the symmetry links, the periodicity and the average
    speed exactly, and stands 3 mm into the floor at every node."""
    nlp = links.apply(Transcription(problem))
    x = walking.guess(problem)
    c = nlp.constraints(x)
    lin = c[nlp.m_nodes + nlp.n_defects:]
    assert np.max(np.abs(lin)) < 1e-12
    W = x.reshape(problem.nodes, -1)
    model = problem.model
    data = model.pin.createData()
    for k in range(problem.nodes):
        pin.framesForwardKinematics(model.pin, data, W[k, nlp.layout.q])
        deepest = max(c.radius - data.oMf[model.frame_id(c.link)].act(np.asarray(c.xyz))[1] for c in model.contacts)
        assert deepest == pytest.approx(0.003, abs=1e-12)


def _momentum_balance(problem, sol):
    """Time integrals (trapezoid) of the ground reactions minus weight (N s): zero for a periodic,
    symmetric half cycle (the body's momentum returns), and the total vertical impulse."""
    grf = walking.ground_reactions(problem, sol).sum(axis=1)  # (N, 2)
    weight = sum(problem.model.pin.inertias[i].mass for i in range(problem.model.pin.njoints)) * 9.81
    t = sol.time
    return np.trapezoid(grf[:, 0], t), np.trapezoid(grf[:, 1] - weight, t), weight * t[-1]


def test_refined_guess_keeps_its_accelerations_where_contact_would_blow_them_up(monkeypatch):
    """Refining a walking guess (6 -> 11 nodes): the accelerations the stiff contact rows demand at
    the interpolated states are far outside the guess's range (~1e3 against ~10 rad/s^2), so those
    nodes keep their interpolated values; the activation rates are still solved from their rows."""
    import pinped.transcription.refine as refine

    coarse, fine = walking.build(nodes=6), walking.build(nodes=11)
    lay, nlp = fine.layout, Transcription(fine)
    x = refine.refine_primal(walking.guess(coarse).reshape(6, -1), fine.duration, lay, 11).ravel()
    bound = refine.RATE_RANGE * np.abs(x.reshape(11, -1)[:, lay.qdd]).max()
    guarded = refine.consistent_node_rates(nlp, x).reshape(11, -1)
    monkeypatch.setattr(refine, "RATE_RANGE", np.inf)
    free = refine.consistent_node_rates(nlp, x).reshape(11, -1)
    assert np.abs(free[:, lay.qdd]).max() > 10 * bound  # what the guard is for
    assert np.abs(guarded[:, lay.qdd]).max() <= bound
    n = fine.model.nq
    act = np.abs(nlp.constraints(guarded.ravel())[: nlp.m_nodes].reshape(11, nlp.nc)[:, n:])
    assert act.max() < 1e-9


def test_pinped_solve_walking_converges(tmp_path):
    """`pinped solve walking` (11 nodes, IPOPT): converged, 1.2 m/s, the feet carry the body
    weight over the half cycle and give no net horizontal impulse, summary figures written."""
    from pinped.cli import _register, main

    _register()
    out = tmp_path / "walk"
    r = CliRunner().invoke(main, ["solve", "walking", "--solver", "ipopt", "--nodes", "11", "--max-iter", "3000",
                                  "--quiet", "--out", str(out)])
    assert r.exit_code == 0, r.output
    s = json.loads((out / "summary.json").read_text())
    assert s["converged"] and s["max_constraint_violation"] < 1e-8
    assert s["average_speed_m_s"] == pytest.approx(1.2, abs=1e-8) and s["step_length_m"] == pytest.approx(0.6, abs=1e-8)
    assert max(s["peak_vertical_grf_r_N"], s["peak_vertical_grf_l_N"]) > s["body_weight_N"]
    assert set(s["peak_activation"]) == {f"{g}_{side}" for g in GROUPS for side in "rl"}
    from pinped.solution import Solution

    sol = Solution.load(out)
    problem = walking.build(nodes=11)
    ix, iy, impulse = _momentum_balance(problem, sol)
    assert abs(iy) < 0.05 * impulse and abs(ix) < 0.05 * impulse, (ix, iy, impulse)
    r = CliRunner().invoke(main, ["plot", str(out)])  # ground reactions and activations over the gait cycle
    assert r.exit_code == 0, r.output
    assert (out / "gait.png").stat().st_size > 10_000 and "activations.png" not in r.output
    r = CliRunner().invoke(main, ["play", str(out), "--html", str(tmp_path / "walk.html")])  # the walk, animated
    assert r.exit_code == 0, r.output
    assert (tmp_path / "walk.html").stat().st_size > 100_000


def test_free_final_time_walk_converges(tmp_path):
    """`pinped solve walking --free-time` (7 nodes, IPOPT): final time free in [0.4, 0.6] s, the
    average speed as an endpoint row, the effort divided by the displacement."""
    from pinped.cli import _register, main
    from pinped.solution import Solution

    p = walking.build(nodes=7, free_time=True)
    assert "q:pelvis_tx" not in p.periodic_offsets and p.goals[0][1] == 10.0
    _register()
    out = tmp_path / "free"
    r = CliRunner().invoke(main, ["solve", "walking", "--free-time", "--solver", "ipopt", "--nodes", "7",
                                  "--max-iter", "3000", "--quiet", "--out", str(out)])
    assert r.exit_code == 0, r.output
    s = json.loads((out / "summary.json").read_text())
    T = s["final_time_s"]
    assert s["converged"] and 0.4 - 1e-8 <= T <= 0.6 + 1e-8
    assert s["average_speed_m_s"] == pytest.approx(1.2, abs=1e-8) and s["step_length_m"] == pytest.approx(1.2 * T)
    sol = Solution.load(out)
    assert sol.time[-1] == pytest.approx(T) and sol.max_constraint_violation < 1e-8


def test_free_time_refusals(tmp_path):
    import subprocess
    import sys

    for args, msg in ((["walking", "--free-time", "--nodes", "5"], "only IPOPT solves it"),
                      (["simple-pedaling", "--free-time"], "--free-time applies to the walking problem only")):
        r = subprocess.run([sys.executable, "-m", "pinped", "solve", *args, "--out", str(tmp_path / "x")],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 2 and msg in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not (tmp_path / "x").exists()
