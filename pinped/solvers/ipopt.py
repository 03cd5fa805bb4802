"""pinped's NLP through IPOPT (``cyipopt``, from the optional ``ipopt`` extra: ``cyipopt-wheels``,
IPOPT 3.14 with MUMPS), with the same callbacks as the Newton solver and the exact Hessian.

Sign conventions. IPOPT's Lagrangian is ``sigma f + lam.c - z_L.(x - x_L) - z_U.(x_U - x)`` with
``z_L, z_U >= 0``; pinped's is ``f + lam.c`` (so ``lam`` is IPOPT's ``mult_g`` unchanged) and its
bound multipliers follow :func:`pinped.solvers.newton.solve_newton`: ``lam_bounds <= 0``, one per row
of ``nlp.bound_rows()`` (lower-bound rows, then upper), ``lam_bounds = -z_L`` on lower rows and
``-z_U`` on upper rows.

Tolerances. The Newton solver stops when ``|E|_inf <= tol``, an absolute, unscaled bound on the
stationarity of the Lagrangian (units of grad f), on ``|c|_inf`` and on the bound complementarity.
IPOPT's ``tol`` bounds a *scaled* optimality error (divided by ``s_d >= 1`` when the multipliers are
large, on the gradient-scaled problem); its absolute, unscaled criteria are ``dual_inf_tol``
(stationarity), ``constr_viol_tol`` (``|c|_inf`` and bound violation) and ``compl_inf_tol``
(``z_i * slack_i``). IPOPT stops only when all four hold, so setting all four to pinped's ``tol``
is the comparable criterion: each of IPOPT's unscaled residuals is then below ``tol`` as well.
"""
from __future__ import annotations

import time

import numpy as np

from ..errors import SolverError
from .newton import NewtonOptions, SolverResult, Status

#: pinped's default |E|_inf tolerance (NewtonOptions.tol), used for IPOPT's four tolerances
DEFAULT_TOL = NewtonOptions.tol
#: IPOPT's ApplicationReturnStatus codes -> names (IpReturnCodes_inc.h)
STATUS_NAMES = {
    0: "Solve_Succeeded", 1: "Solved_To_Acceptable_Level", 2: "Infeasible_Problem_Detected",
    3: "Search_Direction_Becomes_Too_Small", 4: "Diverging_Iterates", 5: "User_Requested_Stop",
    6: "Feasible_Point_Found", -1: "Maximum_Iterations_Exceeded", -2: "Restoration_Failed",
    -3: "Error_In_Step_Computation", -4: "Maximum_CpuTime_Exceeded", -5: "Maximum_WallTime_Exceeded",
    -10: "Not_Enough_Degrees_Of_Freedom", -11: "Invalid_Problem_Definition", -12: "Invalid_Option",
    -13: "Invalid_Number_Detected", -100: "Unrecoverable_Exception", -101: "NonIpopt_Exception_Thrown",
    -102: "Insufficient_Memory", -199: "Internal_Error",
}
#: IPOPT's representation of an infinite bound (nlp_lower_bound_inf / nlp_upper_bound_inf: -+1e19)
_INF = 1e20


def require_cyipopt():
    try:
        import cyipopt
    except ImportError:
        raise SolverError("IPOPT is not installed: pip install 'pinped[ipopt]' (package cyipopt-wheels)") from None
    return cyipopt


def ipopt_options(options=None) -> dict:
    """The IPOPT options of a solve. ``options``: None, a dict of IPOPT options (given values win),
    or a :class:`NewtonOptions` (its ``tol`` and ``max_iter`` carry over). Defaults: MUMPS, exact
    Hessian, ``print_level`` 0, and ``tol = constr_viol_tol = dual_inf_tol = compl_inf_tol`` = the
    given ``tol`` (default :data:`DEFAULT_TOL`); see the module docstring."""
    if options is None:
        given = {}
    elif isinstance(options, NewtonOptions):
        given = {"tol": options.tol, "max_iter": options.max_iter}
    elif isinstance(options, dict):
        given = dict(options)
    else:
        raise SolverError(f"IPOPT options: expected a dict of IPOPT options or None, got {type(options).__name__}")
    tol = float(given.get("tol", DEFAULT_TOL))
    opts = {"tol": tol, "constr_viol_tol": tol, "dual_inf_tol": tol, "compl_inf_tol": tol,
            "linear_solver": "mumps", "hessian_approximation": "exact", "print_level": 0}
    opts.update(given)
    if opts["print_level"] == 0:
        opts.setdefault("sb", "yes")  # no banner
    return opts


