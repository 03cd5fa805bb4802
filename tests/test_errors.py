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
import pinocchio as pin
import pytest
from cli_run import cli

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
    (_singular, {"globalization": "none"}, r"^line search failed at iteration \d+ "),
    # globalized: the regularizations make the system solvable; no step lowers the violation of
    # contradictory rows, and the shifts grow until the run says so
    (_singular, {"max_iter": 20}, r"^line search failed at iteration \d+ "),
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


# ---- issue 21: the bad-input campaign ------------------------------------------------------------------
def _write(tmp_path, name, data):
    f = tmp_path / name
    (f.write_bytes if isinstance(data, bytes) else f.write_text)(data)
    return f


def _chain(n):
    """An open chain of n revolute joints (1 kg links)."""
    body = ['<robot name="chain"><link name="l0"/>']
    for i in range(1, n + 1):
        body.append(f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
                    '<origin xyz="0 0 -0.1"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
                    f'<link name="l{i}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
                    'ixy="0" ixz="0" iyz="0"/></inertial></link>')
    return "\n".join(body + ["</robot>"])


def _pendulum_text():
    return (MODELS / "double_pendulum.urdf").read_text()


# class 1: degenerate models
@pytest.mark.parametrize("edit,needles", [
    (lambda t: t.replace('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>', 1), ["joint 'shoulder'", "zero axis"]),
    (lambda t: t.replace('<axis xyz="0 1 0"/>', '<axis xyz="0 nan 0"/>', 1), ["joint 'shoulder'", "<axis> xyz"]),
    # the lower rod without <inertial>: the elbow moves nothing, its mass-matrix entry is 0
    (lambda t: t[:t.rindex("<inertial>")] + t[t.rindex("</inertial>") + len("</inertial>"):],
     ["mass matrix is not positive definite", "joint 'elbow'"]),
    # a rod whose only inertia is about its own (the joint's) axis... set to zero: a point mass on the axis
    (lambda t: t.replace('<inertial><origin xyz="0 0 -0.5"/>', '<inertial><origin xyz="0 0 0"/>')
     .replace('iyy="0.08333"', 'iyy="0"'), ["mass matrix is not positive definite"]),
])
def test_degenerate_models_are_refused(capfd, tmp_path, edit, needles):
    check_model(capfd, tmp_path, edit(_pendulum_text()), *needles)


def test_degenerate_closed_chain_mass_matrix_on_the_allowed_motions():
    """A massless crank is fine while the legs it drives have mass (M is positive definite on the
    closures' null space), and the shipped models all pass."""
    crank = ('<inertial><origin xyz="0 0 0"/><mass value="1.0"/>\n'
             '      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>')
    massless = _edit(_pedal_text(), crank, "")
    model = load_model(None, text=massless)
    assert model.link_masses["crank"] == 0.0
    M = pin.crba(model.pin, model.pin.createData(), model.reference_pose)
    assert M[0, 0] == 0.0  # the crank alone carries nothing; the closures make the legs move with it
    for f in sorted(MODELS.glob("*.urdf")):
        load_model(f)


# class 2: sizes
def test_huge_models_are_refused_before_allocating(capfd, tmp_path):
    import resource

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    line = check_model(capfd, tmp_path, _chain(1000), "1000 moving joints", "at most 100", "GB")
    assert re.search(r"about (\d+) GB", line) and int(re.search(r"about (\d+) GB", line).group(1)) > 10
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200 * 1024  # < 200 MB more (KB units)
    load_model(None, text=_chain(20))  # well inside the limit


def test_oversized_files_and_node_counts(capfd, tmp_path):
    big = tmp_path / "big.urdf"
    with open(big, "wb") as f:
        f.truncate(65 * 2 ** 20)  # sparse: 65 MiB of zero bytes, as /dev/zero would give
    code, _, err = cli(capfd, "check", "model", big)
    assert code == 2
    assert_one_error_line(err, str(big), "larger than 64 MiB")
    code, _, err = cli(capfd, "solve", "simple-pedaling", "--nodes", "1000000000", "--out", tmp_path / "r", "--quiet")
    assert code == 2
    assert_one_error_line(err, "nodes = 1000000000", "at most 100000 nodes", "GB")
    assert not (tmp_path / "r").exists()


