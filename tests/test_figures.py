"""Figures (PNG + PDF) from a stored small solution and from a synthetic 18-muscle solution; the EMG
CSV reader; the `pinped plot` command."""
import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from conftest import MODELS
from pinped.errors import InputError
from pinped.solution import Solution
from pinped.viz import figures
from pinped.viz.emg import GROUPS, read_emg
from pinped.result_figures import goal_references, newton_pattern, rebuild_problem

MUSCLES = [f"{name}_{side}" for side in "rl" for _, name in GROUPS]


def kinematic_solution(model_file="simple_pedal.urdf", nodes=21, muscles=()):
    """A Solution whose crank turns once at 60 rpm, legs by the loop closures (no solve), with
    activations a_j(t) = 0.5 + 0.45 sin(2 pi t + j) for the named muscles."""
    from pinped.model import load_model
    from pinped.model.kinematics import solve_closure

    model = load_model(MODELS / model_file)
    t = np.linspace(0.0, 1.0, nodes)
    q, Q = model.reference_pose.copy(), []
    for angle in 2 * np.pi * t:
        q[model.coordinate_index("crank")] = angle
        q, res = solve_closure(model, q)
        assert res < 1e-10
        Q.append(q.copy())
    Q = np.array(Q)
    V = np.gradient(Q, t, axis=0)
    act = 0.5 + 0.45 * np.sin(2 * np.pi * t[:, None] + np.arange(len(muscles))[None, :])
    return Solution(problem="synthetic", solver="none", converged=True, status="synthetic", nodes=nodes,
                    iterations=2, objective=0.0, max_constraint_violation=0.0, wall_time_s=0.0, unknowns=0,
                    primal_unknowns=0, residual_history=[1.0, 1e-3, 1e-9], time=t, q=Q, v=V,
                    qdd=np.gradient(V, t, axis=0), controls=act, coordinate_names=list(model.coordinate_names),
                    control_names=list(muscles), x=np.zeros(0), lam=np.zeros(0), lam_bounds=np.zeros(0),
                    activation=act, excitation=act, muscle_names=list(muscles), model_path=str(model.path))


def muscle_solution():
    """18 muscles named like the OpenSim gait10dof18musc ones (iliopsoas_r ... tib_ant_l)."""
    return kinematic_solution(muscles=MUSCLES)


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory):
    from pinped.api import solve
    from pinped.problems.simple_pedaling import constant_speed_guess, simple_pedaling
    from pinped.solvers.newton import NewtonOptions

    p = simple_pedaling(nodes=21)
    sol = solve(p, initial_guess=constant_speed_guess(p), options=NewtonOptions(verbose=False))
    sol.problem = "simple-pedaling"  # the registry name, as `pinped solve` records it
    return sol.save(tmp_path_factory.mktemp("fig") / "sp21")


def check_png(path, min_kb=15):
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert min_kb * 1000 < path.stat().st_size < 3_000_000
    w, h = Image.open(path).size
    assert w >= 600 and h >= 400


def check_pdf(path):
    data = path.read_bytes()
    assert data[:5] == b"%PDF-" and b"%%EOF" in data[-64:]
    assert 5_000 < len(data) < 3_000_000


def test_sparsity_pattern_is_the_solvers(result_dir):
    """The plotted pattern has the bandwidths the solver reported for its own Newton matrix."""
    from pinped.solvers.linalg import bandwidth, rcm_permutation

    summary = json.loads((result_dir / "summary.json").read_text())
    P = newton_pattern(rebuild_problem(Solution.load(result_dir)))
    assert P.shape[0] == summary["unknowns"]
    assert list(bandwidth(P)) == summary["bandwidth_natural"]
    perm = rcm_permutation(P)
    assert list(bandwidth(P[perm][:, perm])) == summary["bandwidth_rcm"]
    fig = figures.sparsity_figure(P)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == [f"natural order: half-bandwidth {max(summary['bandwidth_natural'])}",
                      f"reverse Cuthill-McKee: half-bandwidth {max(summary['bandwidth_rcm'])}"]


