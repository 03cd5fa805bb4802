"""The muscle library: Hill curves, eq. 26 assembly, activation dynamics (eq. 27-29), path
derivatives, and validation of the <pinped:muscle> elements."""
import csv
import dataclasses
import math
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from fd import assert_matches_fd
from pinped.errors import ModelError
from pinped.model import load_model
from pinped.model.functions import ModelFunctions
from pinped.model.functions import muscle_path_function as path_function
from pinped.model.kinematics import SymbolicKinematics
from pinped.muscles import curves
from pinped.muscles.dynamics import ACTIVATION_BLEND, activation_rate, muscle_torques, tendon_force

MODEL = Path(__file__).resolve().parent.parent / "models" / "bicycle_rider.urdf"
REFERENCE = Path(__file__).resolve().parent / "data" / "reference"  # vendored, see its README.md


@pytest.fixture(scope="module")
def model():
    return load_model(MODEL)


def _fun(expr_fn):
    """Scalar CasADi Function x -> (f, f', f'') of a curve."""
    x = ca.SX.sym("x")
    f = expr_fn(x)
    g = ca.gradient(f, x)
    return ca.Function("f", [x], [f, g, ca.gradient(g, x)])


# ---- Hill curves ---------------------------------------------------------------------------------
@pytest.mark.parametrize("curve,fn", [("active_force_length", curves.active_force_length),
                                      ("passive_force_length", curves.passive_force_length),
                                      ("force_velocity", curves.force_velocity)])
def test_curves_match_opensim_samples(curve, fn):
    with open(REFERENCE / "hill_curves_sampled.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f)
                if r["curve_family"].startswith("DeGrooteFregly2016Muscle") and r["curve"] == curve]
    x = np.array([float(r["x"]) for r in rows])
    y = np.array([float(r["y"]) for r in rows])
    assert len(x) > 30
    # the table has 8 decimals
    np.testing.assert_allclose(fn(x), y, atol=1e-8, rtol=0)
    F = _fun(fn)  # the symbolic path gives the same numbers
    np.testing.assert_allclose([float(F(xi)[0]) for xi in x[::7]], y[::7], atol=1e-8, rtol=0)


@pytest.mark.parametrize("fn", [curves.active_force_length, curves.passive_force_length, curves.force_velocity])
def test_curve_derivatives_fd(fn):
    F = _fun(fn)
    for x0 in (-0.7, -0.2, 0.3, 0.9, 1.3, 1.7) if fn is curves.force_velocity else (0.45, 0.8, 1.0, 1.25, 1.6):
        _, g, h = (float(v) for v in F(x0))
        assert_matches_fd([[g]], lambda z: float(F(z[0])[0]), np.array([x0]), what=f"{fn.__name__}' at {x0}")
        assert_matches_fd([[h]], lambda z: float(F(z[0])[1]), np.array([x0]), what=f"{fn.__name__}'' at {x0}")


# ---- eq. 26 assembly --------------------------------------------------------------------------------
def test_tendon_force_isometric_and_vmax(model):
    for m in model.muscles[:9]:
        ca_a = math.cos(m.pennation)
        l = m.l_slack + m.l_opt * ca_a  # fibre at l_opt: tendon direction component l_opt cos(alpha0)
        F_iso = float(ca.evalf(tendon_force(m, ca.SX(l), ca.SX(0.0), ca.SX(1.0))))
        assert F_iso == pytest.approx(m.f_max * (1.0 + curves.passive_force_length(1.0)) * ca_a, rel=1e-12)
        # shortening at v_max (fibre velocity -v_max l_opt): only the passive force remains
        F_v = float(ca.evalf(tendon_force(m, ca.SX(l), ca.SX(-m.v_max * m.l_opt / ca_a), ca.SX(1.0))))
        assert F_v == pytest.approx(m.f_max * curves.passive_force_length(1.0) * ca_a, rel=1e-9)
        F_pass = float(ca.evalf(tendon_force(m, ca.SX(l), ca.SX(0.0), ca.SX(0.0))))
        assert F_pass == pytest.approx(F_v, rel=1e-9)


