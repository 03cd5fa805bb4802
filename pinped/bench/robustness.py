"""``pinped bench robustness``: convergence from poor initial guesses, pinped's Newton solver against
IPOPT on the same NLP.

Problems (:data:`CASES`; node counts of the full run, ``--quick`` in brackets):

- ``di-transfer``: double integrator (``models/double_integrator.urdf``), rest to rest 0 -> 1 m in
  1 s, minimum effort, no bounds (a QP; continuous optimum J* = 12 N^2 s), 51 [11] nodes;
- ``di-bounded``: the same with |u| <= 5 N, active at both ends (bang-bang would reach 1.25 m), 51 [11];
- ``pendulum-swingup``: :mod:`pinped.problems.swingup` (plain URDF, no joint damping), 51 [21];
- ``reaching``: :mod:`pinped.problems.reaching` (joint and torque bounds, no joint damping), 51 [21];
- ``pendulum-swingup-simpson``, ``reaching-simpson``: the same with the cost by Simpson's rule (eq. 9);
- ``simple-pedaling``: :func:`pinped.problems.simple_pedaling.simple_pedaling`, 51 [21];
- ``muscle-pedaling``: :func:`muscle_pedaling`, one crank cycle with 18 muscles, 21 [11];
- ``pedaling``, ``pedaling-26``, ``pedaling-51``: :func:`pinped.problems.pedaling.build` with
  ``periodic=True`` (one crank cycle, eq. 30 cost, crank load), default guess
  ``kinematic_pedaling_guess`` (the continuation's own starting point), 21, 26, 51 [11];
- ``pedaling-tiled``: the default pedaling problem (two cycles, steady state), 201 [51] nodes, from
  one guess only, ``tiled-cycle``: the continuation's warm start of the final solve (the one-cycle
  solution tiled over the two cycles, made feasible where the copies meet), its multipliers
  included; IPOPT then starts with ``pinped.pipeline.ipopt_warm_start`` (small barrier and pushes).

Initial guesses (:data:`GUESSES`): ``straight-line`` (:func:`pinped.guess.straight_line_guess`),
``zeros`` (x = 0), ``perturbed-1%``, ``-10%``, ``-100%`` (the reference solution plus s * xi * scale_j,
s = 0.01, 0.1, 1, xi ~ N(0, 1) from one fixed seed (the same direction at the three sizes), scale_j
the largest |value| of node variable j over the reference trajectory (at least 1e-3), then clipped
to the bounds; :func:`pinped.api.solve` then repairs the loop closures of every guess; a guess
whose independent coordinates are out of the workspace (legs out of reach) is projected with
``repair_closures(..., move_independent=True)`` and the status says so; one that cannot be
repaired even so goes to the solvers unrepaired), ``coarse-grid`` (the reference solution of the
same problem at (nodes - 1) / 2 + 1 nodes, interpolated in time). Multipliers start at 0 in every run
but ``pedaling-tiled``'s.

Reference solution of a problem: the lowest-objective converged, non-saddle solution of pinped
(default options) and IPOPT from the problem's default guess (the straight line, or the
constant-speed guess of the pedaling problems); its objective is ``reference_objective``.

Solvers (:data:`SOLVERS`): ``pinped`` (:class:`~pinped.solvers.newton.NewtonOptions` defaults:
globalization "filter", saddle check on), ``pinped-no-saddle-check`` (``check_inertia=False``),
``pinped-none`` (``globalization="none"``: the paper's step and |E|^2 line search only) and
``ipopt`` (:mod:`pinped.solvers.ipopt`, MUMPS, exact Hessian, its four tolerances = 1e-9). Caps,
the same for every solver: :data:`MAX_ITER` iterations, and a wall-time cap per run only as a safety
net (:data:`FULL_CAP_S`, ``--quick`` :data:`QUICK_CAP_S`; pinped stops through ``should_stop``, IPOPT
by ``max_wall_time``). The printed targets: pinped converges on every row IPOPT converges on, and the
geometric mean of wall(IPOPT)/wall(pinped) over the rows both converge on, overall and per problem
(:func:`targets`).

Columns of ``DIR/robustness.csv``: :data:`CSV_COLUMNS`. ``converged``: the solver's own test
(pinped: |E|_inf <= 1e-9 at a point that passed the saddle check when on; IPOPT: Solve_Succeeded).
``same_optimum``: a converged run whose objective is within 1e-6 relative of the best converged,
non-saddle objective of that problem (over all runs and the reference solves). ``saddle``: the
Newton matrix at the final point lacks the inertia of a minimum (reduced Hessian not positive
definite; :func:`saddle_check`, the solver's own sparse check, for every solver's final point);
empty for runs that did not stop at a stationary point. ``convergence_order``: the last of :func:`pinped.api.convergence_order` of the
residual history (IPOPT's history is max(inf_pr, inf_du), not pinped's |E|), converged runs only;
steps from |E| < 1e-7 are left out of it (they cannot show order 2 above rounding), and an exact
last step (on the QPs, down to the rounding floor) counts as the lower bound it gives;
``residual_tail``: the last four residuals.
"""
from __future__ import annotations