def test_tracking_reference_comes_from_the_goal(result_dir):
    sol = Solution.load(result_dir)
    refs = goal_references(rebuild_problem(sol), sol)
    assert list(refs) == ["v:crank"] and np.allclose(refs["v:crank"], 2 * np.pi)
    ax = figures.tracking_figure(sol, refs).axes[0]
    solution_line, reference_line = ax.get_lines()
    assert np.allclose(solution_line.get_ydata(), sol.v[:, 0] * 60 / (2 * np.pi))
    assert np.allclose(reference_line.get_ydata(), 60.0)
    assert np.allclose(solution_line.get_xdata(), np.degrees(sol.q[:, 0]))


def test_track_goal_reference_is_evaluated_at_the_nodes():
    from pinped import goals
    from pinped.problems.simple_pedaling import simple_pedaling

    sol = kinematic_solution()
    p = simple_pedaling(nodes=21)
    p.add_goal(goals.Track("q:hip_r", goals.fourier([0.8, 0.2, 0.1]), of="q:crank"))
    refs = goal_references(p, sol)
    c = sol.q[:, sol.coordinate_names.index("crank")]
    assert np.allclose(refs["q:hip_r"], 0.8 + 0.2 * np.cos(c) + 0.1 * np.sin(c), rtol=0, atol=1e-14)
    fig = figures.tracking_figure(sol, refs)
    assert [ax.get_ylabel() for ax in fig.axes] == ["crank speed (rpm)", "hip_r (deg)"]


def test_pedal_angles_against_the_pedaling_reference():
    """The pedaling problem tracks each foot's absolute angle (a Custom goal): the figure shows it
    with the Fourier reference of the crank angle, the left one half a cycle later."""
    from pinped import goals
    from pinped.model import load_model
    from pinped.problems.pedaling import build
    from pinped.result_figures import pedal_angle_series

    model = load_model(MODELS / "bicycle_rider.urdf")
    sol = kinematic_solution("bicycle_rider.urdf", muscles=[m.name for m in model.muscles])
    problem = build(nodes=21, cycles=1, model=model)
    series = pedal_angle_series(problem, sol)
    q = {c: sol.q[:, i] for i, c in enumerate(sol.coordinate_names)}
    ref = goals.fourier(problem.setup.reference)
    for side, shift in (("r", 0.0), ("l", np.pi)):
        values, reference = series[f"pedal angle {side}"]
        assert np.allclose(values, q[f"hip_{side}"] + q[f"knee_{side}"] + q[f"ankle_{side}"], atol=1e-14)
        assert np.allclose(reference, [float(ref(c + shift)) for c in q["crank"]], atol=1e-12)
    fig = figures.tracking_figure(sol, goal_references(problem, sol), series)
    assert [ax.get_ylabel() for ax in fig.axes] == ["crank speed (rpm)", "pedal angle r (deg)", "pedal angle l (deg)"]
    from pinped.problems.simple_pedaling import simple_pedaling

    assert pedal_angle_series(simple_pedaling(nodes=21), sol) == {}  # other problems: no such panel


def test_convergence_figure_is_log_scale_per_iteration():
    sol = kinematic_solution()
    ax = figures.convergence_figure(sol).axes[0]
    assert ax.get_yscale() == "log"
    assert np.array_equal(ax.get_lines()[0].get_ydata(), [1.0, 1e-3, 1e-9])


def test_activations_grid_like_fig4_for_each_leg(tmp_path):
    sol = muscle_solution()
    for side in "rl":
        fig = figures.activations_figure(sol, side=side)
        shown = [ax for ax in fig.axes if ax.get_visible()]
        assert [ax.get_title() for ax in shown] == [g[0] for g in GROUPS]
        for ax, (_, name) in zip(shown, GROUPS):
            x, y = ax.get_lines()[0].get_data()
            ok = np.isfinite(x)
            assert x[ok].min() >= 0 and x[ok].max() <= 360
            col = sol.activation[:, sol.muscle_names.index(f"{name}_{side}")]
            crank = np.degrees(sol.q[:, 0]) + (180 if side == "l" else 0)
            assert np.allclose(y[ok], np.interp(x[ok], crank % 360, col, period=360), atol=1e-12)
    paths = figures.save_figure(fig, tmp_path / "activations")
    check_png(paths[0], min_kb=60)
    check_pdf(paths[1])


