"""``pinped bench solvers``: pinped's Newton solver and IPOPT on the same NLP, in the same process,
from the same initial guess, with comparable stopping tolerances (see :mod:`pinped.solvers.ipopt`).
The guess is the registry entry's (an array, or a Solution whose x is used); the multipliers start
at each solver's default, or (``multipliers="guess"``) at the Solution's for both solvers.

Runs, for a registry problem: ``pinped`` (Newton, |E|_inf <= tol), ``ipopt`` (tol,
constr_viol_tol, dual_inf_tol and compl_inf_tol all = tol) and ``ipopt-strict`` (the same with
compl_inf_tol = tol * clip(z_min, 1e-6, 1), z_min the smallest multiplier of a strongly active
bound in the ``ipopt`` run). IPOPT's complementarity is z*slack while pinped's |E| bounds the
slack itself; the strict run makes IPOPT's stop imply slack <= tol on those bounds (weakly active
bounds, z ~ 0, escape it: the column E_inf_pinped is pinped's |E|_inf at each final point).

Each solver runs ``repeat`` times, the runs interleaved; wall_s is the fastest run (cpu_s: the
process CPU time of that run, less sensitive to other load on the machine). The time inside the
shared NLP callbacks is measured apart from each solver's own time (linear algebra, assembly,
line search) by :class:`pinped.solvers.ipopt.TimedNLP`. Writes DIR/solvers.csv and DIR/profile_pinped.txt (cProfile of one more pinped run).
"""
from __future__ import annotations

import cProfile
import csv
import io
import pstats
import time

import numpy as np

from ..errors import InputError
from ..io import atomic
from ..solvers.ipopt import CALLBACKS, TimedNLP

CSV_COLUMNS = ("solver", "iterations", "wall_s", "wall_median_s", "cpu_s", "time_per_iter_s",
               "callbacks_s", "callbacks_per_iter_s", "solver_own_s", "solver_own_per_iter_s", "objective",
               "max_constraint_violation", "E_inf_pinped", "converged", "status")


def _load(problem, nodes):
    from .. import pipeline

    try:
        run = pipeline.start(problem, nodes=nodes or None)
    except ImportError as e:  # an entry whose module is not (yet) there
        raise InputError(f"problem '{problem}' is not available in this installation ({e})") from None
    return run, run.problem


def strict_compl_tol(nlp, res, tol) -> float:
    """compl_inf_tol making IPOPT's z*slack <= it imply slack <= tol on the strongly active bounds
    (z > slack) of ``res``: tol * clip(min z, 1e-6, 1)."""
    k, s, b = nlp.bound_rows()
    z, slack = -res.lam_bounds, s * (res.x[k] - b)
    act = z > slack
    zmin = float(np.min(z[act])) if np.any(act) else 1.0
    return tol * float(np.clip(zmin, 1e-6, 1.0))