import csv
import io
import time
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import InputError, ProblemError

#: wall-time cap per run (s): full suite, --quick. A safety net only: the outcome of a run is decided
#: by the iteration cap, so that a loaded machine does not change who converged
FULL_CAP_S, QUICK_CAP_S = 900.0, 120.0
#: iteration cap of every solver
MAX_ITER = 1000
#: relative objective distance within which two optima count as the same
SAME_OPTIMUM_RTOL = 1e-6
PERTURBATION_SEED = 10
PERTURBATIONS = {"perturbed-1%": 0.01, "perturbed-10%": 0.1, "perturbed-100%": 1.0}
GUESSES = ("straight-line", "zeros", *PERTURBATIONS, "coarse-grid")
SOLVERS = ("pinped", "pinped-no-saddle-check", "pinped-none", "ipopt")
CSV_COLUMNS = ("problem", "nodes", "guess", "solver", "converged", "iterations", "wall_s", "objective",
               "reference_objective", "same_optimum", "saddle", "convergence_order", "capped", "steps",
               "E_inf_pinped", "max_constraint_violation", "residual_tail", "status")


# --- problems ---------------------------------------------------------------------------------

def double_integrator(nodes, force_bound=np.inf):
    """Rest-to-rest transfer 0 -> 1 m in 1 s of a 1 kg mass, minimum effort, |u| <= force_bound N."""
    from .. import goals
    from ..model import load_model
    from ..problem import Problem
    from ..problems import model_path

    p = Problem(load_model(model_path("double_integrator.urdf")), 1.0, nodes,
                name="di-bounded" if np.isfinite(force_bound) else "di-transfer")
    p.add_torque("slider", -force_bound, force_bound)
    p.add_goal(goals.Effort())
    for name, start, end in (("q:slider", 0.0, 1.0), ("v:slider", 0.0, 0.0)):
        p.initial(name, start)
        p.final(name, end)
    return p


#: muscle-pedaling: target cadence (rad/s), crank torque bound (N m)
MUSCLE_OMEGA, MUSCLE_TORQUE_BOUND = 2 * np.pi, 20.0