def test_wrapped_line_reaches_both_ends_of_the_cycle():
    x, y = figures._wrapped(np.array([300.0, 350.0, 370.0, 400.0]), np.array([0.0, 1.0, 3.0, 4.0]))
    assert np.array_equal(x[:2], [300.0, 350.0]) and np.isnan(x[3]) and np.array_equal(x[4:], [0.0, 10.0, 40.0])
    assert y[2] == y[4] == 2.0 and x[2] == 360.0


def test_emg_overlay_bursts_and_envelope(tmp_path):
    bursts = tmp_path / "bursts.csv"
    bursts.write_text("# Ting-like bursts\nmuscle,onset_deg,offset_deg\nRF,250,60\nsoleus,30,150\nTA_r,-20,40\n")
    env = tmp_path / "env.csv"
    env.write_text("muscle,crank_angle_deg,emg,emg_sd\nvasti,0,0.2,0.05\nVAS,90,0.8,0.1\nVAS,200,0.1,0.02\n")
    b, e = read_emg(bursts), read_emg(env)
    assert b.bursts == {"RF": [(250.0, 60.0)], "SOL": [(30.0, 150.0)], "TA": [(340.0, 40.0)]}
    assert np.array_equal(e.envelope["VAS"][0], [0.0, 90.0, 200.0])
    sol = muscle_solution()
    fig = figures.activations_figure(sol, b)
    rf = fig.axes[1]
    xs = [p.get_patch_transform().transform(p.get_path().vertices)[:, 0] for p in rf.patches]
    spans = sorted((float(x.min()), float(x.max())) for x in xs)
    assert spans == [(0.0, 60.0), (250.0, 360.0)]  # the wrapped burst is split at 0/360
    fig = figures.activations_figure(sol, e)
    vas = fig.axes[2]
    pts = [ln for ln in vas.get_lines() if ln.get_label() == "EMG"][0]
    assert np.array_equal(pts.get_xdata(), [-160.0, 0.0, 90.0, 200.0, 360.0])  # periodic extension
    assert len(vas.collections) == 1  # the +-1 sd band
    check_png(figures.save_figure(fig, tmp_path / "env")[0], min_kb=60)


@pytest.mark.parametrize("text, message", [
    ("", "empty EMG file"),
    ("muscle,start,stop\nRF,1,2\n", "line 1: header 'muscle,start,stop', expected"),
    ("muscle,onset_deg,offset_deg\nRF,1\n", "line 2: 2 fields, expected 3"),
    ("muscle,onset_deg,offset_deg\nquads,1,2\n", "line 2: muscle 'quads' is none of the nine groups"),
    ("muscle,onset_deg,offset_deg\nRF,a,2\n", "line 2: onset_deg 'a' is not a number"),
    ("muscle,crank_angle_deg,emg\nRF,10,nan\n", "line 2: emg 'nan': expected a finite number"),
    ("muscle,crank_angle_deg,emg,emg_sd\nRF,10,0.5,-1\n", "line 2: emg_sd '-1': expected a finite non-negative"),
    ("muscle,onset_deg,offset_deg\n", "header but no data rows"),
])
def test_emg_errors_are_one_line_naming_file_and_line(tmp_path, text, message):
    p = tmp_path / "emg.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=message) as e:
        read_emg(p)
    assert str(e.value).startswith(str(p)) and "\n" not in str(e.value)