def test_muscle_torques_are_moment_arm_times_force(model):
    """tau = R^T F with OpenSim's signs: VAS extends the knee (tau_knee > 0), HAMS extends the hip,
    TA dorsiflexes, SOL plantarflexes; one muscle active at a time, at rest (v = 0)."""
    f = ModelFunctions(model).muscle_torques
    q = model.reference_pose
    l, R = (np.asarray(x) for x in path_function(model)(q))
    names = [m.name for m in model.muscles]
    expect = {"VAS_r": ("knee_r", 1), "HAMS_r": ("hip_r", -1), "TA_r": ("ankle_r", 1), "SOL_r": ("ankle_r", -1),
              "PSOAS_l": ("hip_l", 1), "GMAX_l": ("hip_l", -1)}
    for name, (coord, sign) in expect.items():
        i = names.index(name)
        a = np.zeros(len(names))
        a[i] = 1.0
        passive = np.asarray(f(q, np.zeros(model.nq), np.zeros(len(names)))).ravel()
        tau = np.asarray(f(q, np.zeros(model.nq), a)).ravel() - passive
        F = float(ca.evalf(tendon_force(model.muscles[i], ca.SX(l[i, 0]), ca.SX(0.0), ca.SX(1.0))
                           - tendon_force(model.muscles[i], ca.SX(l[i, 0]), ca.SX(0.0), ca.SX(0.0))))
        assert F > 0
        np.testing.assert_allclose(tau, R[i] * F, rtol=1e-10, atol=1e-9)
        assert sign * tau[model.coordinate_index(coord)] > 0


def test_moment_arm_is_minus_dl_dq(model):
    fun = path_function(model)
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = model.reference_pose + rng.uniform(-0.3, 0.3, model.nq)
        R = np.asarray(fun(q)[1])
        assert R.shape == (len(model.muscles), model.nq)
        assert_matches_fd(-R, lambda z: np.asarray(fun(z)[0]).ravel(), q, what="-moment arms = dl/dq")


def test_path_second_derivatives_fd(model):
    q = ca.SX.sym("q", model.nq)
    l, R = path_function(model)(q)
    lam = np.random.default_rng(5).standard_normal(len(model.muscles))
    g = -R.T @ lam  # gradient of lam . l
    H = ca.Function("H", [q], [ca.hessian(ca.dot(lam, l), q)[0], g])
    q0 = model.reference_pose + 0.1
    assert_matches_fd(np.asarray(H(q0)[0]), lambda z: np.asarray(H(z)[1]).ravel(), q0, h=1e-5,
                      what="Hessian of lam . l")


def test_muscle_torque_derivatives_fd(model):
    n, nm = model.nq, len(model.muscles)
    q, v, a = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("a", nm)
    tau = muscle_torques(model, SymbolicKinematics(model, q), q, v, a)
    z = ca.vertcat(q, v, a)
    lam = np.random.default_rng(6).standard_normal(n)
    F = ca.Function("F", [z], [tau, ca.jacobian(tau, z), ca.gradient(ca.dot(lam, tau), z),
                               ca.hessian(ca.dot(lam, tau), z)[0]])
    rng = np.random.default_rng(7)
    z0 = np.concatenate([model.reference_pose + rng.uniform(-0.1, 0.1, n), rng.uniform(-2, 2, n),
                         rng.uniform(0.1, 0.9, nm)])
    out = [np.asarray(o) for o in F(z0)]
    assert_matches_fd(out[1], lambda zz: np.asarray(F(zz)[0]).ravel(), z0, what="d tau / d(q, v, a)")
    assert_matches_fd(out[3], lambda zz: np.asarray(F(zz)[2]).ravel(), z0, h=1e-5,
                      what="d2 (lam . tau) / d(q, v, a)2")
    # the compiled Function of ModelFunctions gives the same torques, built once per object; the
    # model itself holds no cache (frozen)
    fns = ModelFunctions(model)
    np.testing.assert_allclose(np.asarray(fns.muscle_torques(z0[:n], z0[n:2 * n], z0[2 * n:])).ravel(),
                               out[0].ravel(), rtol=1e-12, atol=1e-9)
    assert fns.muscle_torques is fns.muscle_torques
    assert not [k for k in vars(model) if k.startswith("_")]
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.muscles = ()