#: the NLP's value callbacks (those both solvers call every iteration)
CALLBACKS = ("objective", "gradient", "constraints", "jacobian", "hessian")


class TimedNLP:
    """Proxy of an NLP that times its five value callbacks (:data:`CALLBACKS`): ``time_s[name]``
    (wall seconds, summed) and ``count[name]`` (calls); every other attribute is the NLP's. The one
    timing wrapper: :func:`solve_ipopt` solves through it, ``pinped bench solvers`` wraps the NLP
    of each solver's run in one."""

    def __init__(self, nlp):
        self.nlp = nlp
        self.time_s = dict.fromkeys(CALLBACKS, 0.0)
        self.count = dict.fromkeys(CALLBACKS, 0)

    @property
    def seconds(self) -> float:
        """Wall seconds inside all value callbacks."""
        return sum(self.time_s.values())

    def __getattr__(self, name):
        return getattr(self.nlp, name)

    def _timed(self, name, *args):
        t = time.perf_counter()
        out = getattr(self.nlp, name)(*args)
        self.time_s[name] += time.perf_counter() - t
        self.count[name] += 1
        return out

    def objective(self, x):
        return self._timed("objective", x)

    def gradient(self, x):
        return self._timed("gradient", x)

    def constraints(self, x):
        return self._timed("constraints", x)

    def jacobian(self, x):
        return self._timed("jacobian", x)

    def hessian(self, x, lam, sigma=1.0):
        return self._timed("hessian", x, lam, sigma)


class _Callbacks(TimedNLP):
    """cyipopt's problem object: the NLP's callbacks, timed, their sparsity patterns, and the
    per-iteration history."""

    def __init__(self, nlp, callback, t0, should_stop=None):
        super().__init__(nlp)
        self.callback, self.t0, self.should_stop = callback, t0, should_stop
        self.history = []

    def jacobianstructure(self):
        return self.nlp.jac_rows, self.nlp.jac_cols

    def hessianstructure(self):
        return self.nlp.hess_rows, self.nlp.hess_cols

    def intermediate(self, alg_mod, iter_count, obj_value, inf_pr, inf_du, mu, d_norm,
                     regularization_size, alpha_du, alpha_pr, ls_trials):
        rec = dict(iter=int(iter_count), E_inf=float(max(inf_pr, inf_du)), phi=float(obj_value),
                   step=float(alpha_pr), time_s=time.perf_counter() - self.t0, inf_pr=float(inf_pr),
                   inf_du=float(inf_du), mu=float(mu), restoration=bool(alg_mod))
        self.history.append(rec)
        if self.callback:
            self.callback(rec)
        return not (self.should_stop and self.should_stop())  # False stops IPOPT (Ctrl-C)


