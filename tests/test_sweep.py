"""Parameter sweeps (pinped.sweep): spec validation, the continuation plan, serial and Dask runs,
failed points, resume, warm-start savings, the figure and the CLI.

Determinism: which Solution a point starts from is fixed by the plan (its parent in the
continuation tree, or the parent's nearest converged ancestor), not by which worker finishes first,
and each solve is single-threaded arithmetic (CasADi, SuperLU, numpy; the Dask workers run one
thread with OMP/MKL/OpenBLAS threads at 1). A Dask run therefore repeats the serial run's
floating-point operations: objectives agree to the last bit (asserted to 1e-12 relative) and
iteration counts are equal.
"""
import csv
import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from pinped.errors import InputError
from pinped.sweep import load_spec, run_sweep
from pinped.sweep.plot import plot_sweep
from pinped.sweep.run import plan

ROOT = Path(__file__).resolve().parent.parent


#: the Newton solver's saddle check (a dense SVD at convergence) is ten times the rest of these small
#: solves and changes none of their iteration counts: the sweep tests leave it out
FAST = "check_inertia = false\n"


def write_spec(tmp_path, body, name="spec.toml", fast=True):
    if fast:
        body = body.replace("[solver]\n", "[solver]\n" + FAST) if "[solver]\n" in body else body + "[solver]\n" + FAST
    f = tmp_path / name
    f.write_text('problem = "simple-pedaling"\n' + body)
    return f


GRID_2X2 = """
[options]
nodes = 21
[grid]
cadence_rpm = [60.0, 64.0]
torque_bound = [14.0, 15.0]
[solver]
max_iter = 30
"""

CADENCE_5 = """
[options]
nodes = 21
[grid]
cadence_rpm = {start = 30, stop = 38, num = 5}
[solver]
max_iter = 40
"""


def read_rows(path):
    with open(path, newline="") as f:
        return {r["point"]: r for r in csv.DictReader(f)}


@pytest.fixture(scope="module")
def client():
    from pinped.sweep.run import dask_client

    with dask_client(workers=2) as c:
        yield c


# --- spec --------------------------------------------------------------------------------------

@pytest.mark.parametrize("body, key", [
    ("[grid]\ncadence = [50.0]\n", "grid.cadence"),
    ("[grid]\ncadence_rpm = []\n", "grid.cadence_rpm"),
    ("[grid]\ncadence_rpm = {start = 1, stop = 2}\n", "grid.cadence_rpm"),
    ("[options]\nnodes = 21\n[grid]\nnodes = [21, 31]\n", "grid.nodes"),
    ("[grid]\ncadence_rpm = [50.0]\n[solver]\nmax_itr = 3\n", "solver.max_itr"),
    ("[grid]\ncadence_rpm = [50.0]\n[solver]\nmax_iter = 2.5\n", "solver.max_iter"),
    ("[grid]\ncadence_rpm = [50.0]\n[solver]\ncheck_inertia = 1\n", "solver.check_inertia"),
    ("[grid]\ncadence_rpm = [50.0]\n[solver]\ntol = true\n", "solver.tol"),
    ("[grid]\ncadence_rpm = [50.0]\n[plot]\nx = \"torque_bound\"\n", "plot.x"),
    ("[grid]\ncadence_rpm = [50.0]\nextra = 1\n", "grid.extra"),
    ("[grid]\ncadence_rpm = [50.0]\n[continuation]\nwarm_max_iter = 0\n", "continuation.warm_max_iter"),
    ("nodes = 21\n", "nodes"),
    ("[options]\nnodes = 21\n", "no points"),
    ("[grid]\ncadence_rpm = [50.0, 50.0]\n", "the same"),
])
def test_spec_errors_name_file_and_key(tmp_path, body, key):
    f = write_spec(tmp_path, body, fast=False)
    with pytest.raises(InputError) as e:
        load_spec(f)
    msg = str(e.value)
    assert str(f) in msg and key in msg and "\n" not in msg


