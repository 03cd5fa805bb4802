"""solve(problem) -> Solution: transcription, initial guess, solver, packaging of the result."""
from __future__ import annotations

import time

import numpy as np

from . import links
from .errors import ProblemError, SolverError
from .guess import repair_closures, straight_line_guess
from .solution import Solution
from .transcription import Transcription
from .transcription.refine import consistent_node_rates, refine_multipliers
from .warmstart import WarmStart


def _initial_x(problem, nlp, initial_guess):
    if isinstance(initial_guess, WarmStart):
        initial_guess = initial_guess.x
    if initial_guess is None:
        return straight_line_guess(problem)
    if isinstance(initial_guess, Solution):
        from .warmstart import interpolate_solution

        return interpolate_solution(initial_guess, problem)
    x0 = np.asarray(initial_guess, float).ravel()
    if x0.shape != (nlp.n,):
        raise ProblemError(f"initial guess has {x0.size} values, the problem has {nlp.n} unknowns")
    return x0


def _initial_multipliers(nlp, guess):
    """(lam0, lam_bounds0) from a Solution given as the initial guess: its own on the same grid,
    carried over by :func:`~pinped.transcription.refine.refine_multipliers` from another node count
    of the same problem; (None, None) otherwise."""
    if isinstance(guess, WarmStart):
        return links.extend_multipliers(nlp, guess.lam, guess.x), guess.lam_bounds
    if not isinstance(guess, Solution) or guess.lam is None or len(guess.lam) == 0:
        return None, None
    N0 = guess.nodes
    if N0 == nlp.N:
        ok = len(guess.lam) == nlp.m and len(guess.lam_bounds) == len(nlp.bound_rows()[0])
        return (guess.lam, guess.lam_bounds) if ok else (None, None)
    nb = nlp.m - nlp.m_nodes - nlp.n_defects
    per = nlp.n_defects // (nlp.N - 1)
    n_bounds = len(nlp.bound_rows()[0]) // nlp.N * N0
    if N0 < 2 or len(guess.lam) != N0 * nlp.nc + (N0 - 1) * per + nb or len(guess.lam_bounds) != n_bounds:
        return None, None
    return refine_multipliers(nlp, N0, np.asarray(guess.lam, float), np.asarray(guess.lam_bounds, float))


def solve(problem, solver="newton", initial_guess=None, options=None, callback=None,
          should_stop=None, nlp=None) -> Solution:
    """Solve ``problem`` and return a :class:`Solution`.

    solver: ``"newton"`` (pinped's augmented-Lagrangian Newton method; ``options`` a
    :class:`~pinped.solvers.newton.NewtonOptions`) or ``"ipopt"`` (needs the ``ipopt`` extra).
    initial_guess: None (straight-line, kinematically consistent), a Solution (warm start,
    interpolated in time when the node count differs), a :class:`~pinped.warmstart.WarmStart` or a
    node-major array x0. The multipliers of a Solution or WarmStart start either solver (IPOPT:
    ``warm_start_init_point``).
    """
    from .options import check_options

    check_options(solver, options)
    t0 = time.perf_counter()
    nlp = links.apply(nlp or Transcription(problem))
    t_setup = time.perf_counter() - t0
    x0, closure_residual = repair_closures(problem, _initial_x(problem, nlp, initial_guess))
    if isinstance(initial_guess, Solution) and initial_guess.nodes != problem.nodes:
        x0 = consistent_node_rates(nlp, x0)  # the interpolated accelerations, forces, activation rates
    lam0, lamb0 = _initial_multipliers(nlp, initial_guess)
    if solver == "newton":
        from .solvers.newton import NewtonOptions, solve_newton

        res = solve_newton(nlp, x0, lam0, lamb0, options or NewtonOptions(), callback, should_stop)
    elif solver == "ipopt":
        from .solvers.ipopt import solve_ipopt

        warm = {} if lam0 is None or lamb0 is None else dict(lam0=lam0, lam_bounds0=lamb0)
        res = solve_ipopt(nlp, x0, options, callback, should_stop, **warm)
    else:
        raise SolverError(f"solver '{solver}': expected 'newton' or 'ipopt'")
    sol = package(problem, nlp, res, solver, time.perf_counter() - t0, t_setup)
    sol.extra["initial_closure_residual"] = closure_residual
    return sol


def package(problem, nlp, res, solver, wall, t_setup=0.0) -> Solution:
    """Build a Solution from a SolverResult."""
    lay = nlp.layout
    W = nlp.W(res.x).T  # (N, nw)
    finite = np.all(np.isfinite(res.x))
    obj = nlp.objective(res.x) if finite else float("nan")
    viol = nlp.max_violation(res.x) if finite else float("inf")
    sol = Solution(
        problem=problem.name, solver=solver, converged=bool(res.converged), status=res.status,
        nodes=problem.nodes, iterations=res.iterations, objective=obj, max_constraint_violation=viol,
        wall_time_s=wall, unknowns=nlp.n + nlp.m + len(nlp.bound_rows()[0]), primal_unknowns=nlp.n,
        residual_history=res.residual_history, time=nlp.times.copy(), q=W[:, lay.q], v=W[:, lay.v],
        qdd=W[:, lay.qdd], controls=W[:, lay.u], coordinate_names=list(problem.model.coordinate_names),
        control_names=[n[2:] for n in lay.names[lay.u]], x=res.x, lam=res.lam, lam_bounds=res.lam_bounds,
        activation=W[:, lay.a], excitation=W[:, lay.u_muscle], muscle_names=problem.muscle_names,
        goal_values=nlp.goal_values(res.x) if finite else {}, history=res.history,
        model_path=str(problem.model.path or ""))
    own = set(Solution.__dataclass_fields__)  # the solver's copies of them (unknowns, ...) stay out
    sol.extra.update({k: v for k, v in res.info.items() if k not in own})
    sol.extra["status_code"] = res.code.value
    sol.extra["setup_time_s"] = t_setup
    sol.extra["convergence_order"] = convergence_order(sol.residual_history)
    return sol


def convergence_order(history, start=1e-1, resolve=1e-7):
    """Order estimates log(|E_k+1| / |E_k|) / log(|E_k| / |E_k-1|) of the last (up to 3) steps of the
    terminal phase (the final run of decreasing |E|) with ``resolve`` <= |E_k| <= ``start``; None if
    there is no such step. The estimate does not depend on the units of E (|E_k+1| = C |E_k|^2 reads
    2 for any C; the simpler log|E_k+1| / log|E_k| reads 2 only for C = 1). A step from |E_k| <
    ``resolve`` = 1e-7 (the square root of the ~1e-14 rounding floor of |E|) cannot show order 2,
    since |E_k|^2 is below rounding, and is left out; a counted step that lands on the rounding floor
    (an exact last step, as on a QP) gives a lower bound of its order."""
    e = [float(v) for v in history]
    first = len(e) - 1
    while first > 0 and 0 < e[first] < e[first - 1]:
        first -= 1
    orders = [float(np.log(e[k + 1] / e[k]) / np.log(e[k] / e[k - 1])) for k in range(first + 1, len(e) - 1)
              if resolve <= e[k] <= start]
    return orders[-3:] if orders else None