def _run(name, nlp, x0, tol, max_iter, ipopt_opts, lam0=None, lamb0=None):
    from ..solvers.ipopt import newton_residual, solve_ipopt
    from ..solvers.newton import NewtonOptions, solve_newton

    timed = TimedNLP(nlp)
    c0, t0 = time.process_time(), time.perf_counter()
    if name == "pinped":
        res = solve_newton(timed, x0, lam0, lamb0, options=NewtonOptions(tol=tol, max_iter=max_iter, verbose=False))
    else:
        res = solve_ipopt(timed, x0, {"tol": tol, "max_iter": max_iter, **ipopt_opts}, report_residual=False,
                          lam0=lam0, lam_bounds0=lamb0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return res, wall, timed.seconds, newton_residual(nlp, res.x, res.lam, res.lam_bounds), cpu


def _row(name, nlp, runs):
    res, _, cbs, e_inf, cpu = min(runs, key=lambda r: r[1])
    walls = [r[1] for r in runs]
    it = max(res.iterations, 1)
    wall = min(walls)
    return dict(solver=name, iterations=res.iterations, wall_s=wall, wall_median_s=float(np.median(walls)),
                cpu_s=cpu, time_per_iter_s=wall / it, callbacks_s=cbs, callbacks_per_iter_s=cbs / it,
                solver_own_s=wall - cbs, solver_own_per_iter_s=(wall - cbs) / it,
                objective=nlp.objective(res.x), max_constraint_violation=nlp.max_violation(res.x),
                E_inf_pinped=e_inf, converged=bool(res.converged), status=res.status)


def trajectory_differences(nlp, xa, xb) -> dict:
    """max |xa - xb| per variable kind (the prefix of the layout names: q, v, qdd, u, f, ...)."""
    names = nlp.layout.names
    D = np.abs(nlp.W(xa) - nlp.W(xb)).max(axis=1)
    out = {}
    for name, d in zip(names, D):
        kind = name.split(":")[0]
        out[kind] = max(out.get(kind, 0.0), float(d))
    return out


def profile_newton(nlp, x0, tol, max_iter, top=25, lam0=None, lamb0=None) -> str:
    """cProfile of one Newton solve: the split callbacks / Newton linear algebra / rest, the direct
    callees of each callback, then the top functions by own time and by cumulative time."""
    from ..solvers.newton import NewtonOptions, solve_newton

    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    res = solve_newton(nlp, x0, lam0, lamb0, options=NewtonOptions(tol=tol, max_iter=max_iter, verbose=False))
    prof.disable()
    wall = time.perf_counter() - t0
    st = pstats.Stats(prof)

    def cum(path_end, func):
        return sum(v[3] for (f, _, fn), v in st.stats.items() if f.endswith(path_end) and fn == func)

    def within(path_end, func, caller_end, caller):
        """Seconds spent in ``func`` when called from ``caller``."""
        return sum(cv[3] for (f, _, fn), v in st.stats.items() if f.endswith(path_end) and fn == func
                   for (cf, _, cfn), cv in v[4].items() if cf.endswith(caller_end) and cfn == caller)

    col, nwt, sad = "transcription/collocation.py", "solvers/newton.py", "solvers/saddle.py"
    cb = {c: cum(col, c) for c in CALLBACKS}
    la = "solvers/linalg.py"
    factor = cum(la, "factor")
    solves = cum(la, "solve") - within(la, "solve", la, "factor")
    assembly = cum(sad, "matrix")
    e_eval = cum(sad, "kkt_residual")
    total = cum(nwt, "solve_newton")
    lines = [f"pinped Newton solve under cProfile: {res.iterations} iterations, {total:.3f} s profiled "
             f"({wall:.3f} s wall with profiling overhead), {res.status}", "",
             "where the time goes (cumulative seconds, share of the profiled solve):"]
    parts = [(f"NLP callback {c}", cb[c]) for c in CALLBACKS] + [
        ("Newton matrix factorizations (LDL^T: the step and the inertia)", factor),
        ("solves with the factorization (and their refinement)", solves),
        ("Newton matrix assembly (values into the fixed pattern)", assembly),
        ("E evaluation outside the callbacks", e_eval)]
    parts.append(("rest (line search bookkeeping, set-up)", total - sum(p[1] for p in parts)))
    for label, sec in parts:
        lines.append(f"  {label:<72s} {sec:8.3f} s  {100 * sec / total:5.1f} %")
    lines += ["", "inside the callbacks: direct callees by cumulative seconds, share of the profiled solve "
              "(Pinocchio's Boost.Python calls are not seen by cProfile: they count as the caller's own time)"]
    for path_end, func in [("transcription/collocation.py", c) for c in CALLBACKS] + [
            ("transcription/rnea.py", "rnea_hessians")]:
        lines += _callees(st, path_end, func, total)
    for key, title in (("tottime", "own time"), ("cumulative", "cumulative time")):
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats(key).print_stats(top)
        lines += ["", f"---- top {top} functions by {title} ----", buf.getvalue().split("\n", 4)[-1].rstrip()]
    return "\n".join(lines) + "\n"


def _callees(st, path_end, func, total, top=5) -> list:
    """Lines: the ``top`` direct callees of ``func`` (defined in a file ending ``path_end``) by
    the cumulative time spent in them from ``func``, and ``func``'s own time."""
    keys = [k for k in st.stats if k[0].endswith(path_end) and k[2] == func]
    if not keys:
        return []
    spent = {}
    for callee, v in st.stats.items():
        for caller, cv in v[4].items():
            if caller in keys:
                name = f"{callee[0].rsplit('/', 1)[-1]}:{callee[2]}" if callee[0] != "~" else callee[2]
                spent[name] = spent.get(name, 0.0) + cv[3]
    own = sum(st.stats[k][2] for k in keys)
    cum_s = sum(st.stats[k][3] for k in keys)
    out = [f"  {func} ({cum_s:.3f} s):"]
    for name, sec in sorted(spent.items(), key=lambda kv: -kv[1])[:top] + [("own time", own)]:
        out.append(f"    {name[:68]:<68s} {sec:8.3f} s  {100 * sec / total:5.1f} %")
    return out


def parse_options(pairs):
    opts = {}
    for pair in pairs:
        key, sep, val = pair.partition("=")
        if not sep or not key:
            raise InputError(f"--ipopt-option '{pair}': expected KEY=VALUE, e.g. mu_strategy=adaptive")
        for conv in (int, float):
            try:
                opts[key] = conv(val)
                break
            except ValueError:
                pass
        else:
            opts[key] = val
    return opts


def _csv(rows) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def phases(repeat=3) -> int:
    """How many times :func:`run_bench` calls its ``progress``: the initial guess, three solvers per
    repetition, the profiled run."""
    return 2 + 3 * max(repeat, 1)


def run_bench(problem, out, nodes=None, tol=1e-9, max_iter=200, repeat=3, ipopt_opts=None, echo=None,
              multipliers="default", progress=None):
    """Run the comparison; writes DIR/solvers.csv and DIR/profile_pinped.txt; returns the rows.
    ``multipliers``: "default" (each solver's: zero / IPOPT's least squares) or "guess" (both start
    from the multipliers of the guess, which must then be a Solution of this NLP). ``echo(line)``:
    where the report lines go (default: the ``pinped.bench.solvers`` logger, INFO). ``progress(label)``:
    called as each phase starts (:func:`phases` of them)."""
    import logging

    echo = echo or logging.getLogger(__name__).info
    progress = progress or (lambda label: None)
    from .. import pipeline
    from ..solvers.ipopt import require_cyipopt
    from ..transcription import Transcription

    require_cyipopt()  # fail early when IPOPT is missing
    ipopt_opts = dict(ipopt_opts or {})
    progress("initial guess")
    run, prob = _load(problem, nodes)
    nlp = Transcription(prob)
    guess = pipeline.initial_guess(run)  # an array, or a warm start (pedaling: the continuation's last step)
    x0 = np.asarray(getattr(guess, "x", guess), float)
    start = ()
    if multipliers == "guess":
        if len(getattr(guess, "lam", ())) != nlp.m or len(guess.lam_bounds) != len(nlp.bound_rows()[0]):
            raise InputError(f"--multipliers guess: the initial guess of '{problem}' carries no multipliers of "
                             "this NLP (it is not a Solution of the same problem and node count)")
        start = (np.asarray(guess.lam, float), np.asarray(guess.lam_bounds, float))
    for c in CALLBACKS[:-1]:  # warm up every callback once, outside the timings
        getattr(nlp, c)(x0)
    nlp.hessian(x0, np.zeros(nlp.m), 1.0)
    runs = {"pinped": [], "ipopt": [], "ipopt-strict": []}
    strict = None
    for k in range(max(repeat, 1)):
        progress(f"pinped {k + 1}")
        runs["pinped"].append(_run("pinped", nlp, x0, tol, max_iter, {}, *start))
        progress(f"ipopt {k + 1}")
        runs["ipopt"].append(_run("ipopt", nlp, x0, tol, max_iter, ipopt_opts, *start))
        if strict is None:
            strict = {"compl_inf_tol": strict_compl_tol(nlp, runs["ipopt"][0][0], tol), **ipopt_opts}
        progress(f"ipopt-strict {k + 1}")
        runs["ipopt-strict"].append(_run("ipopt", nlp, x0, tol, max_iter, strict, *start))
    rows = [_row(name, nlp, r) for name, r in runs.items()]
    atomic.write_text(f"{out}/solvers.csv", _csv(rows))
    progress("profiled pinped run")
    atomic.write_text(f"{out}/profile_pinped.txt", profile_newton(nlp, x0, tol, max_iter, 25, *start))

    p = rows[0]
    echo(f"{problem}, {prob.nodes} nodes: {nlp.n} primal unknowns, {nlp.m} constraints, "
         f"{len(nlp.bound_rows()[0])} bounds; tol {tol:g} (ipopt-strict: compl_inf_tol "
         f"{strict['compl_inf_tol']:.1e}); fastest of {max(repeat, 1)} interleaved runs")
    if hasattr(guess, "x"):
        what = (f"a {guess.solver} solution of {guess.nodes} nodes ({guess.status})" if hasattr(guess, "solver")
                else "the problem's warm start (the continuation's last step on this grid)")
        echo(f"common initial guess: x of {what}; "
             + ("its multipliers for both solvers" if start else "multipliers at each solver's default"))
    echo(f"{'solver':<13s}{'iters':>6s}{'wall s':>9s}{'s/iter':>9s}{'callbk s':>10s}{'own s':>9s}"
         f"{'objective':>19s}{'max viol':>10s}{'|E| ours':>10s}  converged")
    for r in rows:
        echo(f"{r['solver']:<13s}{r['iterations']:>6d}{r['wall_s']:>9.3f}{r['time_per_iter_s']:>9.4f}"
             f"{r['callbacks_s']:>10.3f}{r['solver_own_s']:>9.3f}{r['objective']:>19.12g}"
             f"{r['max_constraint_violation']:>10.1e}{r['E_inf_pinped']:>10.1e}  {r['converged']}")
    for r, (name, rr) in zip(rows[1:], list(runs.items())[1:]):
        rel = abs(r["objective"] - p["objective"]) / max(abs(p["objective"]), 1e-300)
        diffs = trajectory_differences(nlp, rr[0][0].x, runs["pinped"][0][0].x)
        echo(f"{name}: wall({name})/wall(pinped) = {r['wall_s'] / p['wall_s']:.2f} (median "
             f"{r['wall_median_s'] / p['wall_median_s']:.2f}, CPU {r['cpu_s'] / p['cpu_s']:.2f}); "
             f"objective relative difference {rel:.1e}; max trajectory difference "
             + ", ".join(f"{k} {v:.1e}" for k, v in diffs.items()))
    echo(f"Results in {out}/solvers.csv; pinped profile in {out}/profile_pinped.txt.")
    return rows
