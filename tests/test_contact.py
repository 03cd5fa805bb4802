"""Contact spheres (<pinped:contact>, pinped.contact): the force against OpenSim's
SmoothSphereHalfSpaceForce, its derivatives against finite differences (alone and through the
transcription), the loads a Problem gets, and bad input."""
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fd import assert_matches_fd, assert_nlp_derivatives_match_fd
from pinped.model.contact import contact_function, smooth_min1
from pinped.errors import ModelError
from pinped.goals import Effort
from pinped.model import load_model
from pinped.problem import Problem
from pinped.transcription import Transcription

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "tests" / "data" / "reference"  # vendored, see its README.md


def _tool():
    spec = importlib.util.spec_from_file_location("compare_contact_opensim", ROOT / "tools" / "compare_contact_opensim.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


TOOL = _tool()
SPHERES = TOOL.spheres(REFERENCE)
one_body = TOOL.one_body


def _errors(extra=""):
    e = TOOL.contact_errors(extra, REFERENCE)
    np.testing.assert_allclose(e[:, 4], 0.0, atol=1e-12)  # the slides carry the force itself: J^T F = F
    return e[:, :4]


def test_force_matches_opensim_within_one_percent():
    """480 states (4 spheres x 8 indentations x 15 speed/angle combinations), OpenSim 4.6: force
    and torque about the body origin within 1% with pinped's smooth friction coefficient."""
    e = _errors()
    assert e.shape == (480, 4)
    assert np.max(e[:, 0]) <= 0.01 and np.max(e[:, 1]) <= 0.01, np.max(e[:, :2], axis=0)
    assert np.max(e[:, 0]) > 1e-4  # the smooth min deviates from OpenSim's sharp one at the kink
    assert np.sum(e[:, 3] > 100) > 150 and e[:, 3].max() > 1000  # the sample covers loaded contact
    assert e[e[:, 2] < 0, 3].max() < 60  # 2 mm above the floor the smoothed force is small


def test_sharp_friction_is_opensims_formula():
    e = _errors('friction_smoothing="0"')
    assert np.max(e[:, :2]) <= 1e-10


def test_smooth_min():
    x = np.linspace(0.0, 3.0, 301)
    got = np.array([float(smooth_min1(xx, 0.01)) for xx in x])
    assert np.max(np.abs(got - np.minimum(x, 1.0))) == pytest.approx(0.005, rel=1e-6)  # at x = 1
    assert float(smooth_min1(0.5, 0.0)) == 0.5 and float(smooth_min1(2.0, 0.0)) == 1.0


# ---- derivatives ------------------------------------------------------------------------------------
def test_contact_force_derivatives_match_fd():
    """d tau / d(q, v) of the contact load against central differences (q stepped with
    pin.integrate), in and near contact, slipping and sticking."""
    import casadi as ca

    model = load_model(None, text=one_body("front_r"))
    q, v = ca.SX.sym("q", 3), ca.SX.sym("v", 3)
    fun = contact_function(model)
    tau = fun(q, v)[2]
    jac = ca.Function("dtau", [q, v], [ca.jacobian(tau, ca.vertcat(q, v))])
    rng = np.random.default_rng(3)
    ix = [model.coordinate_index(c) for c in ("tx", "ty", "rz")]
    s = SPHERES["front_r"]
    loc, r, a = [float(t) for t in s["location_m"].split()], float(s["radius_m"]), 0.2
    for d, vx in ((0.0, 0.05), (0.004, 0.5), (-0.002, 0.0), (0.01, -1.0), (0.003, 0.2)):
        q0 = np.zeros(3)
        q0[ix] = [0.1, r - d - (np.sin(a) * loc[0] + np.cos(a) * loc[1]), a]  # indentation d
        v0 = rng.uniform(-0.3, 0.3, 3)
        v0[ix[0]] = vx
        x0 = np.r_[q0, v0]

        def f(x):
            return np.asarray(fun(x[:3], x[3:])[2]).ravel()

        def step(x, dx):
            return np.r_[pin.integrate(model.pin, x[:3], dx[:3]), x[3:] + dx[3:]]

        assert_matches_fd(np.asarray(jac(q0, v0)), f, x0, h=1e-7, integrate=step,
                          what=f"contact force Jacobian at indentation {d}")


def test_transcription_with_contact_matches_fd():
    """Constraint Jacobian and Hessian of the Lagrangian of a 3-node problem with a contact load
    against central differences of the NLP's own callbacks."""
    model = load_model(None, text=one_body("heel_r"))
    p = Problem(model, 0.1, 3)
    for c in model.coordinate_names:
        p.add_torque(c)
    p.add_goal(Effort(name="effort"))
    nlp = Transcription(p)
    lay = nlp.layout
    rng = np.random.default_rng(5)
    W = np.zeros((nlp.N, lay.size))
    iy = model.coordinate_index("ty")
    W[:, lay.q] = rng.uniform(-0.2, 0.2, (nlp.N, 3))
    W[:, lay.q.start + iy] = rng.uniform(0.005, 0.02, nlp.N)  # the heel sphere 0-10 mm into the floor
    W[:, lay.v] = rng.uniform(-0.5, 0.5, (nlp.N, 3))
    W[:, lay.qdd] = rng.uniform(-5, 5, (nlp.N, 3))
    W[:, lay.u] = rng.uniform(-50, 50, (nlp.N, lay.nt))
    x = W.ravel()
    c = nlp.constraints(x)
    assert np.all(np.isfinite(c))
    assert_nlp_derivatives_match_fd(nlp, x, rng.standard_normal(nlp.m), what="with contact")


# ---- the problem's loads ------------------------------------------------------------------------------
def test_problem_applies_contact_as_loads():
    model = load_model(None, text=one_body("heel_r"))
    p = Problem(model, 1.0, 5)
    assert sorted(ld.name for ld in p.loads) == ["contact_rz", "contact_tx", "contact_ty"]
    assert not Problem(model, 1.0, 5, contact=False).loads
    lay = p.layout
    w = np.zeros(lay.size)
    q0 = np.array([0.0, 0.0, 0.0])
    q0[model.coordinate_index("ty")] = 0.0  # sphere centre at y = location_y < radius: in contact
    w[lay.q] = q0
    g = np.asarray(p.load_function()(w, 0.0)).ravel()
    np.testing.assert_allclose(g, np.asarray(contact_function(model)(q0, np.zeros(3))[2]).ravel(), rtol=1e-12)
    assert g[model.coordinate_index("ty")] > 100  # pushed up


def test_check_model_notes_contact(tmp_path):
    from click.testing import CliRunner

    from pinped.cli import _register, main

    _register()
    f = tmp_path / "one.urdf"
    f.write_text(one_body("heel_r"))
    r = CliRunner().invoke(main, ["check", "model", str(f)])
    assert r.exit_code == 0, r.output
    assert "contact spheres (1)" in r.output and "heel_r" in r.output


@pytest.mark.parametrize("extra, msg", [
    ('radius="-1"', "radius: expected a positive"),
    ('colour="red"', "unknown attribute 'colour'"),
    ('normal="0 0 0"', "a zero vector"),
    ('dissipation="nan"', "dissipation: expected a non-negative finite number"),
])
def test_bad_contact_is_one_line_model_error(extra, msg):
    text = one_body("heel_r")
    if extra.startswith("radius"):
        text = text.replace(f'radius="{SPHERES["heel_r"]["radius_m"]}"', extra)
    elif extra.startswith("normal"):
        text = text.replace('normal="0 1 0"', extra)
    elif extra.startswith("dissipation"):
        text = text.replace(f'dissipation="{SPHERES["heel_r"]["dissipation"]}"', extra)
    else:
        text = text.replace("<pinped:contact ", f"<pinped:contact {extra} ")
    with pytest.raises(ModelError) as e:
        load_model(None, text=text)
    assert msg in str(e.value) and "<pinped:contact name='heel_r'>" in str(e.value)
    assert "\n" not in str(e.value)


def test_bad_contact_link_in_cli_exits_2(tmp_path):
    f = tmp_path / "bad.urdf"
    f.write_text(one_body("heel_r").replace('link="body" xyz', 'link="nolink" xyz'))
    r = subprocess.run([sys.executable, "-m", "pinped", "check", "model", str(f)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.startswith(f"pinped: error: {f}: <pinped:contact name='heel_r'>: link='nolink' names no link")
    assert len(r.stderr.strip().splitlines()) == 1
