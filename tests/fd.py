"""The one finite-difference helper every derivative test uses.

Central differences in the tangent space: x (+) h e_i via ``integrate`` (default: plain addition;
pass ``lambda x, dx: pin.integrate(model, x, dx)`` for configurations). Error O(h^2) + O(eps/h); the
tolerance is tied to the step: ``tol = scale * (h**2 * 10 + 1e-16 / h) * 1e3`` by default.
"""
import numpy as np


def fd_jacobian(fun, x, h=1e-6, integrate=None):
    """(m, n) central-difference Jacobian of fun: R^n -> R^m at x (tangent-space steps)."""
    x = np.asarray(x, float)
    step = integrate or (lambda xx, dx: xx + dx)
    f0 = np.atleast_1d(np.asarray(fun(x), float))
    J = np.zeros((f0.size, x.size))
    e = np.zeros(x.size)
    for i in range(x.size):
        e[i] = h
        J[:, i] = (np.ravel(fun(step(x, e))) - np.ravel(fun(step(x, -e)))) / (2 * h)
        e[i] = 0.0
    return J


def step_tolerance(h, scale):
    """Absolute tolerance for comparing an analytic derivative of magnitude ``scale`` with
    central differences of step h (truncation ~h^2, rounding ~eps/h, with a safety factor)."""
    return 1e3 * max(scale, 1.0) * (10 * h ** 2 + 1e-16 / h)


def assert_matches_fd(analytic, fun, x, h=1e-6, integrate=None, tol=None, what="derivative"):
    """Assert an analytic Jacobian equals the central-difference one within the step tolerance."""
    A = np.atleast_2d(np.asarray(analytic, float))
    F = fd_jacobian(fun, x, h, integrate).reshape(A.shape)
    tol = step_tolerance(h, float(np.max(np.abs(A), initial=1.0))) if tol is None else tol
    err = float(np.max(np.abs(A - F), initial=0.0))
    assert err <= tol, f"{what}: max |analytic - FD| = {err:.3e} > tol {tol:.3e}"
    return err


def assert_nlp_derivatives_match_fd(nlp, x, lam, sigma=0.7, h_jac=1e-6, h_hess=1e-5, what="NLP"):
    """The NLP's constraint Jacobian and the Hessian of its Lagrangian sigma f + lam.c (lower
    triangle, mirrored) at x against central differences of its constraints and of the Lagrangian's
    gradient."""
    import scipy.sparse as sp

    J = sp.coo_matrix((nlp.jacobian(x), (nlp.jac_rows, nlp.jac_cols)), shape=(nlp.m, nlp.n)).toarray()
    assert_matches_fd(J, nlp.constraints, x, h=h_jac, what=f"constraint Jacobian, {what}")
    H = sp.coo_matrix((nlp.hessian(x, lam, sigma), (nlp.hess_rows, nlp.hess_cols)), shape=(nlp.n, nlp.n)).toarray()
    H = H + np.tril(H, -1).T

    def grad_lag(z):
        Jz = sp.coo_matrix((nlp.jacobian(z), (nlp.jac_rows, nlp.jac_cols)), shape=(nlp.m, nlp.n))
        return sigma * nlp.gradient(z) + Jz.T @ lam

    assert_matches_fd(H, grad_lag, x, h=h_hess, what=f"Hessian of the Lagrangian, {what}")
