"""models/walker_2d.urdf: structure, generator, muscle paths and whole-body inverse dynamics (with
contact) against OpenSim, `pinped check model`, and the collocation NLP against finite differences."""
import csv
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from fd import assert_nlp_derivatives_match_fd
from pinped.goals import Effort
from pinped.model import load_model
from pinped.muscles.spec import FixedPoint
from pinped.problem import Problem
from pinped.transcription import Transcription

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "models" / "walker_2d.urdf"
REFERENCE = ROOT / "tests" / "data" / "reference"  # vendored, see its README.md
GROUPS = ("PSOAS", "RF", "VAS", "GMAX", "HAMS", "BFsh", "GAS", "SOL", "TA")


def _tool(name):
    sys.path.insert(0, str(ROOT / "tools"))
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def gen():
    return _tool("make_walker")


@pytest.fixture(scope="module")
def model():
    return load_model(MODEL)


def test_structure(model):
    assert sorted(model.coordinate_names) == sorted(
        ["pelvis_tx", "pelvis_ty", "pelvis_tilt", "lumbar"] + [f"{j}_{s}" for s in "rl" for j in ("hip", "knee", "ankle")])
    assert model.dof == 10 and not model.loops
    np.testing.assert_allclose(model.pin.gravity.linear, [0, -9.81, 0])
    assert [m.name for m in model.muscles] == [f"{g}_{s}" for s in "rl" for g in GROUPS]
    assert [c.name for c in model.contacts] == ["heel_r", "heel_l", "front_r", "front_l"]
    with open(REFERENCE / "segments.csv", newline="") as f:
        seg = [r for r in csv.DictReader(f) if r["model"] == "2D_gait" and "DERIVED" not in r["body"]]
    legs = sum(float(r["mass_kg"]) for r in seg if r["body"].endswith("_r"))
    total = sum(float(r["mass_kg"]) for r in seg if not r["body"].endswith("_r")) + 2 * legs
    assert sum(model.pin.inertias[i].mass for i in range(model.pin.njoints)) == pytest.approx(total, rel=1e-9)
    assert total == pytest.approx(62.0, abs=0.05)  # 2D_gait's total mass (reference README)
    lo, hi = model.pin.lowerPositionLimit, model.pin.upperPositionLimit
    i = model.coordinate_index("knee_r")
    assert (lo[i], hi[i]) == pytest.approx((-2.0944, 0.174533))


def test_generator_reproduces_the_file(gen):
    text = gen.urdf(gen.Reference(gen.DATA, knee=gen.KNEE), gen.contact_rows(gen.REFERENCE))
    assert text == MODEL.read_text()


def test_reference_pose_stands_on_the_floor(model):
    """Angles 0, the lowest spheres (front) at indentation 0, the heels above the floor."""
    from pinped.model.report import _indentation

    ind = {c.name: _indentation(model, c) for c in model.contacts}
    assert max(ind.values()) == pytest.approx(0.0, abs=1e-6)  # mm (10-digit numbers in the file)
    assert ind["heel_r"] < -1.0 and ind["heel_l"] < -1.0  # mm


def test_paths_against_opensim(gen, model):
    """Both legs: per muscle RMS length error <= 3 mm and RMS moment-arm error (hip, knee, ankle
    each) <= 5 mm on OpenSim's pose grid (right-leg values; the left leg mirrors it)."""
    err = gen.opensim_comparison(model, REFERENCE)
    assert sorted(err) == sorted(f"{g}_{s}" for g in GROUPS for s in "rl")
    for name, e in err.items():
        assert e["length"].shape == (80,)
        rms_l = np.sqrt(np.mean(e["length"] ** 2))
        rms_r = np.sqrt(np.mean(e["arms"] ** 2, axis=0))
        assert rms_l <= 3e-3, f"{name}: RMS length error {1e3 * rms_l:.2f} mm"
        assert np.all(rms_r <= 5e-3), f"{name}: RMS moment-arm errors {1e3 * rms_r} mm"
        m = next(mm for mm in model.muscles if mm.name == name)
        if all(isinstance(p, FixedPoint) for p in m.points):
            assert np.max(np.abs(e["length"])) < 1e-7 and np.max(np.abs(e["arms"])) < 1e-7, name