# ---- activation dynamics ----------------------------------------------------------------------------
def _eq27(m, u, a):
    c1, c2 = 1 / m.tau_rise - 1 / m.tau_fall, 1 / m.tau_fall
    return np.where(u >= a, (u - a) * (c1 * u + c2), (u - a) * c2)


def test_activation_blend_deviation_from_eq27(model):
    nm = len(model.muscles)
    u, a = ca.SX.sym("u", nm), ca.SX.sym("a", nm)
    f = ca.Function("f", [u, a], [activation_rate(model, u, a)])
    grid = np.linspace(0, 1, 201)
    U, A = (x.ravel() for x in np.meshgrid(grid, grid))
    m = model.muscles[0]
    got = np.array(f(np.tile(U, (nm, 1)), np.tile(A, (nm, 1))))[0]
    dev = np.abs(got - _eq27(m, U, A))
    c1 = 1 / m.tau_rise - 1 / m.tau_fall
    # |u - a| (1 - tanh(|u - a|/eps))/2 <= 0.13923 eps, times c1 u with u <= 1
    bound = 0.13923 * ACTIVATION_BLEND * c1
    assert dev.max() <= bound * (1 + 1e-3)
    assert dev.max() > 0.5 * bound  # the blend acts where expected (near u = a, large u)
    far = np.abs(U - A) > 5 * ACTIVATION_BLEND
    # beyond 5 eps the deviation decays as |u - a| (1 - tanh(|u - a|/eps))/2
    assert dev[far].max() <= c1 * 5 * ACTIVATION_BLEND * (1 - math.tanh(5.0)) / 2 * (1 + 1e-6)
    assert np.all(got[U == A] == 0.0)


def activation_trajectory_deviation(model, excitation, t_end=0.4):
    """max |a_blend(t) - a_eq27(t)| for one muscle driven by ``excitation(t)`` from a = 0.01."""
    from scipy.integrate import solve_ivp

    m = model.muscles[0]
    nm = len(model.muscles)
    u, a = ca.SX.sym("u", nm), ca.SX.sym("a", nm)
    f = ca.Function("f", [u, a], [activation_rate(model, u, a)[0]])
    tt = np.linspace(0, t_end, 2001)
    opts = dict(rtol=1e-10, atol=1e-12, max_step=1e-3, dense_output=True)
    blend = solve_ivp(lambda t, y: [float(f(np.full(nm, excitation(t)), np.full(nm, y[0])))], (0, t_end), [0.01], **opts)
    exact = solve_ivp(lambda t, y: _eq27(m, excitation(t), y), (0, t_end), [0.01], **opts)
    return float(np.max(np.abs(blend.sol(tt) - exact.sol(tt))))


def test_activation_blend_trajectories_follow_eq27(model):
    step = activation_trajectory_deviation(model, lambda t: 1.0 if t < 0.1 else 0.0)
    sine = activation_trajectory_deviation(model, lambda t: 0.5 + 0.5 * np.sin(6 * np.pi * t))
    assert 0 < step < 2e-3 and 0 < sine < 2e-3, (step, sine)


def test_activation_derivatives_fd(model):
    nm = len(model.muscles)
    u, a = ca.SX.sym("u", nm), ca.SX.sym("a", nm)
    z = ca.vertcat(u, a)
    r = activation_rate(model, u, a)
    lam = np.random.default_rng(8).standard_normal(nm)
    F = ca.Function("F", [z], [r, ca.jacobian(r, z), ca.gradient(ca.dot(lam, r), z), ca.hessian(ca.dot(lam, r), z)[0]])
    rng = np.random.default_rng(9)
    # include pairs close to u = a, where the blend bends
    a0 = rng.uniform(0.05, 0.95, nm)
    u0 = np.clip(a0 + rng.choice([-1, 1], nm) * rng.uniform(0, 3 * ACTIVATION_BLEND, nm), 0, 1)
    z0 = np.concatenate([u0, a0])
    out = [np.asarray(o) for o in F(z0)]
    assert_matches_fd(out[1], lambda zz: np.asarray(F(zz)[0]).ravel(), z0, h=1e-6, what="d adot / d(u, a)")
    assert_matches_fd(out[3], lambda zz: np.asarray(F(zz)[2]).ravel(), z0, h=1e-6, what="d2 (lam . adot)")


