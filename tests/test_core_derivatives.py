"""Every analytic derivative of the core against central finite differences (tests/fd.py)."""
import numpy as np
import pinocchio as pin
import pytest
import scipy.sparse as sp

from fd import assert_matches_fd
from pinped.model.kinematics import SymbolicKinematics, closure_function
from pinped.problems.simple_pedaling import constant_speed_guess, simple_pedaling
from pinped.solvers.saddle import SaddleSystem
from pinped.transcription import Transcription
from pinped.transcription.collocation import _sym_matrix, rnea_hessian

import casadi as ca


def test_symbolic_kinematics_matches_pinocchio(simple_model):
    m = simple_model
    q = ca.SX.sym("q", m.nq)
    kin = SymbolicKinematics(m, q)
    rng = np.random.default_rng(0)
    data = m.pin.createData()
    for _ in range(5):
        qv = rng.uniform(-2, 2, m.nq)
        pin.framesForwardKinematics(m.pin, data, qv)
        pin.computeJointJacobians(m.pin, data, qv)
        for link in ("crank", "thigh_r", "shank_l"):
            fid = m.frame_id(link)
            p = ca.Function("p", [q], [kin.point(link, [0.1, -0.2, 0.03]), ca.jacobian(kin.point(link, [0.1, -0.2, 0.03]), q)])
            pv, Jv = (np.asarray(a) for a in p(qv))
            M = data.oMf[fid]
            np.testing.assert_allclose(pv.ravel(), M.act(np.array([0.1, -0.2, 0.03])), atol=1e-12)
            # Pinocchio's frame Jacobian (LOCAL_WORLD_ALIGNED) at the point: linear part + omega x r
            Jf = pin.getFrameJacobian(m.pin, data, fid, pin.LOCAL_WORLD_ALIGNED)
            r = M.rotation @ np.array([0.1, -0.2, 0.03])
            Jpt = Jf[:3] - pin.skew(r) @ Jf[3:]
            np.testing.assert_allclose(Jv, Jpt, atol=1e-12)


def test_closure_jacobian_fd(simple_model):
    m = simple_model
    fun = closure_function(m)
    q = m.reference_pose + 0.1
    integ = lambda x, dx: pin.integrate(m.pin, x, dx)
    assert_matches_fd(np.asarray(fun(q)[1]), lambda x: np.asarray(fun(x)[0]).ravel(), q, integrate=integ,
                      what="closure Jacobian")


def test_rnea_jacobian_and_hessian_fd(simple_model):
    m = simple_model
    pm, data = m.pin, m.pin.createData()
    rng = np.random.default_rng(1)
    q, v, a = rng.normal(size=(3, m.nq))
    lam = rng.normal(size=m.nq)
    z = np.concatenate([q, v, a])
    n = m.nq

    def split(zz):
        return zz[:n], zz[n:2 * n], zz[2 * n:]

    def integ(zz, dz):
        qq, vv, aa = split(zz)
        return np.concatenate([pin.integrate(pm, qq, dz[:n]), vv + dz[n:2 * n], aa + dz[2 * n:]])

    dq, dv, M = pin.computeRNEADerivatives(pm, data, q, v, a)
    J = np.hstack([dq, dv, _sym_matrix(M)])
    assert_matches_fd(J, lambda zz: pin.rnea(pm, data, *split(zz)), z, integrate=integ, what="RNEA Jacobian")

    def grad(zz):
        d1, d2, MM = pin.computeRNEADerivatives(pm, data, *split(zz))
        return np.concatenate([lam @ d1, lam @ d2, lam @ _sym_matrix(MM)])

    H = rnea_hessian(pm, data, q, v, a, lam)
    err = assert_matches_fd(H, grad, z, h=1e-5, integrate=integ, what="RNEA Hessian")
    assert err < 1e-6


