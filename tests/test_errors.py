"""Bad input and failure (issue 8): one clear line per user error, explicit solver failures,
nothing lost on disk, deterministic iterates."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from pinped import goals
from pinped.api import solve
from pinped.errors import InputError, ModelError, PinpedError, ProblemError
from pinped.guess import CLOSURE_TOL, repair_closures
from pinped.io import atomic
from pinped.model import load_model
from pinped.problem import Problem
from pinped.problems.simple_pedaling import constant_speed_guess, simple_pedaling
from pinped.reference import from_csv
from pinped.solution import Solution
from pinped.solvers.newton import NewtonOptions

MODELS = Path(__file__).resolve().parent.parent / "models"
QUIET = NewtonOptions(verbose=False)


def _edit(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


def _pedal_text():
    return (MODELS / "simple_pedal.urdf").read_text()


def _rider_text():
    return (MODELS / "bicycle_rider.urdf").read_text()


def cli(capfd, *args):
    """Run the console entry point in-process (as the ``pinped`` script does); (code, out, err)
    with file-descriptor level capture, so C++ output (urdfdom) would show up too."""
    from pinped.cli import entry

    old = sys.argv
    sys.argv = ["pinped", *map(str, args)]
    code = 0
    try:
        entry()
    except SystemExit as e:
        code = e.code
    finally:
        sys.argv = old
    out, err = capfd.readouterr()
    return code, out, err


def assert_one_error_line(err, *needles):
    """stderr is exactly one ``pinped: error:`` line containing every needle; no traceback."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith("pinped: error: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def check_model(capfd, tmp_path, text, *needles):
    f = tmp_path / "edited.urdf"
    f.write_text(text)
    code, _, err = cli(capfd, "check", "model", f)
    assert code == 2
    return assert_one_error_line(err, str(f), *needles)


# ---- model files ------------------------------------------------------------------------------------
def test_malformed_xml_names_file_and_line_without_traceback(tmp_path):
    f = tmp_path / "broken.urdf"
    f.write_text(_edit(_pedal_text(), "</link>", "</lnk>"))
    r = subprocess.run([sys.executable, "-m", "pinped", "check", "model", str(f)], capture_output=True, text=True)
    assert r.returncode == 2
    line = assert_one_error_line(r.stderr, str(f), "malformed XML")
    assert re.search(r"line \d+, column \d+", line), line


@pytest.mark.parametrize("old,new,needles", [
    # urdfdom prints these on the C++ stderr; the missing inertia term used to be dropped silently
    ('<inertia ixx="0.1110554729"', '<inertia ', ["Pinocchio rejected the URDF", "ixx", "thigh_r"]),
    ('<child link="shank_r"/>', '<child link="shin_r"/>', ["Pinocchio rejected the URDF", "shin_r", "knee_r"]),
    ('<joint name="knee_r" type="revolute">', '<joint name="knee_r" type="screw">', ["Pinocchio rejected the URDF"]),
])
def test_urdf_rejected_by_pinocchio_is_one_line(capfd, tmp_path, old, new, needles):
    check_model(capfd, tmp_path, _edit(_pedal_text(), old, new), *needles)


@pytest.mark.parametrize("old,new,needles", [
    ('<mass value="7.67231915"/>', '<mass value="-7.67"/>', ["<link name='thigh_r'>", "mass", ">= 0 kg"]),
    ('ixx="0.0389" iyy="0.0039" izz="0.104275488" ixy="0"', 'ixx="0.0389" iyy="0.0039" izz="0.104275488" ixy="0.5"',
     ["<link name='shank_r'>", "not positive semi-definite"]),
    ('<limit lower="-2.0944" upper="0.174533"', '<limit lower="0.5" upper="0.174533"', ["joint 'knee_r'", "lower"]),
    ('<pinped:gravity xyz="0 -9.81 0"/>', '<pinped:gravity xyz="0 -1e308 0"/>', ["not finite at the reference pose"]),
])
def test_physically_impossible_numbers(capfd, tmp_path, old, new, needles):
    check_model(capfd, tmp_path, _edit(_pedal_text(), old, new), *needles)