def test_spec_unknown_problem_and_bad_toml(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('problem = "no-such"\n[grid]\nx = [1]\n')
    with pytest.raises(InputError, match=r"s\.toml: key 'problem': unknown problem 'no-such'"):
        load_spec(f)
    f.write_text("problem = \n")
    with pytest.raises(InputError, match=r"s\.toml: not valid TOML"):
        load_spec(f)


def test_spec_grid_points_and_types(tmp_path):
    f = write_spec(tmp_path, """
[options]
nodes = 21
[grid]
cadence_rpm = {start = 50, stop = 70, num = 3}
torque_bound = [12.0, 15.0]
[[points]]
cadence_rpm = 90.0
""")
    s = load_spec(f)
    assert s.parameters == ("cadence_rpm", "torque_bound")
    assert len(s.points) == 7 and s.points[-1] == {"cadence_rpm": 90.0, "torque_bound": 15.0}  # default
    assert [p["cadence_rpm"] for p in s.points[:6:2]] == [50, 60, 70]
    assert all(type(p["cadence_rpm"]) is int for p in s.points[:6])  # whole-number range: integers
    assert s.build_options(0) == {"nodes": 21, "cadence_rpm": 50, "torque_bound": 12.0}
    assert s.point_id(1) == "cadence_rpm-50__torque_bound-15.0"
    assert s.plot == {"x": "cadence_rpm", "y": "objective", "hue": "torque_bound"}


def test_example_spec_is_valid():
    s = load_spec(ROOT / "examples" / "sweep_simple_pedaling.toml")
    assert s.problem == "simple-pedaling" and len(s.points) == 6
    assert set(s.parameters) == {"cadence_rpm", "torque_bound"}


# --- continuation plan ---------------------------------------------------------------------------

def test_plan_chains_neighbours_from_the_middle(tmp_path):
    s = load_spec(write_spec(tmp_path, "[grid]\ncadence_rpm = [40.0, 50.0, 60.0, 70.0, 80.0]\n"))
    order, parent = plan(s)
    assert order[0] == 2 and parent[2] == -1
    assert parent == [1, 2, -1, 2, 3]  # each point from its adjacent cadence, never a long jump
    assert plan(s, warm_start=False) == ([0, 1, 2, 3, 4], [-1] * 5)


def test_plan_with_more_roots_grows_shorter_trees(tmp_path):
    s = load_spec(write_spec(tmp_path, "[grid]\ncadence_rpm = {start = 40, stop = 80, num = 41}\n"
                                       "[continuation]\nroots = 4\n"))
    order, parent = plan(s)
    roots = [j for j, p in enumerate(parent) if p < 0]
    assert len(roots) == 4 and 20 in roots and {0, 40} <= set(roots)  # centre, then the far ends
    assert all(abs(j - p) == 1 for j, p in enumerate(parent) if p >= 0)
    depth = {}
    for j in order:
        depth[j] = 0 if parent[j] < 0 else depth[parent[j]] + 1
    assert max(depth.values()) == 10  # roots 0, 10, 20, 40 (farthest-point); one root: depth 20


def test_plan_on_a_grid_steps_one_parameter_at_a_time(tmp_path):
    s = load_spec(write_spec(tmp_path, "[grid]\ncadence_rpm = [50.0, 60.0, 70.0, 80.0]\n"
                                       "torque_bound = [10.0, 12.0, 14.0]\n"))
    order, parent = plan(s)
    pos = {j: k for k, j in enumerate(order)}
    assert sum(p < 0 for p in parent) == 1
    for j, p in enumerate(parent):
        if p < 0:
            continue
        assert pos[p] < pos[j]  # parents are solved first
        a, b = s.points[j], s.points[p]
        steps = [abs(a["cadence_rpm"] - b["cadence_rpm"]) / 10, abs(a["torque_bound"] - b["torque_bound"]) / 2]
        assert sorted(steps) == [0.0, 1.0]  # one grid step along one parameter
    depth = {}
    for j in order:
        depth[j] = 0 if parent[j] < 0 else depth[parent[j]] + 1
    assert max(depth.values()) <= 3  # the grid's radius in steps, not a chain through 12 points


# --- running -------------------------------------------------------------------------------------

def test_dask_run_equals_serial_run(tmp_path, client):
    s = load_spec(write_spec(tmp_path, GRID_2X2))
    serial = run_sweep(s, tmp_path / "serial", workers=0, progress=False)
    dask = run_sweep(s, tmp_path / "dask", client=client, progress=False)
    assert len(serial.rows) == len(dask.rows) == 4 and not serial.failed
    for a, b in zip(serial.rows, dask.rows):
        assert a["point"] == b["point"] and a["start"] == b["start"]
        assert a["iterations"] == b["iterations"] and a["converged"] == b["converged"]
        assert b["objective"] == pytest.approx(a["objective"], rel=1e-12, abs=0)
    assert sum(r["start"] == "cold" for r in serial.rows) == 1
    for name in ("serial", "dask"):
        rows = read_rows(tmp_path / name / "sweep.csv")
        assert len(rows) == 4
        for p, r in rows.items():
            summ = json.loads((tmp_path / name / "points" / p / "summary.json").read_text())
            assert (tmp_path / name / "points" / p / "solution.npz").exists()
            assert summ["converged"] is True and float(r["objective"]) == summ["objective"]
            assert summ["sweep"]["build_options"]["cadence_rpm"] == float(r["cadence_rpm"])


def test_failed_point_is_recorded_and_the_others_complete(tmp_path, client):
    s = load_spec(write_spec(tmp_path, """
[options]
nodes = 21
[[points]]
cadence_rpm = 60.0
[[points]]
cadence_rpm = 62.0
[[points]]
cadence_rpm = 61.0
nodes = 23
"""))
    # load_spec refuses nodes = 2 before solving (test_spec_values_are_checked_before_solving);
    # a point that fails at solve time is the same to the runner
    s = replace(s, points=s.points[:2] + ({"cadence_rpm": 61.0, "nodes": 2},))
    res = run_sweep(s, tmp_path / "out", client=client, progress=False)
    rows = {r["point"]: r for r in res.rows}
    bad = rows["cadence_rpm-61.0__nodes-2"]
    assert bad["status"] == "error" and bad["message"].startswith("ProblemError: nodes = 2")
    assert res.failed == ["cadence_rpm-61.0__nodes-2"]
    assert all(r["converged"] for p, r in rows.items() if p != bad["point"])
    assert not (tmp_path / "out" / "points" / bad["point"]).exists()
    assert read_rows(tmp_path / "out" / "sweep.csv")[bad["point"]]["status"] == "error"
    again = run_sweep(s, tmp_path / "out", client=client, progress=False)  # only the error is retried
    assert again.solved == [bad["point"]] and len(again.skipped) == 2


def test_unconverged_point_is_saved_and_its_children_start_cold(tmp_path):
    s = load_spec(write_spec(tmp_path, "[options]\nnodes = 21\n[grid]\ncadence_rpm = [30.0, 60.0, 90.0]\n"
                                       "[solver]\nmax_iter = 1\n"))
    res = run_sweep(s, tmp_path / "out", workers=0, progress=False)
    assert len(res.failed) == 3 and all(r["status"] == "not converged" for r in res.rows)
    assert [r["start"] for r in res.rows] == ["cold"] * 3  # no converged ancestor to start from
    summ = json.loads((tmp_path / "out" / "points" / "cadence_rpm-30.0" / "summary.json").read_text())
    assert summ["converged"] is False and summ["iterations"] == 1
    assert run_sweep(s, tmp_path / "out", workers=0, progress=False).solved == []  # recorded = done


def test_interrupted_sweep_resumes_without_redoing_points(tmp_path):
    s = load_spec(write_spec(tmp_path, "[options]\nnodes = 21\n[grid]\ncadence_rpm = [56.0, 58.0, 60.0, 62.0]\n"
                                       "[solver]\nmax_iter = 40\n"))
    out = tmp_path / "out"
    first = run_sweep(s, out, workers=0, limit=2, progress=False)
    assert len(first.solved) == 2 and first.pending == 2 and len(read_rows(out / "sweep.csv")) == 2
    stamp = {p: (out / "points" / p / "summary.json").stat().st_mtime_ns for p in first.solved}
    second = run_sweep(s, out, workers=0, progress=False)
    assert sorted(second.skipped) == sorted(first.solved)
    assert sorted(second.solved + first.solved) == sorted(s.point_id(i) for i in range(4))
    assert all((out / "points" / p / "summary.json").stat().st_mtime_ns == t for p, t in stamp.items())
    before = read_rows(out / "sweep.csv")
    assert len(before) == 4 and all(r["converged"] == "True" for r in before.values())
    leaf = second.solved[-1]
    shutil.rmtree(out / "points" / leaf)
    third = run_sweep(s, out, workers=0, progress=False)
    assert third.solved == [leaf]
    after = read_rows(out / "sweep.csv")[leaf]
    assert after["start"] == before[leaf]["start"] and after["iterations"] == before[leaf]["iterations"]
    assert float(after["objective"]) == float(before[leaf]["objective"])  # seed reloaded bit for bit
    changed = load_spec(write_spec(tmp_path, "[options]\nnodes = 21\n[grid]\ncadence_rpm = [56.0, 58.0, 60.0, 62.0]\n"
                                             "[solver]\nmax_iter = 41\n", "changed.toml"))
    with pytest.raises(InputError, match=r"solved with solver_options = .* use another --out"):
        run_sweep(changed, out, workers=0, progress=False)


def test_warm_starts_follow_the_plan_and_reach_the_cold_optimum(tmp_path):
    """Each point starts from its neighbour's solution as planned and reaches the optimum a cold start
    reaches. (Simplified pedaling converges from its cold guess in 3 Newton iterations at 21 nodes,
    so warm starts do not save iterations here.)"""
    s = load_spec(write_spec(tmp_path, CADENCE_5))
    warm = run_sweep(s, tmp_path / "warm", workers=0, progress=False)
    cold = run_sweep(s, tmp_path / "cold", workers=0, warm_start=False, progress=False)
    assert not warm.failed and not cold.failed
    assert warm.iterations <= 2 * cold.iterations, (warm.iterations, cold.iterations)
    starts = {r["cadence_rpm"]: r["start"] for r in warm.rows}
    assert starts == {30: "warm:cadence_rpm-32", 32: "warm:cadence_rpm-34", 34: "cold",
                      36: "warm:cadence_rpm-34", 38: "warm:cadence_rpm-36"}
    for w, c in zip(warm.rows, cold.rows):
        if c["converged"]:  # the same optimum, reached from another start
            assert w["objective"] == pytest.approx(c["objective"], rel=1e-8)


# --- figure and CLI ------------------------------------------------------------------------------

def test_cli_sweep_and_sweep_plot(tmp_path):
    import pinped.commands.sweep  # noqa: F401 -- registers the commands
    from pinped.cli import app

    f = write_spec(tmp_path, "[options]\nnodes = 21\n[grid]\ncadence_rpm = [60.0, 62.0]\ntorque_bound = [15.0]\n")
    out = tmp_path / "out"
    r = CliRunner().invoke(app(), ["sweep", str(f), "--out", str(out), "--workers", "0", "--quiet"])
    assert r.exit_code == 0, r.output
    assert "2 of 2 points finished (2 solved now in " in r.output
    assert "per minute), 0 from an earlier run), 2 converged, 0 failed" in r.output
    assert (out / "sweep.png").stat().st_size > 1000 and (out / "spec.toml").read_text() == f.read_text()
    r = CliRunner().invoke(app(), ["sweep", str(f), "--out", str(out), "--workers", "0"])
    assert r.exit_code == 0 and "(0 solved now, 2 from an earlier run)" in r.output
    assert "cadence_rpm-62.0__torque_bound-15.0" in r.output  # the table
    fig = tmp_path / "fig.svg"
    r = CliRunner().invoke(app(), ["sweep-plot", str(out / "sweep.csv"), "--x", "cadence_rpm", "--y",
                                  "iterations", "--hue", "torque_bound", "--out", str(fig)])
    assert r.exit_code == 0, r.output
    assert fig.read_text().lstrip().startswith("<?xml")


def test_plot_sweep_lines_and_errors(tmp_path):
    f = tmp_path / "sweep.csv"
    f.write_text("point,cadence_rpm,torque_bound,converged,objective\n"
                 "a,50,12,True,1.0\nb,60,12,True,2.0\nc,50,15,True,0.5\nd,60,15,False,0.7\n")
    fig = plot_sweep(f, "cadence_rpm", "objective", hue="torque_bound")
    lines = fig.axes[0].get_lines()
    joined = [ln for ln in lines if ln.get_linestyle() == "-"]
    assert [ln.get_label() for ln in joined] == ["torque_bound = 12", "torque_bound = 15"]
    np.testing.assert_array_equal(joined[0].get_ydata(), [1.0, 2.0])
    np.testing.assert_array_equal(joined[1].get_ydata(), [0.5])  # the unconverged point is not joined
    assert any(ln.get_label() == "not converged" for ln in lines)
    with pytest.raises(InputError, match=r"sweep\.csv: no column 'peak'"):
        plot_sweep(f, "cadence_rpm", "peak")
    with pytest.raises(InputError, match=r"column 'point' is not numeric"):
        plot_sweep(f, "point", "objective")


def test_pinped_plot_dispatches_a_sweep_csv(tmp_path):
    """`pinped plot DIR/sweep.csv --x ... --y ...` draws the sweep figure (issue 11 item 4)."""
    import csv as _csv
    import subprocess
    import sys

    path = tmp_path / "sweep.csv"
    with open(path, "w", newline="") as f:
        w = _csv.writer(f)
        w.writerow(["point", "cadence_rpm", "converged", "objective"])
        for i, c in enumerate((50, 60, 70)):
            w.writerow([f"p{i}", c, "True", 0.001 * c])
    r = subprocess.run([sys.executable, "-m", "pinped", "plot", str(path), "--x", "cadence_rpm",
                        "--out", str(tmp_path / "fig.png")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = subprocess.run([sys.executable, "-m", "pinped", "plot", str(path)], capture_output=True, text=True)
    assert r.returncode == 2 and "needs --x" in r.stderr and "Traceback" not in r.stderr


def test_bike_fit_example_spec_sweeps_a_model_parameter(tmp_path):
    """examples/sweep_bike_fit.toml on a tiny grid (2 seat heights, 21 nodes): each point solves on
    its own generated model (saved beside the result, named by the solution), the second starts from
    the first, and the muscles' joint work over the periodic cycle equals the work the crank load
    absorbed (the closure forces do no work; kinetic and potential energy return)."""
    from pinped.solution import Solution
    from pinped.sweep.plot import plot_sweep
    from pinped.viz.bike import Bike

    example = (ROOT / "examples" / "sweep_bike_fit.toml").read_text()
    full = load_spec(ROOT / "examples" / "sweep_bike_fit.toml")
    assert full.parameters == ("seat_height",) and len(full.points) == 5
    assert [p["seat_height"] for p in full.points] == pytest.approx([0.645, 0.6525, 0.66, 0.6675, 0.675])
    tiny = example.replace("nodes = 101", "nodes = 21").replace(
        "seat_height = {start = 0.645, stop = 0.675, num = 5}", "seat_height = [0.655, 0.665]")
    assert tiny.count("0.655") == 1
    (tmp_path / "tiny.toml").write_text(tiny)
    res = run_sweep(load_spec(tmp_path / "tiny.toml"), tmp_path / "out", workers=0, progress=False)
    assert not res.failed, [r["message"] for r in res.rows]
    a, b = res.rows
    assert a["start"] == "cold" and b["start"] == "warm:seat_height-0.655"
    for row, h in zip(res.rows, (0.655, 0.665)):
        sol = Solution.load(tmp_path / "out" / "points" / row["point"])
        assert Path(sol.model_path) == (tmp_path / "out" / "points" / row["point"] / "model.urdf").resolve()
        from pinped.model import load_model

        assert np.isclose(Bike.of(load_model(sol.model_path)).seat[1], h)
        shares = [row[f"joint_work_share_{g}"] for g in ("hip", "knee", "ankle")]
        assert np.isclose(sum(shares), 1.0)
        total = sum(row[f"joint_work_{g}_J"] for g in ("hip", "knee", "ankle"))
        assert np.isclose(total, sol.extra["work_last_cycle_J"], rtol=0.03), (total, sol.extra["work_last_cycle_J"])
        assert 0 < row["peak_activation_VAS_r"] <= 1.0 and row["goal_excitation"] > 0
    fig = plot_sweep(tmp_path / "out" / "sweep.csv", "seat_height", full.plot["y"], out=tmp_path / "fit.png")
    assert len(fig.axes) == 3 and len(fig.axes[2].lines) == 9  # one line per right-leg muscle


def test_model_parameters_only_where_the_problem_has_a_generated_model(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('problem = "simple-pedaling"\n[grid]\nseat_height = [0.65, 0.66]\n')
    with pytest.raises(InputError, match=r"s.toml: key 'grid.seat_height': simple-pedaling has no build option"):
        load_spec(f)
    f.write_text('problem = "pedaling"\n[options]\nmodel = "my.urdf"\n[grid]\nseat_height = [0.65, 0.66]\n')
    with pytest.raises(InputError, match=r"key 'options.model': the model is not a sweep option"):
        load_spec(f)
    f.write_text('problem = "pedaling"\n[options]\ncrank_length = 0.175\n[grid]\nseat_height = [0.65, 0.66]\n')
    s = load_spec(f)
    assert s.build_options(1) == {"crank_length": 0.175, "seat_height": 0.66}