def test_inverse_dynamics_with_contact_against_opensim(model):
    """60 states with spheres 0-15 mm into the floor: OpenSim's InverseDynamicsSolver on the
    2D_gait skeleton (separate talus, calcn, toes) and spheres equals Pinocchio's RNEA minus the
    contact loads: within 1e-4 N (m) with OpenSim's sharp friction min, within 1% of the contact
    force with the shipped smooth one."""
    tool = _tool("compare_contact_opensim")
    err, force = tool.inverse_dynamics_errors(model, REFERENCE)
    assert err.shape == (60, 10) and np.median(force) > 100
    assert np.all(err.max(axis=1) <= 0.01 * force + 1e-4)  # (some samples leave the floor fast: no force)
    err, _ = tool.inverse_dynamics_errors(tool.sharp_walker(), REFERENCE)
    assert err.max() <= 1e-4, err.max()


def _deepest(model, q):
    """Largest indentation (m) of the model's spheres at q."""
    data = model.pin.createData()
    pin.framesForwardKinematics(model.pin, data, q)
    return max(c.radius - data.oMf[model.frame_id(c.link)].act(np.asarray(c.xyz))[1] for c in model.contacts)


def test_check_model_passes(model):
    from pinped.cli import _register, main

    _register()
    r = CliRunner().invoke(main, ["check", "model", "walker_2d.urdf"])
    assert r.exit_code == 0, r.output
    assert "degrees of freedom: 10" in r.output and "muscles (18)" in r.output
    lines = r.output.splitlines()
    head = next(i for i, s in enumerate(lines) if s.startswith("contact spheres (4)"))
    assert [lines[head + 2 + k].split()[0] for k in range(4)] == [c.name for c in model.contacts]
    r = CliRunner().invoke(main, ["models"])
    assert "walker_2d.urdf" in r.output


def test_transcription_with_muscles_and_contact_matches_fd(model):
    """3 nodes, muscles, a lumbar torque and the four contact loads: constraint Jacobian and
    Hessian of the Lagrangian against central differences."""
    p = Problem(model, 0.05, 3)
    p.use_muscles()
    p.add_torque("lumbar", -150, 150)
    p.add_goal(Effort(name="effort"))
    assert sorted(ld.name for ld in p.loads) == sorted(
        f"contact_{c}" for c in model.coordinate_names if c != "lumbar")
    nlp = Transcription(p)
    lay = nlp.layout
    rng = np.random.default_rng(23)
    W = np.zeros((nlp.N, lay.size))
    W[:, lay.q] = model.reference_pose + rng.uniform(-0.1, 0.1, (nlp.N, model.nq))
    iy = lay.q.start + model.coordinate_index("pelvis_ty")
    for k in range(nlp.N):  # the lowest sphere 3-8 mm into the floor
        W[k, iy] += _deepest(model, W[k, lay.q]) + rng.uniform(-0.008, -0.003)
    W[:, lay.v] = rng.uniform(-0.2, 0.2, (nlp.N, model.nq))
    W[:, lay.qdd] = rng.uniform(-10, 10, (nlp.N, model.nq))
    W[:, lay.a] = rng.uniform(0.05, 0.95, (nlp.N, lay.nm))
    W[:, lay.adot] = rng.uniform(-5, 5, (nlp.N, lay.nm))
    W[:, lay.u] = rng.uniform(0.05, 0.95, (nlp.N, lay.nt + lay.nm))
    x = W.ravel()
    g = np.asarray(p.load_function()(W[0], 0.0)).ravel()
    assert g[model.coordinate_index("pelvis_ty")] > 50  # the floor pushes
    # contact curvature has a length scale of 1/hertz_smoothing = 3 mm: a smaller step than the bicycle test
    assert_nlp_derivatives_match_fd(nlp, x, rng.standard_normal(nlp.m), h_hess=1e-6, what="with muscles and contact")