def test_memory_error_is_one_line(capfd, tmp_path, monkeypatch):
    import pinped.model

    def exhausted(*a, **k):
        raise MemoryError

    monkeypatch.setattr(pinped.model, "load_model", exhausted)
    code, _, err = cli(capfd, "check", "model", MODELS / "simple_pedal.urdf")
    assert code == 2
    assert_one_error_line(err, "out of memory")


# class 3: damaged result folders
@pytest.fixture(scope="module")
def solved_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("solved") / "run"
    p = simple_pedaling(nodes=11)
    sol = solve(p, initial_guess=constant_speed_guess(p), options=QUIET)
    sol.save(out)
    return out


def _npz_without(key):
    def damage(d):
        z = dict(np.load(d / "solution.npz"))
        del z[key]
        np.savez(d / "solution.npz", **z)
    return damage


def _object_array(d):
    z = dict(np.load(d / "solution.npz"))
    z["q"] = np.array([{"a": 1}] * 3, dtype=object)
    np.savez(d / "solution.npz", **z)


def _summary_edit(fn):
    def damage(d):
        s = json.loads((d / "summary.json").read_text())
        (d / "summary.json").write_text(json.dumps(fn(s)))
    return damage


DAMAGES = {
    "summary missing keys": (_summary_edit(lambda s: {k: v for k, v in s.items() if k != "nodes"}), "has no 'nodes'"),
    "summary a JSON list": (_summary_edit(lambda s: [s]), "JSON list"),
    "summary not JSON": (lambda d: (d / "summary.json").write_bytes(b"{\xff"), "summary.json"),
    "truncated npz": (lambda d: (d / "solution.npz").write_bytes((d / "solution.npz").read_bytes()[:300]),
                      "solution.npz cannot be read"),
    "npz without x": (_npz_without("x"), "solution.npz has no x"),
    "object arrays": (_object_array, "solution.npz"),
    "wrong shapes": (_summary_edit(lambda s: {**s, "nodes": 12}), "shape"),
    "no npz": (lambda d: (d / "solution.npz").unlink(), "no solution.npz"),
}


@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_damaged_result_folders_give_one_line_everywhere(capfd, tmp_path, solved_folder, damage):
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(solved_folder, bad)
    edit, needle = DAMAGES[damage]
    edit(bad)
    for args in (["play", bad, "--html", tmp_path / "p.html"], ["plot", bad, "--out", tmp_path / "fig"],
                 ["verify", bad], ["solve", "simple-pedaling", "--nodes", "11", "--warm-start", bad,
                                   "--out", tmp_path / "w", "--quiet"]):
        code, _, err = cli(capfd, *args)
        assert code == 2, (args, err)
        assert_one_error_line(err, str(bad), needle)


# class 4: encodings
def test_urdf_in_a_declared_encoding_loads_and_undeclared_bytes_are_one_line(capfd, tmp_path):
    text = (MODELS / "two_link_arm.urdf").read_text()
    latin = text.replace('<?xml version="1.0"?>', '<?xml version="1.0" encoding="ISO-8859-1"?>') \
        .replace('"hand"', '"h\xe4nd"')
    assert "encoding=" in latin and "h\xe4nd" in latin
    f = _write(tmp_path, "latin1.urdf", latin.encode("latin-1"))
    model = load_model(f)
    assert "h\xe4nd" in model.link_names
    undeclared = _write(tmp_path, "undeclared.urdf", text.replace('"hand"', '"h\xe4nd"').encode("latin-1"))
    code, _, err = cli(capfd, "check", "model", undeclared)
    assert code == 2
    assert_one_error_line(err, str(undeclared), "malformed XML", "declare its encoding")


def test_non_utf8_text_inputs_are_one_line(tmp_path):
    from pinped.problems.pedaling import read_reference
    from pinped.sweep import load_spec
    from pinped.sweep.plot import read_csv
    from pinped.viz.emg import read_emg

    bad = b"time,knee\n0,1\xff\n1,2\n"
    for reader, name in ((lambda f: from_csv(f, "knee"), "ref.csv"), (read_emg, "emg.csv"), (read_csv, "sweep.csv"),
                         (read_reference, "pedal.csv"), (load_spec, "spec.toml")):
        f = _write(tmp_path, name, bad)
        with pytest.raises(InputError) as e:
            reader(f)
        msg = str(e.value)
        assert msg.startswith(str(f)) and "not UTF-8" in msg and "\n" not in msg, msg