def muscle_pedaling(nodes):
    """One crank cycle (1 s at 60 rpm) of ``models/bicycle_rider.urdf`` driven by its 18 muscles
    (excitations in [0, 1]) and a crank torque in [-20, 20] N m: minimize the integral of
    (crank speed - 2 pi)^2 + sum u_muscle^2 + tau_crank^2 (the torque costs more than the muscles,
    so the muscles do the work); crank angle and speed fixed at t = 0, activations periodic."""
    from .. import goals
    from ..model import load_model
    from ..problem import Problem
    from ..problems import model_path

    p = Problem(load_model(model_path("bicycle_rider.urdf")), 2 * np.pi / MUSCLE_OMEGA, nodes,
                name="muscle-pedaling")
    p.use_muscles()
    p.add_torque("crank", -MUSCLE_TORQUE_BOUND, MUSCLE_TORQUE_BOUND)
    p.add_goal(goals.TargetSpeed("crank", MUSCLE_OMEGA, name="crank_speed"))
    p.add_goal(goals.Effort(p.muscle_names, name="excitation"))
    p.add_goal(goals.Effort(["tau_crank"], name="crank_torque"))
    p.initial("q:crank", 0.0)
    p.initial("v:crank", MUSCLE_OMEGA)
    p.periodic([f"a:{m}" for m in p.muscle_names])
    return p


def constant_cadence_guess(problem):
    """Crank at 2 pi rad/s, the other independent coordinates at the reference pose, the rest by
    :func:`pinped.guess.kinematic_guess` (closures, inverse dynamics, activations 0.05)."""
    from ..guess import kinematic_guess

    m = problem.model
    t = problem.times
    q = np.column_stack([MUSCLE_OMEGA * t if m.coordinate_names[i] == "crank" else np.full(len(t), m.reference_pose[i])
                         for i in m.independent])
    return kinematic_guess(problem, q)


def _pedaling(nodes):
    from ..problems.pedaling import build

    return build(nodes=nodes, periodic=True)


def _pedaling_guess(problem):
    from ..problems.pedaling_guess import kinematic_pedaling_guess

    return kinematic_pedaling_guess(problem)


def _simple_pedaling(nodes):
    from ..problems.simple_pedaling import simple_pedaling

    return simple_pedaling(nodes=nodes)


def _simple_guess(problem):
    from ..problems.simple_pedaling import constant_speed_guess

    return constant_speed_guess(problem)


def _simpson(build):
    """``build`` with the cost integrated by Simpson's rule (eq. 9) instead of the trapezoid."""
    def built(nodes):
        problem = build(nodes)
        problem.quadrature = "simpson"
        problem.name += "-simpson"
        return problem
    return built


def _swingup(nodes):
    from ..problems.swingup import build

    return build(nodes)


def _reaching(nodes):
    from ..problems.reaching import build

    return build(nodes)


def _pedaling_cycles(nodes):
    from ..problems.pedaling import build

    return build(nodes=nodes)  # the default problem: two cycles, steady state


def _tiled_guess(problem):
    """The continuation's warm start of the final solve (:mod:`pinped.problems.pedaling_continuation`,
    Newton in every step): the one-cycle solution tiled over the cycles with its multipliers, made
    feasible where the copies meet."""
    from ..problems.pedaling_continuation import continuation

    return continuation(problem)


@dataclass
class Case:
    """A suite problem: ``build(nodes) -> Problem``; ``guess(problem) -> x0`` (or a
    :class:`~pinped.warmstart.WarmStart`) the default guess of the reference solve (None: the
    straight line); ``guesses``: the guess names this problem runs (None: the suite's)."""

    name: str
    build: Callable
    nodes: int
    quick_nodes: int
    guess: Callable | None = None
    guesses: tuple | None = None


CASES = {c.name: c for c in (
    Case("di-transfer", double_integrator, 51, 11),
    Case("di-bounded", lambda n: double_integrator(n, 5.0), 51, 11),
    Case("pendulum-swingup", _swingup, 51, 21),
    Case("pendulum-swingup-simpson", _simpson(_swingup), 51, 21),
    Case("reaching", _reaching, 51, 21),
    Case("reaching-simpson", _simpson(_reaching), 51, 21),
    Case("simple-pedaling", _simple_pedaling, 51, 21, _simple_guess),
    Case("muscle-pedaling", muscle_pedaling, 21, 11, constant_cadence_guess),
    Case("pedaling", _pedaling, 21, 11, _pedaling_guess),
    Case("pedaling-26", _pedaling, 26, 11, _pedaling_guess),
    Case("pedaling-51", _pedaling, 51, 11, _pedaling_guess),
    Case("pedaling-tiled", _pedaling_cycles, 201, 51, _tiled_guess, guesses=("tiled-cycle",)),
)}