def test_loop_closure_naming_a_missing_link(capfd, tmp_path):
    text = _edit(_pedal_text(), 'to_link="shank_r"', 'to_link="shank_x"')
    check_model(capfd, tmp_path, text, "<pinped:loop name='pedal_r'>", "to_link='shank_x' names no link")


def test_muscle_path_point_naming_a_missing_link(capfd, tmp_path):
    text = _edit(_rider_text(), '<pinped:point link="pelvis" xyz="-0.127188', '<pinped:point link="hips" xyz="-0.127188')
    check_model(capfd, tmp_path, text, "<pinped:muscle name='GMAX_r'>", "path element 1", "link='hips' names no link")


GMAX = '<pinped:muscle name="GMAX_r" f_max="1944"'


@pytest.mark.parametrize("new,needles", [
    ('<pinped:muscle name="GMAX_r"', ["GMAX_r", "missing attribute 'f_max'"]),
    ('<pinped:muscle name="GMAX_r" f_max="0"', ["GMAX_r", "f_max: expected a positive finite number, got '0'"]),
    ('<pinped:muscle name="GMAX_r" f_max="-1944"', ["GMAX_r", "f_max", "got '-1944'"]),
    ('<pinped:muscle name="GMAX_r" f_max="inf"', ["GMAX_r", "f_max", "got 'inf'"]),
    ('<pinped:muscle name="GMAX_r" f_max="nan"', ["GMAX_r", "f_max", "got 'nan'"]),
])
def test_muscle_parameters_missing_non_positive_or_non_finite(tmp_path, capfd, new, needles):
    check_model(capfd, tmp_path, _edit(_rider_text(), GMAX, new), *needles)


def test_muscle_with_fewer_than_two_path_points(tmp_path, capfd):
    text = _rider_text()
    start = text.index(GMAX)
    end = text.index("</pinped:muscle>", start)
    body = text[start:end]
    kept = body.split("\n")[0] + "\n" + next(ln for ln in body.split("\n") if "<pinped:point" in ln) + "\n"
    check_model(capfd, tmp_path, text[:start] + kept + text[end:], "GMAX_r", "at least 2 path points, has 1")


def test_degenerate_muscle_path_at_the_reference_pose():
    text = _edit(_rider_text(), '<pinped:point link="pelvis" xyz="-0.129795 -0.0588136 0.0801615"/>',
                 '<pinped:point link="pelvis" xyz="-0.127188 0.00840194 0.045553"/>')  # = GMAX_r point 1
    with pytest.raises(ModelError, match=r"muscle name='GMAX_r'>: path elements 1 and 2 coincide at the reference pose"):
        load_model(None, text=text)


def test_degenerate_muscle_path_part_way_round_the_crank():
    """A muscle from the ground to the right pedal spindle's position at bottom dead center has
    length 0 there (crank = pi), not at the reference pose (crank = 0, 0.34 m)."""
    muscle = ('<pinped:muscle name="M" f_max="100" l_opt="0.1" l_slack="0.1" pennation="0" v_max="10" '
              'tau_rise="0.015" tau_fall="0.06"><pinped:point link="ground" xyz="0 -0.17 0.1"/>'
              '<pinped:point link="crank" xyz="0 0.17 0.1"/></pinped:muscle>')
    text = _edit(_pedal_text(), "</robot>", muscle + "</robot>")
    with pytest.raises(ModelError, match=r"'M'>: path elements 1 and 2 coincide at crank = 3.142 rad"):
        load_model(None, text=text)
    ok = load_model(None, text=text.replace('xyz="0 -0.17 0.1"/>', 'xyz="0 -0.3 0.1"/>'))
    assert [m.name for m in ok.muscles] == ["M"]