# class 5: missing meshes
def test_missing_mesh_is_a_warning_and_playback_draws_a_box(capfd, tmp_path):
    from pinped.viz.scene import Scene

    text = _pendulum_text().replace('<cylinder radius="0.02" length="1.0"/>',
                                    '<mesh filename="package://nowhere/meshes/upper.stl"/>', 1)
    f = _write(tmp_path, "mesh.urdf", text)
    code, out, err = cli(capfd, "check", "model", f)
    assert code == 0 and "upper.stl" in out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pinped: warning: ") and "upper.stl" in lines[0], err
    scene = Scene(load_model(f))
    assert len(scene.visual.geometryObjects) == 2  # both links drawn, the missing mesh as a box
    poses = scene.segment_poses(np.zeros(2))
    assert all(np.all(np.isfinite(p[0])) for _, p in poses)


# class 7: solver options
@pytest.mark.parametrize("args,needle", [
    (["--max-iter", "-1"], "--max-iter = -1: expected an integer >= 0"),
    (["--tol", "0"], "--tol = 0.0: expected a finite number > 0"),
    (["--tol", "-1"], "--tol = -1.0"),
    (["--tol", "nan"], "--tol = nan"),
    (["--tol", "inf"], "--tol = inf"),
])
def test_bad_solver_options_are_refused_before_solving(capfd, tmp_path, args, needle):
    code, out, err = cli(capfd, "solve", "simple-pedaling", "--nodes", "11", "--out", tmp_path / "r", *args)
    assert code == 2 and "iter" not in out
    assert_one_error_line(err, needle)
    assert not (tmp_path / "r").exists()


def test_bad_solver_options_from_the_api(di_model):
    from pinped.errors import SolverError

    p = _double_integrator(di_model)
    for opts, needle in ((NewtonOptions(tol=float("nan")), "NewtonOptions.tol = nan"),
                         (NewtonOptions(max_iter=-1), "NewtonOptions.max_iter = -1"),
                         (NewtonOptions(armijo=2.0), "NewtonOptions.armijo = 2.0"),
                         (NewtonOptions(linear_solver="lu"), "NewtonOptions.linear_solver = 'lu'"),
                         (NewtonOptions(filter_gamma_theta=1.0), "NewtonOptions.filter_gamma_theta = 1.0"),
                         (NewtonOptions(switch_s_theta=1.0), "NewtonOptions.switch_s_theta = 1.0"),
                         (NewtonOptions(lm_floor=0.0), "NewtonOptions.lm_floor = 0.0")):
        with pytest.raises(SolverError, match=re.escape(needle)):
            solve(p, options=opts)
    with pytest.raises(SolverError, match=r"IPOPT option 'tol' = -1"):
        solve(p, solver="ipopt", options={"tol": -1})
    assert solve(p, options=NewtonOptions(verbose=False, max_iter=0)).status.startswith("maximum iterations (0)")


# class 8: huge origins in a closed chain
@pytest.mark.parametrize("value", ["0 1e307 0", "0 -1e308 0", "0 20000 0"])
def test_huge_origin_in_a_closed_chain(capfd, tmp_path, value):
    text = re.sub(r'(<joint name="knee_r".*?<origin xyz=")[^"]*', lambda m: m.group(1) + value, _pedal_text(),
                  count=1, flags=re.S)
    check_model(capfd, tmp_path, text, "joint 'knee_r' <origin>", "beyond 10000 m")