# --- runs -------------------------------------------------------------------------------------

def run(problem, nlp, x0, solver, cap_s):
    """One capped solve from the node-major x0 (multipliers 0) or a WarmStart (its multipliers);
    returns the Solution."""
    from ..api import solve
    from ..guess import repair_closures
    from ..solvers.newton import NewtonOptions

    if solver == "ipopt":
        from ..pipeline import ipopt_warm_start

        opts = {"max_iter": MAX_ITER, "max_wall_time": float(cap_s), **ipopt_warm_start(x0)}
        stop = None
    else:
        kw = {"pinped-no-saddle-check": dict(check_inertia=False), "pinped-none": dict(globalization="none")}
        opts = NewtonOptions(verbose=False, max_iter=MAX_ITER, **kw.get(solver, {}))
        t0 = time.perf_counter()

        def stop():
            return time.perf_counter() - t0 > cap_s
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # overflow in trial points the line search rejects
        name = "ipopt" if solver == "ipopt" else "newton"
        try:
            return solve(problem, solver=name, initial_guess=x0, options=opts, should_stop=stop, nlp=nlp)
        except ProblemError as e:  # independent coordinates out of the workspace
            why = str(e)
        try:  # the nearest consistent guess, every coordinate moved (the same for both solvers)
            x1, _ = repair_closures(problem, x0, move_independent=True)
        except ProblemError as e:  # cannot be repaired at all: run it as it is
            return _unrepaired(problem, nlp, x0, solver, opts, stop, f"{why}; {e}")
        sol = solve(problem, solver=name, initial_guess=x1, options=opts, should_stop=stop, nlp=nlp)
        sol.status = f"{sol.status} [guess projected, independent coordinates moved]"
        return sol


def _unrepaired(problem, nlp, x0, solver, opts, stop, why):
    """The run of a guess whose loop closures :func:`pinped.api.solve` cannot repair: the solver
    gets x0 unchanged (what both solvers accept); the status says so."""
    from ..api import package

    t0 = time.perf_counter()
    if solver == "ipopt":
        from ..solvers.ipopt import solve_ipopt

        res = solve_ipopt(nlp, x0, opts, None, stop)
    else:
        from ..solvers.newton import solve_newton

        res = solve_newton(nlp, x0, options=opts, should_stop=stop)
    res.status = f"{res.status} [guess not repaired: {why}]"
    return package(problem, nlp, res, solver, time.perf_counter() - t0)


def final_residual(nlp, sol):
    """pinped's |E|_inf (r_z = 0, r_u = 1) at the final primal-dual point of ``sol`` (nan if not finite)."""
    from ..solvers.ipopt import newton_residual

    return newton_residual(nlp, sol.x, sol.lam, sol.lam_bounds)


def saddle_check(nlp, sol):
    """The solver's saddle check (:func:`pinped.solvers.newton.saddle_check`: inertia of the Newton
    matrix from its symmetric factorization) at the final primal-dual point of ``sol``: True at a
    saddle, False at a minimum, None when x is not finite or the check failed."""
    from ..solvers.newton import saddle_check as check

    if not all(np.all(np.isfinite(z)) for z in (sol.x, sol.lam, sol.lam_bounds)):
        return None
    with np.errstate(all="ignore"):
        out = check(nlp, sol.x, sol.lam, sol.lam_bounds)
    return None if out["inertia"] is None else bool(out["saddle"])