# ---- validation of the muscle elements ---------------------------------------------------------------
def _edit(text, old, new, count=1):
    assert old in text, old
    return text.replace(old, new, count)


@pytest.fixture(scope="module")
def urdf_text():
    return MODEL.read_text()


VAS = '<pinped:muscle name="VAS_r" f_max="5000"'


@pytest.mark.parametrize("old,new,expect", [
    (VAS, '<pinped:muscle name="VAS_r" f_max="-5000"', r"VAS_r.*f_max: expected a positive finite number, got '-5000'"),
    (VAS, '<pinped:muscle name="VAS_r" f_max="nan"', r"VAS_r.*f_max"),
    (VAS, '<pinped:muscle name="VAS_r" f_maxx="5000"', r"VAS_r.*unknown attribute 'f_maxx'"),
    ('name="SOL_r" f_max="5137"', 'name="SOL_r"', r"SOL_r.*missing attribute 'f_max'"),
    ('name="TA_r" f_max="3000" l_opt="0.09378991689" l_slack="0.2134199129" pennation="0.08726646"',
     'name="TA_r" f_max="3000" l_opt="0.09378991689" l_slack="0.2134199129" pennation="1.6"',
     r"TA_r.*pennation: expected an angle in \[0, pi/2\)"),
    ('<pinped:point link="shank_r" xyz="-0.00232016', '<pinped:point link="tibia_r" xyz="-0.00232016',
     r"SOL_r.*link='tibia_r' names no link"),
    ('<pinped:point link="shank_r" xyz="-0.00232016 -0.1482 0.0068638"/>', '',
     r"SOL_r.*needs at least 2 path points, has 1"),
    ('coordinate="knee_r" range="-inf -1.45997"', 'coordinate="knee_x" range="-inf -1.45997"',
     r"RF_r.*coordinate='knee_x' names no coordinate"),
    ('range="-inf -1.45997"', 'range="-1 -1.45997"', r"RF_r.*range: need lower < upper"),
    ('range="-inf -1.45997" width="0.1"', 'range="-inf -1.45997" width="0"', r"RF_r.*width: expected a positive"),
    ('<pinped:point link="shank_r" xyz="-0.00232016 -0.1482 0.0068638"/>',
     '<pinped:via link="shank_r" xyz="-0.00232016 -0.1482 0.0068638" coordinate="knee_r" range="-1 0" width="0.1"/>',
     r"SOL_r.*cannot be the first or last point"),
    ('name="TA_l"', 'name="TA_r"', r"two <pinped:muscle> elements are named 'TA_r'"),
    ('<pinped:point link="shank_r" xyz="-0.00232016 -0.1482 0.0068638"/>',
     '<pinped:pointt link="shank_r" xyz="-0.00232016 -0.1482 0.0068638"/>', r"SOL_r.*unknown child <pointt>"),
    ('<pinped:point link="shank_r" xyz="-0.00232016 -0.1482 0.0068638"/>',
     '<pinped:point link="shank_r" xyz="-0.00232016 -0.1482"/>', r"SOL_r.*xyz: expected 3 finite numbers"),
])
def test_invalid_muscles_are_reported(urdf_text, old, new, expect):
    with pytest.raises(ModelError) as err:
        load_model(None, text=_edit(urdf_text, old, new))
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("<model>:")
    assert re.search(expect, msg), msg


def test_drawn_via_point_leaves_the_path_smoothly(model):
    from pinped.muscles.path import path_points

    q = ca.SX.sym("q", model.nq)
    kin = SymbolicKinematics(model, q)
    rf = next(m for m in model.muscles if m.name == "RF_r")
    f = ca.Function("p", [q], [ca.horzcat(*path_points(kin, rf)), ca.horzcat(*[kin.point(p.link, p.xyz) for p in rf.points[:2]])])
    ik = model.coordinate_index("knee_r")
    for knee, on in ((0.0, False), (-2.0, True)):  # switch at -1.46 rad, width 0.1
        qq = model.reference_pose.copy()
        qq[ik] = knee
        P, fixed = (np.asarray(x) for x in f(qq))
        mid = 0.5 * (P[:, 0] + P[:, 2])
        np.testing.assert_allclose(P[:, 1], fixed[:, 1] if on else mid, atol=1e-2 * np.linalg.norm(fixed[:, 1] - mid))