# class 9: sweep specs
@pytest.mark.parametrize("body,needles", [
    ('[grid]\nnodes = ["abc", 11]\n', ["grid.nodes = 'abc'", "need an integer >= 3"]),
    ("[options]\nnodes = 11\n[grid]\ncadence_rpm = [60.0, -60.0]\n", ["key 'grid.cadence_rpm' value -60.0", "positive"]),
    ('[options]\nquadrature = "euler"\n[grid]\nnodes = [11, 21]\n', ["options.quadrature = 'euler'", "trapezoid"]),
    ("[grid]\ncadence_rpm = {start = 1.0, stop = 2.0, num = 100000000}\n", ["num", "from 1 to 10000"]),
    ("[grid]\ncadence_rpm = {start = 1.0, stop = 2.0, num = 5000}\ntorque_bound = {start = 1.0, stop = 2.0, num = 5000}\n",
     ["2.5e+07 points", "at most 10000"]),
    ("[grid]\nnodes = [11]\n[solver]\ntol = 0.0\n", ["key 'solver.tol' = 0.0", "> 0"]),
    ("[grid]\nnodes = [11]\n[solver]\nmax_iter = -1\n", ["key 'solver.max_iter' = -1", ">= 0"]),
])
def test_sweep_spec_values_are_checked_before_solving(capfd, tmp_path, body, needles):
    import time

    f = _write(tmp_path, "spec.toml", 'problem = "simple-pedaling"\n' + body)
    t0 = time.perf_counter()
    code, _, err = cli(capfd, "sweep", f, "--out", tmp_path / "sw", "--workers", "0", "--quiet")
    assert code == 2 and time.perf_counter() - t0 < 20
    assert_one_error_line(err, str(f), *needles)
    assert not (tmp_path / "sw").exists()


def test_malformed_scheduler_address(capfd, tmp_path):
    f = _write(tmp_path, "spec.toml", 'problem = "simple-pedaling"\n[grid]\nnodes = [11]\n')
    code, _, err = cli(capfd, "sweep", f, "--out", tmp_path / "sw", "--scheduler", "::::bad", "--quiet")
    assert code == 2
    assert_one_error_line(err, "--scheduler ::::bad", "not a Dask scheduler address")


# class 10: smaller
def test_stale_temporary_files_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    stale = tmp_path / f".summary.json.{dead}.abc123.tmp"
    live = tmp_path / f".summary.json.{os.getppid()}.def456.tmp"  # a running process's: kept
    other = tmp_path / f".solution.npz.{dead}.xyz.tmp"  # another target's: left to its own next write
    for f in (stale, live, other):
        f.write_text("half")
    atomic.write_json(tmp_path / "summary.json", {"a": 1})
    assert not stale.exists() and live.exists() and other.exists()