def test_emg_for_a_muscle_the_solution_lacks_is_an_error(tmp_path):
    p = tmp_path / "emg.csv"
    p.write_text("muscle,onset_deg,offset_deg\nRF,0,90\n")
    sol = kinematic_solution(muscles=["vasti_r", "soleus_r"])
    with pytest.raises(InputError, match="EMG for RF, which the solution's leg 'r' does not have"):
        figures.activations_figure(sol, read_emg(p))


def test_plot_command(result_dir, tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-c", "from pinped.cli import entry; entry()", "plot",
                               str(result_dir), *args], capture_output=True, text=True)

    out = tmp_path / "figs"
    r = run("--out", str(out))
    assert r.returncode == 0, r.stderr
    written = sorted(out.iterdir())
    assert [p.name for p in written] == sorted(
        f"{b}.{e}" for b in ("convergence", "sparsity", "tracking") for e in ("pdf", "png"))
    for p in written:
        check_png(p) if p.suffix == ".png" else check_pdf(p)
    assert r.stdout.splitlines() == [f"wrote {out / n}" for n in (
        "tracking.png", "tracking.pdf", "convergence.png", "convergence.pdf", "sparsity.png", "sparsity.pdf")] + [
        "skipped activations: the solution has no muscles"]
    emg = tmp_path / "emg.csv"
    emg.write_text("muscle,onset_deg,offset_deg\nRF,0,90\n")
    r = run("--emg", str(emg), "--out", str(out))
    assert r.returncode == 2
    assert r.stderr.strip() == f"pinped: error: {emg}: EMG given, but the solution in {result_dir} has no muscles"


def test_published_emg_is_the_default_overlay():
    """Without --emg the activation figure shows the shipped on/off table: one grey span per burst
    (two for a burst through 0 deg) of the groups the leg has; none for a leg without them."""
    from pinped.viz.emg import LITERATURE
    from pinped.result_figures import literature_emg_for

    sol = muscle_solution()
    emg = literature_emg_for(sol)
    assert emg is not None and emg.bursts == read_emg(LITERATURE).bursts
    fig = figures.activations_figure(sol, emg)
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        bursts = emg.bursts.get(ax.get_title(), [])
        assert len(ax.patches) == sum(1 if off >= on else 2 for on, off in bursts)
    assert literature_emg_for(kinematic_solution(muscles=["foo_r"])) is None


def test_emg_burst_agreement_share_and_peak(tmp_path):
    """The share of an activation inside the published bursts and its peak angle: a pattern that
    lives only inside a wrapped burst counts 1, one outside 0, half and half 0.5; pinped plot
    writes the table for the shipped bursts."""
    from pinped.viz.emg import burst_agreement
    from pinped.result_figures import emg_agreement, literature_emg_for, plot_results

    ang = np.arange(0.0, 360.0, 2.0)
    box = ((ang >= 300) | (ang <= 40)).astype(float) * (1 + 0.5 * np.cos(np.radians(ang - 350)))
    share, peak = burst_agreement(ang, box, [(290.0, 50.0)])
    assert share == pytest.approx(1.0) and peak == pytest.approx(350.0)
    assert burst_agreement(ang, box, [(60.0, 250.0)])[0] == pytest.approx(0.0)
    flat = np.ones_like(ang)
    assert burst_agreement(ang, flat, [(0.0, 179.5)])[0] == pytest.approx(0.5)
    sol = muscle_solution()
    d = sol.save(tmp_path / "m")
    written, _ = plot_results(d, tmp_path / "figs")
    assert str(tmp_path / "figs" / "emg_agreement.csv") in written
    lines = (tmp_path / "figs" / "emg_agreement.csv").read_text().splitlines()
    assert lines[1] == "muscle,group,peak_deg,peak_activation,share_inside_bursts,bursts_deg"
    rows = emg_agreement(sol, literature_emg_for(sol))
    assert [r[0] for r in rows] == [ln.split(",")[0] for ln in lines[2:]]
    for r, ln in zip(rows, lines[2:]):
        assert float(ln.split(",")[4]) == pytest.approx(r[4], abs=5e-4) and 0 <= r[4] <= 1