# ---- reference CSV files ----------------------------------------------------------------------------
@pytest.mark.parametrize("rows,kwargs,needles", [
    ("time,knee\n0,1\n1,2\n2,3\n3,4\n", {"column": "hip"}, ["no column 'hip'", "columns: time, knee"]),
    ("time,knee\n0,1\n1,nan\n2,3\n3,4\n", {"column": "knee"}, ["'time' and 'knee'", "finite"]),
    ("time,knee\n0,1\n2,2\n1,3\n3,4\n", {"column": "knee"}, ["column 'time' must be strictly increasing"]),
    ("crank,knee\n0,1\n2,2\n2,3\n3,4\n", {"column": "knee", "of": "crank"}, ["column 'crank' must be strictly increasing"]),
])
def test_unusable_reference_csv(tmp_path, rows, kwargs, needles):
    f = tmp_path / "knee.csv"
    f.write_text(rows)
    with pytest.raises(InputError) as err:
        from_csv(f, **kwargs)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(f)), msg
    for n in needles:
        assert n in msg, msg


def _pedal_reference_rows():
    from pinped.problems.pedaling import REFERENCE_CSV

    lines = [ln for ln in REFERENCE_CSV.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    return lines[0], lines[1:]


@pytest.mark.parametrize("edit,needles", [
    (lambda h, rows: (h.replace("pedal_angle_deg", "foot_deg"), rows), ["missing column(s) pedal_angle_deg"]),
    (lambda h, rows: (h, rows[:3] + ["nan," + rows[3].split(",", 1)[1]] + rows[4:]), ["NaN or infinite", "row 4"]),
    (lambda h, rows: (h, rows[:5] + [rows[3]] + rows[6:]), ["crank_angle_deg must increase strictly", "row 6"]),
])
def test_unusable_pedal_angle_reference(tmp_path, edit, needles):
    from pinped.problems.pedaling import read_reference

    header, rows = edit(*_pedal_reference_rows())
    f = tmp_path / "pedal.csv"
    f.write_text("\n".join([header] + rows) + "\n")
    with pytest.raises(InputError) as err:
        read_reference(f)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(f)), msg
    for n in needles:
        assert n in msg, msg


# ---- problem definitions -----------------------------------------------------------------------------
@pytest.mark.parametrize("args,needles", [
    (["--nodes", "2"], ["nodes = 2", ">= 3"]),
    (["--nodes", "20", "--quadrature", "simpson"], ["Simpson", "odd node count", "nodes = 20"]),
])
def test_node_counts_the_quadrature_cannot_use(capfd, tmp_path, args, needles):
    code, _, err = cli(capfd, "solve", "simple-pedaling", "--out", tmp_path / "run", "--quiet", *args)
    assert code == 2
    assert_one_error_line(err, *needles)
    assert not (tmp_path / "run" / "summary.json").exists()


def test_bounds_with_lower_above_upper(di_model):
    p = Problem(di_model, 1.0, 11)
    with pytest.raises(ProblemError, match=r"bounds on 'q:slider': lower 1.0 > upper 0.0"):
        p.bound("q:slider", 1.0, 0.0)
    with pytest.raises(ProblemError, match=r"bounds on 'v:slider'.*NaN"):
        p.bound("v:slider", float("nan"), 1.0)
    assert p.bounds == {}


# ---- initial guesses and the loop closures -------------------------------------------------------------
def test_initial_guess_off_the_closures_is_repaired():
    p = simple_pedaling(nodes=41)
    good = constant_speed_guess(p)
    same, before = repair_closures(p, good)
    assert before < 1e-10 and np.array_equal(same, good)  # a consistent guess is left bitwise alone
    lay = p.layout
    W = good.reshape(p.nodes, lay.size).copy()
    W[:, lay.q.start + 1:lay.q.stop] += 0.05  # legs off the pedals
    W[:, lay.v.start + 1:lay.v.stop] -= 0.3
    W[:, lay.qdd.start + 1:lay.qdd.stop] += 2.0
    fixed, before = repair_closures(p, W.ravel())
    assert before > 0.01
    np.testing.assert_allclose(fixed, good, atol=1e-8)  # the same branch and rates as the good guess
    sol = solve(p, initial_guess=fixed, options=QUIET)
    assert sol.converged, sol.status