def test_rnea_hessian_fd_on_a_free_flyer_model():
    """Joints with nq != nv (the free flyer): the tangent-space differences and the v-v block by
    n calls at v = e_j (the Christoffel shortcut needs v = dq/dt). On a Lie group the q-q block of
    the tangent-space differences is not symmetric: rnea_hessian is its symmetric part."""
    pm = pin.buildSampleModelHumanoidRandom()
    pm.lowerPositionLimit[:7], pm.upperPositionLimit[:7] = -1.0, 1.0
    data, n = pm.createData(), pm.nv
    rng = np.random.default_rng(4)
    q = pin.randomConfiguration(pm)
    v, a, lam = rng.normal(size=(3, n))
    z = np.concatenate([q, v, a])

    def split(zz):
        return zz[:pm.nq], zz[pm.nq:pm.nq + n], zz[pm.nq + n:]

    def integ(zz, dz):
        qq, vv, aa = split(zz)
        return np.concatenate([pin.integrate(pm, qq, dz[:n]), vv + dz[n:2 * n], aa + dz[2 * n:]])

    def grad(zz):
        d1, d2, MM = pin.computeRNEADerivatives(pm, data, *split(zz))
        return np.concatenate([lam @ d1, lam @ d2, lam @ _sym_matrix(MM)])

    H = rnea_hessian(pm, data, q, v, a, lam)
    F = np.column_stack([(grad(integ(z, e)) - grad(integ(z, -e))) / 2e-5 for e in 1e-5 * np.eye(3 * n)])
    assert np.max(np.abs(H - 0.5 * (F + F.T))) < 1e-6 * max(1.0, np.max(np.abs(H)))


def test_christoffel_vv_block_equals_the_exact_one(simple_model):
    """On vector-valued joints the v-v block from dM/dq (Christoffel symbols) equals the exact
    lam . dtau/dv at (q, e_j)."""
    pm, data, n = simple_model.pin, simple_model.pin.createData(), simple_model.nq
    rng = np.random.default_rng(5)
    q, v, a, lam = rng.normal(size=(4, n))
    H = rnea_hessian(pm, data, q, v, a, lam)
    exact = np.array([lam @ pin.computeRNEADerivatives(pm, data, q, e, a)[1] for e in np.eye(n)])
    assert np.max(np.abs(H[n:2 * n, n:2 * n] - exact)) < 1e-7 * max(1.0, np.max(np.abs(exact)))


def test_symbolic_rnea_is_pinocchios(simple_model):
    """The CasADi inverse dynamics (dynamics='casadi') equal pinocchio.rnea, with armature too."""
    from pinped.transcription.rnea import symbolic_rnea

    m = simple_model
    q, v, a = (ca.SX.sym(s, m.nq) for s in "qva")
    f = ca.Function("tau", [q, v, a], [symbolic_rnea(m, q, v, a)])
    rng = np.random.default_rng(8)
    for _ in range(5):
        qq, vv, aa = rng.normal(size=(3, m.nq))
        np.testing.assert_allclose(np.asarray(f(qq, vv, aa)).ravel(), pin.rnea(m.pin, m.pin.createData(), qq, vv, aa),
                                   rtol=1e-12, atol=1e-11)


def _random_tree():
    """A Pinocchio tree (branches, added depth first as Pinocchio's algorithms require) of every
    vector-valued joint kind, rotated placements, random inertias and armature."""
    rng = np.random.default_rng(11)
    unit = lambda a: a / np.linalg.norm(a)  # noqa: E731
    pm = pin.Model()
    joints = [pin.JointModelRX(), pin.JointModelPY(), pin.JointModelRevoluteUnaligned(*unit(rng.normal(size=3))),
              pin.JointModelPrismaticUnaligned(*unit(rng.normal(size=3))), pin.JointModelRZ(), pin.JointModelRY()]
    for i, (parent, jm) in enumerate(zip([0, 1, 2, 1, 4, 0], joints)):
        jid = pm.addJoint(parent, jm, pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3)), f"j{i}")
        pm.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    pm.armature[:] = rng.random(pm.nv)
    return pm