def test_write_json_writes_null_for_nan_and_names_the_target_on_failure(tmp_path, monkeypatch):
    atomic.write_json(tmp_path / "s.json", {"e": float("nan"), "l": [1.0, float("inf")], "n": np.float64("nan")})
    text = (tmp_path / "s.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"e": None, "l": [1.0, None], "n": None}
    seen = []

    def full(src, dst):
        seen.append(src)
        raise OSError(28, "No space left on device", src)  # as the OS reports it: the temporary file

    monkeypatch.setattr(atomic.os, "replace", full)
    with pytest.raises(OSError) as e:
        atomic.write_text(tmp_path / "summary.json", "x")
    assert ".tmp" in seen[0] and e.value.filename == str(tmp_path / "summary.json")
    assert not Path(seen[0]).exists()


def test_failed_run_leaves_no_empty_folder_and_a_rerun_says_it_replaces(capfd, tmp_path, monkeypatch):
    import pinped.transcription

    def broken(problem):
        raise ProblemError("broken on purpose")

    monkeypatch.setattr(pinped.transcription, "Transcription", broken)
    code, _, err = cli(capfd, "solve", "simple-pedaling", "--nodes", "11", "--out", tmp_path / "r", "--quiet")
    assert code == 2 and "broken on purpose" in err
    assert not (tmp_path / "r").exists()
    monkeypatch.undo()
    for k in range(2):
        code, _, err = cli(capfd, "solve", "simple-pedaling", "--nodes", "11", "--out", tmp_path / "r", "--quiet")
        assert code == 0
        assert ("replaces it" in err) == (k == 1), err


def test_verify_of_a_non_finite_simulation_exits_1_with_null(capfd, tmp_path, solved_folder, monkeypatch):
    import shutil

    import pinped.verify

    d = tmp_path / "run"
    shutil.copytree(solved_folder, d)
    real = pinped.verify.forward_simulation

    def nan_sim(problem, sol, progress=None):
        r = real(problem, sol, progress=progress)
        r["forward_simulation_error"] = float("nan")
        return r

    monkeypatch.setattr(pinped.verify, "forward_simulation", nan_sim)
    code, out, err = cli(capfd, "verify", d, "--quiet")
    verdict = out.strip().splitlines()[-1]
    assert "the simulated motion is not finite" in out and err == ""
    assert code == (0 if "local check: PASS" in verdict else 1), verdict
    s = json.loads((d / "summary.json").read_text())
    assert s["forward_simulation_error"] is None and s["converged"] is True
    z = dict(np.load(d / "solution.npz"))
    z["controls"][3, 0] = np.nan
    np.savez(d / "solution.npz", **z)
    code, _, err = cli(capfd, "verify", d)
    assert code == 2
    assert_one_error_line(err, "'controls' holds non-finite values")


def test_huge_names_give_a_short_line(capfd, tmp_path):
    text = _pedal_text().replace('to_link="shank_r"', 'to_link="' + "x" * 2 ** 20 + '"', 1)
    line = check_model(capfd, tmp_path, text, "names no link", "characters")
    assert len(line) < 600


def test_solver_runtime_warnings_do_not_reach_stderr(capfd, tmp_path, monkeypatch):
    import warnings

    import pinped.api

    def noisy(*a, **k):
        warnings.warn_explicit("overflow encountered in multiply", RuntimeWarning, "newton.py", 1,
                               module="pinped.solvers.newton")
        raise ProblemError("stopped after the warning")

    monkeypatch.setattr(pinped.api, "solve", noisy)
    code, _, err = cli(capfd, "solve", "simple-pedaling", "--nodes", "11", "--out", tmp_path / "r", "--quiet")
    assert code == 2
    assert_one_error_line(err, "stopped after the warning")


# URDF damping, limits, massless links
def test_urdf_damping_limits_and_link_masses(capfd, tmp_path):
    import casadi as ca

    text = _pendulum_text().replace('<axis xyz="0 1 0"/>', '<axis xyz="0 1 0"/><dynamics damping="0.5" friction="0.2"/>', 1)
    text = text.replace('type="continuous">\n    <parent link="upper"/>', 'type="revolute">\n    <parent link="upper"/>')
    text = text.replace('<origin xyz="0 0 -1.0"/><axis xyz="0 1 0"/>',
                        '<origin xyz="0 0 -1.0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="0" velocity="0"/>')
    f = _write(tmp_path, "damped.urdf", text)
    code, out, _ = cli(capfd, "check", "model", f)
    assert code == 0
    assert "damping='0.5'> is applied as a viscous load" in out and "friction='0.2'> is NOT applied" in out
    assert "URDF joint limits (1 joint) are NOT applied as bounds" in out
    model = load_model(f)
    assert model.damping == {"shoulder": 0.5} and model.urdf_limits == {"elbow": (-1.0, 1.0)}
    p = Problem(model, 1.0, 5)
    lay = p.layout
    w = np.zeros(lay.size)
    w[lay.index("v:shoulder")] = 2.0
    assert np.allclose(np.asarray(p.load_function()(w, 0.0)).ravel(), [-1.0, 0.0])  # -0.5 * 2 rad/s
    assert Problem(model, 1.0, 5, urdf_damping=False).loads == [] and "q:elbow" not in p.bounds
    assert Problem(model, 1.0, 5, urdf_limits=True).bounds == {"q:elbow": (-1.0, 1.0)}
    code, out, _ = cli(capfd, "check", "model", MODELS / "two_link_arm.urdf")
    assert re.search(r"hand +mass +0\.0000 kg +fixed to joint elbow", out), out
    del ca


def test_pedaling_options_of_the_wrong_type():
    from pinped.problems.pedaling import build

    for k, v in (("cadence_rpm", "fast"), ("dt", float("nan")), ("cycles", "two")):
        with pytest.raises(ProblemError, match=rf"^{k} = .*: need a finite number$"):
            build(**{k: v})