def solve_ipopt(nlp, x0, options=None, callback=None, should_stop=None, report_residual=True,
                lam0=None, lam_bounds0=None) -> SolverResult:
    """Solve ``nlp`` (a :class:`pinped.transcription.nlp.NLP`) with IPOPT from ``x0``.

    ``lam0`` (m,) and ``lam_bounds0`` (pinped's conventions, see the module docstring): initial
    multipliers, given together; IPOPT then starts from them (``warm_start_init_point yes`` unless
    ``options`` say otherwise; its barrier still starts at ``mu_init``). ``options``: see
    :func:`ipopt_options`. ``callback(record)`` after every IPOPT iteration with
    the history record (``should_stop()`` returning True stops IPOPT cleanly): iter, E_inf = max(inf_pr, inf_du) (IPOPT's unscaled constraint violation
    and scaled dual infeasibility), phi = f(x_k) (IPOPT's filter has no single merit value), step =
    alpha_pr, time_s, and IPOPT's inf_pr, inf_du, mu, restoration. ``info`` holds IPOPT's status code,
    the options used, the time and count of each NLP callback (IPOPT's calls only) and, with
    ``report_residual``, ``E_inf_newton``: pinped's |E|_inf (eq. 17, r_z = 0, r_u = 1) at IPOPT's
    final point and multipliers (one more evaluation of c, J and grad f, after ``wall_time_s``).
    """
    cyipopt = require_cyipopt()
    t0 = time.perf_counter()
    opts = ipopt_options(options)
    warm = lam0 is not None
    if warm != (lam_bounds0 is not None):
        raise SolverError("IPOPT warm start: give both lam0 and lam_bounds0, or neither")
    if warm:
        opts.setdefault("warm_start_init_point", "yes")
    cb = _Callbacks(nlp, callback, t0, should_stop)
    m = nlp.m
    prob = cyipopt.Problem(n=nlp.n, m=m, problem_obj=cb,
                           lb=np.where(np.isfinite(nlp.x_lb), nlp.x_lb, -_INF),
                           ub=np.where(np.isfinite(nlp.x_ub), nlp.x_ub, _INF),
                           cl=np.zeros(m), cu=np.zeros(m))
    for key, val in opts.items():
        try:
            prob.add_option(key, val)
        except TypeError:
            raise SolverError(f"IPOPT option '{key}' = {val!r}: not a valid IPOPT option or of the wrong type") from None
    k, _, _ = nlp.bound_rows()
    n_lo = int(np.sum(np.isfinite(nlp.x_lb)))
    start = {}
    if warm:
        lb0 = np.asarray(lam_bounds0, float)
        zl, zu = np.zeros(nlp.n), np.zeros(nlp.n)
        zl[k[:n_lo]], zu[k[n_lo:]] = -lb0[:n_lo], -lb0[n_lo:]
        start = dict(lagrange=np.asarray(lam0, float).copy(), zl=zl, zu=zu)
    _, out = prob.solve(np.asarray(x0, float).copy(), **start)
    wall = time.perf_counter() - t0
    code = int(out["status"])
    msg = out["status_msg"].decode() if isinstance(out["status_msg"], bytes) else str(out["status_msg"])
    lam_bounds = np.concatenate([-out["mult_x_L"][k[:n_lo]], -out["mult_x_U"][k[n_lo:]]])
    x, lam = np.asarray(out["x"], float), np.asarray(out["mult_g"], float)
    iters = cb.history[-1]["iter"] if cb.history else 0
    info = dict(ipopt_status=code, ipopt_status_name=STATUS_NAMES.get(code, "unknown"), ipopt_options=opts,
                callback_time_s=dict(cb.time_s), callback_count=dict(cb.count))
    if report_residual:
        info["E_inf_newton"] = newton_residual(nlp, x, lam, lam_bounds)
    status = f"IPOPT {STATUS_NAMES.get(code, 'status')} ({code}) after {iters} iterations: {msg}"
    result = Status.CONVERGED if code == 0 else Status.MAX_ITER if code == -1 else (
        Status.INTERRUPTED if code in (5, -4, -5) else Status.FAILED)
    return SolverResult(x, lam, lam_bounds, code == 0, status, iters, cb.history, wall, info, result)


def newton_residual(nlp, x, lam, lam_bounds) -> float:
    """pinped's |E|_inf (eq. 17 with r_z = 0, r_u = 1) at a primal-dual point; nan if not finite."""
    from .saddle import SaddleSystem

    X = np.concatenate([x, lam, lam_bounds])
    if not np.all(np.isfinite(X)):
        return float("nan")
    S = SaddleSystem(nlp, r_u=1.0)
    E = S.kkt_residual(X, S.evaluate(x, objective=False))
    return float(np.max(np.abs(E))) if len(E) else 0.0