def test_initial_guess_that_cannot_be_repaired_says_where():
    """A crank longer than the legs can follow: the closures hold at top dead center (the
    reference pose) but not half a turn later."""
    text = _pedal_text().replace('link="crank" xyz="0 0.17 0.1"', 'link="crank" xyz="0 0.45 0.1"')
    model = load_model(None, text=text)
    p = simple_pedaling(nodes=21, model=model)
    lay = p.layout
    W = np.tile(np.r_[model.reference_pose, np.zeros(lay.size - model.nq)], (p.nodes, 1))
    W[:, lay.q.start] = np.linspace(0.0, 2 * np.pi, p.nodes)
    with pytest.raises(ProblemError, match=r"initial guess: the loop closures cannot be satisfied at node \d+ \(t = "):
        repair_closures(p, W.ravel())
    # moving the crank too reaches the nearest consistent guess: it then passes unchanged
    moved, _ = repair_closures(p, W.ravel(), move_independent=True)
    again, residual = repair_closures(p, moved)
    assert residual <= CLOSURE_TOL and np.array_equal(again, moved)
    crank = moved.reshape(p.nodes, lay.size)[:, lay.q.start]
    assert crank[0] == W[0, lay.q.start] and np.max(np.abs(crank - W[:, lay.q.start])) > 0.1
    W[4, lay.v.start] = np.nan
    with pytest.raises(ProblemError, match=r"initial guess: 1 values are not finite \(the first: 'v:crank' at node 4\)"):
        repair_closures(p, W.ravel())


# ---- solver failure is explicit ------------------------------------------------------------------------
def _double_integrator(di_model, nodes=11):
    p = Problem(di_model, 1.0, nodes)
    p.add_torque("slider")
    p.add_goal(goals.Effort())
    p.initial("q:slider", 0.0)
    p.initial("v:slider", 0.0)
    p.final("q:slider", 1.0)
    return p


def _singular(p):  # q(T) = 1 and q(T) = q(0) = 0: contradictory, dependent equality rows
    p.periodic(["q:slider"])


def _nan_goal(p):  # log(q) at q = 0: -inf at the first node
    p.add_goal(goals.Custom(lambda n: ca.log(n.q("slider")), name="log_q"))


def _kink(p):  # |q - 0.5|: Newton cannot settle on the kink
    p.add_goal(goals.Custom(lambda n: 100 * ca.fabs(n.q("slider") - 0.5), name="kink"))


@pytest.mark.parametrize("edit,options,status", [
    (_singular, {"globalization": "none"}, r"^singular Newton matrix at iteration 1 "),
    # globalized: shifts on both blocks make the system solvable; contradictory rows never converge
    (_singular, {"max_iter": 20}, r"^maximum iterations \(20\) reached with \|E\|_inf = "),
    (_nan_goal, {}, r"^non-finite values at iteration 0: the gradient with respect to q:slider@0$"),
    (_kink, {"globalization": "none"}, r"^line search failed at iteration \d+ "),
    (_kink, {"max_iter": 1}, r"^maximum iterations \(1\) reached with \|E\|_inf = "),
])
def test_solver_failure_is_explicit_and_saved(di_model, tmp_path, edit, options, status):
    p = _double_integrator(di_model)
    edit(p)
    sol = solve(p, options=NewtonOptions(verbose=False, **options))
    assert not sol.converged and re.search(status, sol.status), sol.status
    out = sol.save(tmp_path / "run")
    s = json.loads((out / "summary.json").read_text())
    assert s["converged"] is False and s["status"] == sol.status
    for sto in ("states.sto", "controls.sto"):
        assert "success=false" in (out / sto).read_text().split("endheader")[0]
    back = Solution.load(out)
    assert np.array_equal(back.x, sol.x) and np.all(np.isfinite(back.x))  # the last iterate, as it was
    assert back.residual_history == sol.residual_history


