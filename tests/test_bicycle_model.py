"""models/bicycle_rider.urdf: structure, data sources, seat, loop closures over a crank revolution,
muscle paths against OpenSim (2D_gait) and Pinocchio, edits, the CLI table, and the collocation NLP
with muscles against finite differences."""
import csv
import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from fd import assert_nlp_derivatives_match_fd
from pinped.goals import Effort
from pinped.model import load_model
from pinped.model.kinematics import closure_function, solve_closure
from pinped.model.functions import muscle_path_function as path_function
from pinped.muscles.spec import FixedPoint
from pinped.problem import Problem
from pinped.transcription import Transcription

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "models" / "bicycle_rider.urdf"
MODEL_2D_GAIT_KNEE = ROOT / "models" / "bicycle_rider_2dgait_knee.urdf"
#: the muscles whose shank points follow gait10dof18musc's moving knee centre in the shipped model
MOVING_KNEE = ("RF", "VAS", "HAMS", "BFsh")
REFERENCE = ROOT / "tests" / "data" / "reference"  # vendored, see its README.md
GROUPS = ("PSOAS", "RF", "VAS", "GMAX", "HAMS", "BFsh", "GAS", "SOL", "TA")


def _generator():
    spec = importlib.util.spec_from_file_location("make_bicycle_rider", ROOT / "tools" / "make_bicycle_rider.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def gen():
    return _generator()


@pytest.fixture(scope="module")
def model():
    return load_model(MODEL)


def _q(model, **values):
    q = np.array(model.reference_pose, float)
    for k, v in values.items():
        q[model.coordinate_index(k)] = v
    return q


# ---- structure and data -----------------------------------------------------------------------------
def test_structure(model):
    assert sorted(model.coordinate_names) == sorted(
        ["crank", "hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"])
    assert [model.coordinate_names[i] for i in model.independent] == ["crank", "ankle_r", "ankle_l"]
    assert model.dof == 3 and model.n_closure == 4 and model.plane_axes == (0, 1)
    np.testing.assert_allclose(model.pin.gravity.linear, [0, -9.81, 0])
    assert [m.name for m in model.muscles] == [f"{g}_{s}" for s in "rl" for g in GROUPS]
    # axes: crank about -z, the leg joints about +z
    fk = pin.Data(model.pin)
    q = _q(model, crank=np.pi / 2)
    pin.framesForwardKinematics(model.pin, fk, q)
    spindle = fk.oMf[model.frame_id("crank")].act(np.array([0, 0.17, 0]))
    np.testing.assert_allclose(spindle[:2], [0.17, 0.0], atol=1e-12)  # crank 90 deg: right pedal forward


def test_generator_reproduces_the_file(gen):
    text, _ = gen.urdf(gen.Reference(REFERENCE))
    assert text == MODEL.read_text()
    text, _ = gen.urdf(gen.Reference(REFERENCE, knee="2D_gait"))
    assert text == MODEL_2D_GAIT_KNEE.read_text()


def test_inertias_from_2d_gait(model):
    with open(REFERENCE / "segments.csv", newline="") as f:
        seg = {r["body"]: r for r in csv.DictReader(f) if r["model"] == "2D_gait"}
    pm = model.pin
    for side, sz in (("r", 1), ("l", -1)):
        for joint, body in ((f"hip_{side}", "femur_r"), (f"knee_{side}", "tibia_r"),
                            (f"ankle_{side}", "foot_r_DERIVED(talus+calcn+toes)")):
            Y = pm.inertias[pm.getJointId(joint)]
            r = seg[body]
            assert Y.mass == pytest.approx(float(r["mass_kg"]), rel=1e-8)
            np.testing.assert_allclose(Y.lever, [float(r["com_x_m"]), float(r["com_y_m"]), sz * float(r["com_z_m"])],
                                       atol=5e-8)
            assert Y.inertia[2, 2] == pytest.approx(float(r["Izz"]), rel=1e-6)


def test_seat_gives_knee_flexion_25_35_deg_at_bdc(model):
    # crank 0: right pedal at TDC, left at BDC; ankles at 0
    q, res = solve_closure(model, _q(model, crank=0.0, ankle_r=0.0, ankle_l=0.0))
    assert res <= 1e-10
    flex_bdc = -np.degrees(q[model.coordinate_index("knee_l")])
    assert 25.0 <= flex_bdc <= 35.0
    # the same figure for the right leg half a revolution later (the legs are mirror images)
    q2, res = solve_closure(model, _q(model, crank=np.pi, hip_r=0.4, knee_r=-0.5, hip_l=1.4, knee_l=-2.0))
    assert res <= 1e-10
    assert -np.degrees(q2[model.coordinate_index("knee_r")]) == pytest.approx(flex_bdc, abs=1e-8)


def test_closures_over_a_crank_revolution(model):
    fun = closure_function(model)
    assert np.max(np.abs(np.asarray(fun(model.reference_pose)[0]))) <= 1e-10
    q = model.reference_pose.copy()
    ic = model.coordinate_index("crank")
    ik = [model.coordinate_index(c) for c in ("hip_r", "knee_r", "hip_l", "knee_l")]
    prev = q.copy()
    for th in np.linspace(0, 2 * np.pi, 73):
        q[ic] = th
        q, res = solve_closure(model, q)  # crank and ankles held, continuation from the last pose
        assert res <= 1e-10, f"closure residual {res:.2e} at crank {np.degrees(th):.0f} deg"
        assert np.max(np.abs(q[ik] - prev[ik])) < 0.2  # one branch, no jumps (5-deg crank steps)
        knee = q[[model.coordinate_index("knee_r"), model.coordinate_index("knee_l")]]
        assert np.all(knee < 0) and np.all(knee > -np.radians(125))  # knees flexed, anterior branch
        prev = q.copy()
    np.testing.assert_allclose(q[ik], model.reference_pose[ik], atol=1e-9)  # back where it started


# ---- muscle paths -----------------------------------------------------------------------------------
def test_simm_spline_gives_opensims_knee_translation():
    """The SimmSpline evaluation of gait10dof18musc's knee translation against the tibia origins
    OpenSim computed at knee -120 .. 10 deg (10-deg steps, between the knots)."""
    from pinped.model.bicycle import Reference

    R = Reference(REFERENCE)
    tx, ty = R._translation
    with open(REFERENCE / "knee_kinematics_check.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["model"] == "gait10dof18musc"]
    assert len(rows) == 14
    q = np.radians([float(r["knee_angle_r_deg"]) for r in rows])
    np.testing.assert_allclose(tx(q), [float(r["tibia_origin_in_femur_x_m"]) for r in rows], atol=1e-8)
    np.testing.assert_allclose(ty(q), [float(r["tibia_origin_in_femur_y_m"]) for r in rows], atol=1e-8)
    assert np.max(np.abs(R.knee_shift(q))) > 0.02  # the centre moves by more than 2 cm over the range
    np.testing.assert_allclose(R.knee_shift(0.0), 0.0, atol=1e-15)  # 2D_gait's fixed centre at q = 0


def _check_paths(err, model, limit_l=3e-3, limit_r=5e-3):
    for name, e in err.items():
        assert e["length"].shape == (80,)
        rms_l = np.sqrt(np.mean(e["length"] ** 2))
        rms_r = np.sqrt(np.mean(e["arms"] ** 2, axis=0))
        assert rms_l <= limit_l, f"{name}: RMS length error {1e3 * rms_l:.2f} mm"
        assert np.all(rms_r <= limit_r), f"{name}: RMS moment-arm errors {1e3 * rms_r} mm"
        m = next(mm for mm in model.muscles if mm.name == name)
        if all(isinstance(p, FixedPoint) for p in m.points):
            assert np.max(np.abs(e["length"])) < 1e-7 and np.max(np.abs(e["arms"])) < 1e-7, name


def test_paths_against_opensim(gen, model):
    """Shipped model: RF, VAS, HAMS and BFsh against OpenSim's gait10dof18musc (the moving knee
    centre), RMS length error <= 3 mm and RMS moment arm (each of hip, knee, ankle) <= 2.5 mm; the
    other muscles against 2D_gait's (<= 3 mm / 5 mm; paths without moving or via points exact)."""
    g10 = gen.opensim_comparison(model, REFERENCE, opensim_model="gait10dof18musc")
    g2d = gen.opensim_comparison(model, REFERENCE)
    assert sorted(g2d) == sorted(g10) == sorted(f"{g}_r" for g in GROUPS)
    _check_paths({k: v for k, v in g10.items() if k[:-2] in MOVING_KNEE}, model, limit_r=2.5e-3)
    _check_paths({k: v for k, v in g2d.items() if k[:-2] not in MOVING_KNEE}, model)
    # the knee moment arms at deep flexion (knee -120 deg, 16 poses), where 2D_gait's are 5-6 mm
    with open(REFERENCE / "mtu_length_moment_arm_check.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["muscle"] == "vasti_r"]
    knee = np.array([float(r["knee_angle_r_deg"]) for r in rows if r["model"] == "gait10dof18musc"])
    deep = knee == -120
    assert deep.sum() == 16
    for name in ("RF_r", "VAS_r"):
        assert np.max(np.abs(g10[name]["arms"][deep, 1])) < 1e-3, name
    # and far from 2D_gait's there (5-6 mm moment arms): the fix changes what it should
    assert np.max(np.abs(g2d["VAS_r"]["arms"][:, 1])) > 0.01


def test_2d_gait_knee_paths_against_opensim(gen):
    """models/bicycle_rider_2dgait_knee.urdf (the fixed-knee paths): every muscle against OpenSim's
    2D_gait, RMS length error <= 3 mm and RMS moment-arm error <= 5 mm."""
    old = load_model(MODEL_2D_GAIT_KNEE)
    err = gen.opensim_comparison(old, REFERENCE)
    assert sorted(err) == sorted(f"{g}_r" for g in GROUPS)
    _check_paths(err, old)


def test_left_leg_mirrors_right(model):
    fun = path_function(model)
    rng = np.random.default_rng(11)
    nm = len(model.muscles) // 2
    for _ in range(3):
        h, k, a = rng.uniform([0, -2, -0.5], [1.5, 0, 0.4])
        l, R = (np.asarray(x) for x in fun(_q(model, hip_r=h, knee_r=k, ankle_r=a, hip_l=h, knee_l=k, ankle_l=a)))
        np.testing.assert_allclose(l[:nm], l[nm:], atol=1e-12)
        cr = [model.coordinate_index(c) for c in ("hip_r", "knee_r", "ankle_r")]
        cl = [model.coordinate_index(c) for c in ("hip_l", "knee_l", "ankle_l")]
        np.testing.assert_allclose(R[:nm][:, cr], R[nm:][:, cl], atol=1e-12)
        assert np.all(R[:nm][:, cl] == 0) and np.all(R[nm:][:, cr] == 0)


def _pinocchio_path(model, muscle, q):
    """Oracle for a path of fixed points: length and moment arms from Pinocchio frame placements
    and frame Jacobians (LOCAL_WORLD_ALIGNED, shifted to each point)."""
    pm, d = model.pin, model.pin.createData()
    pin.computeJointJacobians(pm, d, q)
    pin.updateFramePlacements(pm, d)
    P, J = [], []
    for p in muscle.points:
        fid = model.frame_id(p.link)
        M = d.oMf[fid]
        Jf = pin.getFrameJacobian(pm, d, fid, pin.LOCAL_WORLD_ALIGNED)
        r = M.rotation @ np.asarray(p.xyz)
        P.append(M.act(np.asarray(p.xyz)))
        J.append(Jf[:3] - pin.skew(r) @ Jf[3:])
    l, dl = 0.0, np.zeros(model.nq)
    for k in range(len(P) - 1):
        u = P[k + 1] - P[k]
        l += np.linalg.norm(u)
        dl += (u / np.linalg.norm(u)) @ (J[k + 1] - J[k])
    return l, -dl


def test_edited_model_moves_the_moment_arms(model):
    text = MODEL.read_text()
    old = '<pinped:point link="foot_r" xyz="0.06199190809 -0.02207122765 -0.02063641893"/>'  # TA_r insertion
    new = '<pinped:point link="foot_r" xyz="0.07199190809 -0.02207122765 -0.02063641893"/>'  # 1 cm anterior
    assert text.count(old) == 1
    gas = text[text.index('<pinped:muscle name="GAS_r"'):]
    gas = gas[: gas.index("</pinped:muscle>") + len("</pinped:muscle>")]
    edited = load_model(None, text=text.replace(old, new).replace(gas, ""))
    names = [m.name for m in model.muscles]
    enames = [m.name for m in edited.muscles]
    assert enames == [n for n in names if n != "GAS_r"]
    q = _q(model, crank=0.7)
    q, _ = solve_closure(model, q)
    l0, R0 = (np.asarray(x) for x in path_function(model)(q))
    l1, R1 = (np.asarray(x) for x in path_function(edited)(q))
    ia = model.coordinate_index("ankle_r")
    ta0, ta1 = names.index("TA_r"), enames.index("TA_r")
    ta_new = next(m for m in edited.muscles if m.name == "TA_r")
    ta_old = next(m for m in model.muscles if m.name == "TA_r")
    # both match the Pinocchio oracle, and the anterior insertion has a larger dorsiflexion arm
    for mdl, mus, l, R, i in ((model, ta_old, l0, R0, ta0), (edited, ta_new, l1, R1, ta1)):
        lo, Ro = _pinocchio_path(mdl, mus, q)
        assert l[i, 0] == pytest.approx(lo, abs=1e-12)
        np.testing.assert_allclose(R[i], Ro, atol=1e-12)
    assert R1[ta1, ia] > R0[ta0, ia] + 1e-3
    # everything else is unchanged
    keep = [names.index(n) for n in enames if n != "TA_r"]
    ekeep = [enames.index(n) for n in enames if n != "TA_r"]
    np.testing.assert_array_equal(R0[keep], R1[ekeep])
    np.testing.assert_array_equal(l0[keep], l1[ekeep])


def test_check_model_prints_the_muscle_table(model):
    from pinped.cli import app

    out = CliRunner().invoke(app(), ["check", "model", str(MODEL)])
    assert out.exit_code == 0, out.output
    assert "degrees of freedom: 3" in out.output
    lines = out.output.splitlines()
    head = next(i for i, s in enumerate(lines) if s.startswith("muscles (18)"))
    l, _ = path_function(model)(model.reference_pose)
    for i, m in enumerate(model.muscles):
        row = lines[head + 2 + i].split()
        assert row[0] == m.name and float(row[1]) == pytest.approx(m.f_max)
        assert float(row[4]) == pytest.approx(float(l[i]), abs=1e-4)


# ---- integration with the collocation NLP ------------------------------------------------------------
def _random_point(nlp, model, rng):
    lay = nlp.layout
    W = np.zeros((nlp.N, lay.size))
    W[:, lay.q] = model.reference_pose + rng.uniform(-0.1, 0.1, (nlp.N, model.nq))
    W[:, lay.v] = rng.uniform(-3, 3, (nlp.N, model.nq))
    W[:, lay.qdd] = rng.uniform(-10, 10, (nlp.N, model.nq))
    W[:, lay.f] = rng.uniform(-100, 100, (nlp.N, lay.nf))
    W[:, lay.a] = rng.uniform(0.05, 0.95, (nlp.N, lay.nm))
    W[:, lay.adot] = rng.uniform(-5, 5, (nlp.N, lay.nm))
    W[:, lay.u_muscle] = rng.uniform(0.05, 0.95, (nlp.N, lay.nm))
    return W.ravel()


def test_transcription_with_muscles_matches_fd(model):
    p = Problem(model, 1.0, 11)
    p.use_muscles()
    nlp = Transcription(p)
    assert nlp.nc == model.nq + 3 * model.n_closure + len(model.muscles)
    assert nlp.layout.nm == 18 and np.all(np.isfinite(nlp.constraints(_random_point(nlp, model, np.random.default_rng(0)))))

    p = Problem(model, 0.2, 3)
    p.use_muscles()
    p.add_goal(Effort(name="effort"))
    nlp = Transcription(p)
    rng = np.random.default_rng(12)
    x = _random_point(nlp, model, rng)
    assert_nlp_derivatives_match_fd(nlp, x, rng.standard_normal(nlp.m), what="with muscles")