def test_symbolic_rnea_and_christoffel_block_on_a_general_tree():
    from types import SimpleNamespace

    from pinped.transcription.rnea import symbolic_rnea

    pm = _random_tree()
    data, n = pm.createData(), pm.nv
    q, v, a = (ca.SX.sym(s, n) for s in "qva")
    tau_sym = symbolic_rnea(SimpleNamespace(pin=pm), q, v, a)
    f = ca.Function("tau", [q, v, a], [tau_sym])
    ls = ca.SX.sym("lam", n)
    hess = ca.Function("H", [q, v, a, ls], [ca.hessian(ca.dot(ls, tau_sym), ca.vertcat(q, v, a))[0]])
    rng = np.random.default_rng(12)
    for _ in range(3):
        qq, vv, aa, lam = rng.normal(size=(4, n))
        tau = pin.rnea(pm, data, qq, vv, aa)
        np.testing.assert_allclose(np.asarray(f(qq, vv, aa)).ravel(), tau, rtol=0, atol=1e-12 * np.max(np.abs(tau)))
        H = rnea_hessian(pm, data, qq, vv, aa, lam)
        Hx = np.asarray(hess(qq, vv, aa, lam))  # exact (CasADi AD of the symbolic dynamics)
        assert np.max(np.abs(H - Hx)) < 1e-7 * max(1.0, np.max(np.abs(Hx)))
        exact = np.array([lam @ pin.computeRNEADerivatives(pm, data, qq, e, aa)[1] for e in np.eye(n)])
        assert np.max(np.abs(H[n:2 * n, n:2 * n] - exact)) < 1e-7 * max(1.0, np.max(np.abs(exact)))


def test_pinocchio_and_casadi_dynamics_give_one_nlp():
    p = simple_pedaling(nodes=6)
    a, b = Transcription(p, dynamics="pinocchio"), Transcription(p, dynamics="casadi")
    x = constant_speed_guess(p) + 0.01 * np.random.default_rng(9).standard_normal(a.n)
    lam = np.random.default_rng(10).standard_normal(a.m)
    np.testing.assert_allclose(a.constraints(x), b.constraints(x), atol=1e-11)
    Ja, Jb = (sp.coo_matrix((t.jacobian(x), (t.jac_rows, t.jac_cols)), shape=(t.m, t.n)).toarray() for t in (a, b))
    np.testing.assert_allclose(Ja, Jb, atol=1e-11)
    Ha, Hb = (sp.coo_matrix((t.hessian(x, lam, 0.5), (t.hess_rows, t.hess_cols)), shape=(t.n, t.n)).toarray()
              for t in (a, b))
    np.testing.assert_allclose(Ha, Hb, atol=1e-7 * np.max(np.abs(Ha)))  # the FD error of rnea_hessians
    with pytest.raises(Exception, match="dynamics 'pinnochio'"):
        Transcription(p, dynamics="pinnochio")


def test_transcription_pickles_as_its_problem():
    import pickle

    p = simple_pedaling(nodes=5)
    a = Transcription(p, dynamics="casadi")
    b = pickle.loads(pickle.dumps(a))
    x = constant_speed_guess(p)
    assert b.dynamics == "casadi" and b.n == a.n
    np.testing.assert_array_equal(b.constraints(x), a.constraints(x))


def test_compiled_and_interpreted_callbacks_agree(monkeypatch, tmp_path):
    """The C-compiled CasADi functions give the interpreter's values (when a compiler is here);
    with PINPED_CODEGEN=0 or no compiler the interpreter is used, silently."""
    import collections

    from pinped.transcription import codegen, collocation

    monkeypatch.setenv("PINPED_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(collocation, "_NODE_FUNCTIONS", collections.OrderedDict())  # as a new process
    p = simple_pedaling(nodes=7)
    compiled = Transcription(p, codegen_option=True)
    monkeypatch.setenv(codegen.ENV, "0")
    interp = Transcription(p)
    assert not any(interp.codegen_info["compiled"].values())
    monkeypatch.delenv(codegen.ENV)
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    assert not any(Transcription(p).codegen_info["compiled"].values())
    monkeypatch.delenv("CC")
    if codegen.compiler():
        assert all(compiled.codegen_info["compiled"].values())
        again = Transcription(p, codegen_option="all").codegen_info  # this process's functions again
        assert again["reused"] == 5 and again["cache_hits"] == 0 and all(again["compiled"].values())
        collocation._NODE_FUNCTIONS.clear()  # a new process: the libraries from the disk cache
        assert Transcription(p, codegen_option="all").codegen_info["cache_hits"] == 5
    auto = Transcription(simple_pedaling(nodes=3)).codegen_info  # too little work per call to pay for gcc
    assert auto["mode"] == "auto" and not any(auto["compiled"].values())
    H = interp._ev["H"].f.find_function("H")
    assert not codegen.worth_compiling(H, 3) and codegen.worth_compiling(H, 301)
    assert codegen.mode("off") == "none" and codegen.mode(True) == "all" and codegen.mode(None) == "auto"
    x = constant_speed_guess(p) + 0.01 * np.random.default_rng(6).standard_normal(compiled.n)
    lam = np.random.default_rng(7).standard_normal(compiled.m)
    for name, args in (("objective", (x,)), ("gradient", (x,)), ("constraints", (x,)), ("jacobian", (x,)),
                       ("hessian", (x, lam, 0.3))):
        a, b = getattr(compiled, name)(*args), getattr(interp, name)(*args)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=name)