def row_of(case_name, problem, nlp, guess, solver, sol):
    """A CSV row (dict) of one run; same_optimum and reference_objective are filled in later."""
    from ..api import convergence_order

    saddle = ""
    code = sol.extra.get("status_code")
    if sol.converged or code == "saddle point":  # a stationary point: minimum or saddle?
        found = sol.extra.get("saddle")
        found = saddle_check(nlp, sol) if found is None else found
        saddle = "" if found is None else bool(found)
    orders = convergence_order(sol.residual_history) if sol.converged else None
    steps = sol.extra.get("steps")
    capped = code in ("interrupted", "maximum iterations")
    return dict(problem=case_name, nodes=problem.nodes, guess=guess, solver=solver, converged=bool(sol.converged),
                iterations=int(sol.iterations), wall_s=float(sol.wall_time_s), objective=float(sol.objective),
                reference_objective=float("nan"), same_optimum=False, saddle=saddle,
                convergence_order=orders[-1] if orders else "", capped=capped,
                steps=" ".join(f"{k}={v}" for k, v in steps.items()) if steps else "",
                E_inf_pinped=final_residual(nlp, sol), max_constraint_violation=float(sol.max_constraint_violation),
                residual_tail=" ".join(f"{e:.1e}" for e in sol.residual_history[-4:]), status=sol.status)


def _best(pairs):
    """The lowest-objective (row, Solution) among converged, non-saddle ones, else None."""
    ok = [(r, s) for r, s in pairs if r["converged"] and r["saddle"] is not True and np.isfinite(r["objective"])]
    return min(ok, key=lambda rs: rs[0]["objective"]) if ok else None


def _residual_key(pair):
    e = pair[0]["E_inf_pinped"]
    return e if np.isfinite(e) else np.inf


def reference_solve(case, nodes, cap_s, echo=None, solvers=("pinped", "ipopt")):
    """Solve ``case`` at ``nodes`` from its default guess with ``solvers``. Returns (problem, nlp,
    x_default, best (row, Solution) or None, the (row, Solution) pairs of all runs)."""
    from ..guess import straight_line_guess
    from ..transcription import Transcription

    problem = case.build(nodes)
    nlp = Transcription(problem)
    x0 = (case.guess or straight_line_guess)(problem)
    pairs = []
    for solver in solvers:
        sol = run(problem, nlp, x0, solver, cap_s)
        pairs.append((row_of(case.name, problem, nlp, "default", solver, sol), sol))
        if echo:
            echo(pairs[-1][0], reference=True)
    return problem, nlp, x0, _best(pairs), pairs


def perturbed(problem, nlp, x_ref, size, seed=PERTURBATION_SEED):
    """x_ref + size * xi * scale (see the module docstring), clipped to the bounds."""
    W = np.asarray(x_ref, float).reshape(problem.nodes, -1)
    scale = np.maximum(np.max(np.abs(W), axis=0), 1e-3)
    xi = np.random.default_rng(seed).standard_normal(W.shape)
    return np.clip((W + size * xi * scale).ravel(), nlp.x_lb, nlp.x_ub)