def test_constraint_rows_are_named():
    """Transcription.constraint_name: node rows (dynamics, closures, activations), then linear rows."""
    from pinped.problems.simple_pedaling import simple_pedaling
    from pinped.transcription import Transcription

    nlp = Transcription(simple_pedaling(nodes=5))
    n, nl = nlp.n_coord, nlp.model.n_closure
    assert nlp.constraint_name(0) == "dynamics crank at node 0 (t = 0 s)"
    assert nlp.constraint_name(nlp.nc + n).startswith("position closure 0 at node 1 (t = ")
    assert nlp.constraint_name(n + 2 * nl).startswith("acceleration closure 0 at node 0")
    assert nlp.constraint_name(nlp.m_nodes) == "linear row 0 (collocation defect)"
    assert nlp.constraint_name(nlp.m - 1).endswith("(initial, final or periodic condition)")


def test_cli_non_converged_solve_exits_1_with_its_files(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "pinped", "solve", "simple-pedaling", "--nodes", "21",
                        "--max-iter", "1", "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    assert "NOT converged (maximum iterations (1) reached" in r.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["converged"] is False and s["status"].startswith("maximum iterations (1) reached")
    assert np.load(out / "solution.npz")["x"].size == 21 * 20


def test_cli_unwritable_result_folder_fails_before_solving(capfd, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, out, err = cli(capfd, "solve", "simple-pedaling", "--nodes", "11", "--out", blocker / "run", "--quiet")
    assert code == 2 and "iter" not in out
    assert_one_error_line(err, f"--out {blocker / 'run'}", "cannot create the result folder")


def test_cli_warm_start_from_a_damaged_folder(capfd, tmp_path):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "summary.json").write_text('{"problem": "simple-pedaling"}')
    np.savez(bad / "solution.npz", x=np.zeros(3))
    code, _, err = cli(capfd, "solve", "simple-pedaling", "--nodes", "11", "--out", tmp_path / "run",
                       "--warm-start", bad, "--quiet")
    assert code == 2
    assert_one_error_line(err, str(bad), "damaged pinped result folder")


# ---- nothing lost ------------------------------------------------------------------------------------
@pytest.mark.parametrize("where", ["fsync", "replace"])
def test_failed_atomic_write_keeps_the_previous_file(tmp_path, monkeypatch, where):
    f = tmp_path / "summary.json"
    atomic.write_json(f, {"converged": True, "run": 1})

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, where, boom)
    with pytest.raises(OSError):
        atomic.write_json(f, {"converged": False, "run": 2})
    monkeypatch.undo()
    assert json.loads(f.read_text()) == {"converged": True, "run": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]  # no temporary file left


def test_atomic_writes_have_normal_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        atomic.write_text(tmp_path / "a.txt", "x")
        os.umask(0o002)
        atomic.write_bytes(tmp_path / "b.bin", b"x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.bin").stat().st_mode & 0o777 == 0o664


def test_save_interrupted_half_way_leaves_no_summary_claiming_success(di_model, tmp_path, monkeypatch):
    p = _double_integrator(di_model)
    good = solve(p, options=QUIET)
    assert good.converged
    out = good.save(tmp_path / "run")
    bad = solve(p, options=NewtonOptions(verbose=False, max_iter=1))

    def disk_full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("pinped.io.export.write_exports", disk_full)
    with pytest.raises(OSError):
        bad.save(out)
    assert not (out / "summary.json").exists()  # the old summary no longer vouches for these files
    with pytest.raises(InputError, match="not a pinped result folder"):
        Solution.load(out)


# ---- determinism -------------------------------------------------------------------------------------
def test_identical_solves_give_identical_iterates():
    runs = []
    for _ in range(2):
        p = simple_pedaling(nodes=41)
        runs.append(solve(p, initial_guess=constant_speed_guess(p), options=QUIET))
    a, b = runs
    assert a.converged and b.converged
    assert a.residual_history == b.residual_history  # bitwise: float equality, every iteration
    assert np.array_equal(a.x, b.x) and np.array_equal(a.lam, b.lam)


def test_every_error_class_is_a_pinped_error():
    for cls in (InputError, ModelError, ProblemError):
        assert issubclass(cls, PinpedError)