@pytest.fixture(scope="module", params=["pinocchio", "casadi"])
def small_nlp(request):
    """The NLP with the multibody residual from Pinocchio (FD Hessian) or from CasADi (exact)."""
    p = simple_pedaling(nodes=5)
    nlp = Transcription(p, dynamics=request.param)
    x = constant_speed_guess(p) + 0.01 * np.random.default_rng(0).standard_normal(nlp.n)
    return nlp, x


def test_cost_gradient_fd(small_nlp):
    nlp, x = small_nlp
    assert_matches_fd(nlp.gradient(x)[None, :], lambda z: nlp.objective(z), x, what="cost gradient")


def test_constraint_jacobian_fd(small_nlp):
    nlp, x = small_nlp
    J = sp.coo_matrix((nlp.jacobian(x), (nlp.jac_rows, nlp.jac_cols)), shape=(nlp.m, nlp.n)).toarray()
    assert_matches_fd(J, nlp.constraints, x, what="constraint Jacobian (dynamics, closures, defects)")


def test_lagrangian_hessian_fd(small_nlp):
    nlp, x = small_nlp
    lam = np.random.default_rng(2).standard_normal(nlp.m)
    H = sp.coo_matrix((nlp.hessian(x, lam, 0.7), (nlp.hess_rows, nlp.hess_cols)), shape=(nlp.n, nlp.n)).toarray()
    H = H + np.tril(H, -1).T

    def grad_lag(z):
        J = sp.coo_matrix((nlp.jacobian(z), (nlp.jac_rows, nlp.jac_cols)), shape=(nlp.m, nlp.n))
        return 0.7 * nlp.gradient(z) + J.T @ lam

    assert_matches_fd(H, grad_lag, x, h=1e-5, what="Hessian of the Lagrangian")


def test_saddle_gradient_and_newton_matrix_fd(small_nlp):
    """E (eq. 17) is the gradient of Lambda (eq. 14, r_z = 0); the Newton matrix (eq. 19, mu = 0,
    delta = 0) is dE/dX, and mu, delta enter only its diagonal."""
    nlp, x = small_nlp
    r_u = 2.0
    S = SaddleSystem(nlp, r_u)
    rng = np.random.default_rng(3)
    lz = rng.standard_normal(nlp.m)
    G = S.bs * (x[S.bk] - S.bb)
    # multipliers clearly on one side of each kink so the piecewise-smooth E is differentiable here
    lu = np.where(rng.random(S.p) < 0.5, -5.0 - 2 * np.abs(G) * r_u, 5.0 + 2 * np.abs(G) * r_u)
    X = np.concatenate([x, lz, lu])

    def Lam(XX):
        xx, l1, l2 = S.split(XX)
        c = nlp.constraints(xx)
        GG = S.bs * (xx[S.bk] - S.bb)
        return (nlp.objective(xx) + l1 @ c - l2 @ l2 / (2 * r_u)
                + np.sum(np.minimum(0.0, l2 + r_u * GG) ** 2) / (2 * r_u))

    def E(XX):
        return S.kkt_residual(XX, S.evaluate(XX[:S.n]))

    ev = S.evaluate(x)
    assert_matches_fd(E(X)[None, :], Lam, X, h=1e-5, what="E = grad Lambda")
    hv = nlp.hessian(x, lz, 1.0)
    active = S.active(X, ev)
    U = S.matrix(hv, ev, active)
    K = (U + sp.triu(U, 1).T).toarray()
    assert_matches_fd(K, E, X, h=1e-6, what="Newton matrix")
    U2 = S.matrix(hv, ev, active, mu=0.3, delta=0.7)
    D = (U2 + sp.triu(U2, 1).T).toarray() - K
    want = np.r_[np.full(S.n, 0.7), np.full(S.m, -0.3), np.where(active, -0.3, 0.0)]
    np.testing.assert_allclose(D, np.diag(want), atol=1e-15)