def coarse_nodes(nodes, odd=False):
    """Node count of the grid with every other interval: (nodes - 1) // 2 + 1, at least 3; with
    ``odd`` (Simpson's rule) the next odd count."""
    n = max(3, (nodes - 1) // 2 + 1)
    return n + 1 if odd and n % 2 == 0 else n


def guesses(case, problem, nlp, reference, coarse, names=GUESSES):
    """Initial guesses by name (see :data:`GUESSES`) from the reference and coarse-grid Solutions."""
    from ..guess import straight_line_guess
    from ..warmstart import interpolate_solution

    out = {}
    for g in names:
        if g == "straight-line":
            out[g] = straight_line_guess(problem)
        elif g == "zeros":
            out[g] = np.zeros(nlp.n)
        elif g in PERTURBATIONS:
            out[g] = perturbed(problem, nlp, reference.x, PERTURBATIONS[g])
        elif g == "coarse-grid":
            out[g] = interpolate_solution(coarse, problem)
        else:
            raise InputError(f"guess '{g}': expected one of {', '.join(GUESSES)}")
    return out


def run_case(case, nodes, cap_s, guess_names=GUESSES, solvers=SOLVERS, echo=None,
             reference_solvers=("pinped", "ipopt")):
    """All runs of one problem; returns (rows, notes). ``echo(row)`` is called after each run;
    ``reference_solvers`` solve for the reference and coarse-grid solutions."""
    from ..guess import straight_line_guess

    guess_names = case.guesses or guess_names
    problem, nlp, x_default, ref, ref_pairs = reference_solve(case, nodes, cap_s, echo, reference_solvers)
    notes = {"reference_solver": ref[0]["solver"] if ref else None}
    if ref is None:  # no converged reference: perturb the best final point anyway, and say so
        ref = min(ref_pairs, key=_residual_key)
    coarse = None
    if "coarse-grid" in guess_names:
        odd = problem.quadrature == "simpson"
        _, _, _, coarse, coarse_pairs = reference_solve(case, coarse_nodes(nodes, odd), cap_s, None, reference_solvers)
        notes["coarse_solver"] = coarse[0]["solver"] if coarse else None
        coarse = (coarse or min(coarse_pairs, key=_residual_key))[1]
    default_is_straight = case.guess is None or (isinstance(x_default, np.ndarray)
                                                 and np.array_equal(x_default, straight_line_guess(problem)))
    same_as_default = {g for g in guess_names if g == "tiled-cycle" or (g == "straight-line" and default_is_straight)}
    x0s = {g: x_default for g in same_as_default}
    x0s.update(guesses(case, problem, nlp, ref[1], coarse, [g for g in guess_names if g not in same_as_default]))
    rows = []
    for g in guess_names:
        for solver in solvers:
            reuse = [r for r, _ in ref_pairs if r["solver"] == solver] if g in same_as_default else []
            row = dict(reuse[0], guess=g) if reuse else row_of(case.name, problem, nlp, g, solver,
                                                                  run(problem, nlp, x0s[g], solver, cap_s))
            rows.append(row)
            if echo:
                echo(row)
    best = _best([(r, None) for r in rows + [r for r, _ in ref_pairs]])
    j_best = best[0]["objective"] if best else float("nan")
    for r in rows:
        r["reference_objective"] = ref[0]["objective"] if notes["reference_solver"] else float("nan")
        r["same_optimum"] = bool(r["converged"] and r["saddle"] is not True
                                 and abs(r["objective"] - j_best) <= SAME_OPTIMUM_RTOL * max(abs(j_best), 1e-12))
    notes["best_objective"] = j_best
    notes["reference_runs"] = [{k: r[k] for k in ("solver", "converged", "iterations", "objective", "status")}
                               for r, _ in ref_pairs]
    return rows, notes


# --- summaries and files ----------------------------------------------------------------------

def summary(rows, solvers=SOLVERS):
    """Per solver: runs, converged, reached the best optimum, saddles, median iterations over its
    converged runs, and the smallest terminal convergence order of a converged run."""
    out = {}
    for s in solvers:
        rs = [r for r in rows if r["solver"] == s]
        conv = [r for r in rs if r["converged"]]
        orders = [r["convergence_order"] for r in conv if r["convergence_order"] != ""]
        out[s] = dict(runs=len(rs), converged=len(conv), same_optimum=sum(r["same_optimum"] for r in rs),
                      saddles=sum(r["saddle"] is True for r in rs),
                      median_iterations=float(np.median([r["iterations"] for r in conv])) if conv else None,
                      min_convergence_order=min(orders) if orders else None,
                      orders_below_1_8=sum(o < 1.8 for o in orders))
    return out


def paired_median_iterations(rows, a="pinped", b="ipopt"):
    """Median iterations of solvers a and b over the (problem, guess) pairs both solved; (n, ma, mb)."""
    it = {(r["problem"], r["guess"], r["solver"]): r for r in rows if r["converged"]}
    keys = [(p, g) for (p, g, s) in it if s == a and (p, g, b) in it]
    if not keys:
        return 0, None, None
    return (len(keys), float(np.median([it[(p, g, a)]["iterations"] for p, g in keys])),
            float(np.median([it[(p, g, b)]["iterations"] for p, g in keys])))


def csv_text(rows):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items() if k in CSV_COLUMNS})
    return buf.getvalue()


def format_row(r):
    order = f"{r['convergence_order']:.2f}" if r["convergence_order"] != "" else "-"
    mark = "ok" if r["converged"] else "FAIL"
    flags = (" saddle" if r["saddle"] is True else "") + (" capped" if r["capped"] else "") + \
            (" same-opt" if r["same_optimum"] else "")
    return (f"{r['problem']:<17} {r['guess']:<15} {r['solver']:<23} {mark:<4} {r['iterations']:5d} "
            f"{r['wall_s']:8.2f} {r['objective']:13.7g} {order:>5}{flags}")


def table_text(rows):
    head = f"{'problem':<17} {'guess':<15} {'solver':<23} {'conv':<4} {'iter':>5} {'wall_s':>8} {'objective':>13} {'order':>5}"
    return "\n".join([head] + [format_row(r) for r in rows])


def summary_text(rows, solvers=SOLVERS):
    s = summary(rows, solvers)
    lines = [f"{'solver':<23} {'converged':>10} {'same optimum':>13} {'saddles':>7} {'median iter':>11} {'min order':>9}"]
    for name, v in s.items():
        med = f"{v['median_iterations']:.0f}" if v["median_iterations"] is not None else "-"
        mo = f"{v['min_convergence_order']:.2f}" if v["min_convergence_order"] is not None else "-"
        lines.append(f"{name:<23} {v['converged']:>4}/{v['runs']:<5} {v['same_optimum']:>7}/{v['runs']:<5} "
                     f"{v['saddles']:>7} {med:>11} {mo:>9}")
    n, ma, mb = paired_median_iterations(rows)
    if n:
        lines.append(f"on the {n} runs both pinped and ipopt converged: median iterations pinped {ma:.0f}, ipopt {mb:.0f}")
    t = targets(rows)
    if t["pairs"]:
        per = ", ".join(f"{p} {v:.2f}" for p, v in t["per_problem"].items())
        lines.append(f"targets: pinped converged on every row IPOPT converged on: "
                     f"{'yes' if not t['ipopt_only'] else 'NO (' + ', '.join(t['ipopt_only']) + ')'}; "
                     f"geometric mean wall(IPOPT)/wall(pinped) over the {t['pairs']} rows both converged: "
                     f"{t['overall']:.2f} (target >= 2); per problem: {per} (target >= 1 each)")
    return "\n".join(lines)


def targets(rows, a="pinped", b="ipopt"):
    """The suite's targets: rows (problem/guess) IPOPT converged on and pinped did not, and the
    geometric mean of wall(b)/wall(a) over the rows both converged on, overall and per problem."""
    it = {(r["problem"], r["guess"], r["solver"]): r for r in rows}
    keys = sorted({(p, g) for (p, g, s) in it if s == a and (p, g, b) in it})
    both = [k for k in keys if it[k + (a,)]["converged"] and it[k + (b,)]["converged"]]
    only_b = [f"{p}/{g}" for p, g in keys if it[(p, g, b)]["converged"] and not it[(p, g, a)]["converged"]]

    def gmean(ks):
        return float(np.exp(np.mean([np.log(it[k + (b,)]["wall_s"] / it[k + (a,)]["wall_s"]) for k in ks])))

    problems = sorted({p for p, _ in both})
    return dict(pairs=len(both), ipopt_only=only_b, overall=gmean(both) if both else None,
                per_problem={p: gmean([k for k in both if k[0] == p]) for p in problems})
