"""``pinped bench iteration``: where the time of one solver iteration goes, pinped's Newton solver and
IPOPT on the identical NLP, and (swing-up) a hand-written CasADi + IPOPT referee.

Both solvers see the NLP through one :class:`TimingProxy`, which times every callback and files it:

- *evaluation*: objective, gradient, constraints (f, grad f, c);
- *derivatives*: jacobian, hessian (J, H of the Lagrangian);
- *line-search evaluations*: every call after the first of its kind within one iteration (the
  solver's per-iteration callback marks the iterations): trial points of the line search (the
  Newton residual E needs f, c, grad f and J at each trial point). The calls before the first mark
  (the initial point) count as evaluation and derivatives. This is an approximation: a solver that
  evaluates twice at one iterate for another reason has that counted as line search.

The Newton solver reports its own linear algebra in ``SolverResult.info["timing"]`` (assembly of
the Newton matrix, factorization, solves; seconds over the run; 0 when the solver does not report
them). For IPOPT those are inside IPOPT and fall in "rest" with its Python glue. "rest" = wall time
of the solve minus everything above. The process CPU time of each solve is printed too: on a
loaded machine it is the steadier figure.

The CasADi functions of the transcription are compiled to C when a compiler is present
(:mod:`pinped.transcription.codegen`; ``--codegen all|none`` to compare); the set-up line says how
many were compiled or found in the cache.
"""
from __future__ import annotations

import os
import time

import numpy as np

from ..errors import InputError

PROBLEMS = ("swing-up", "simple-pedaling", "pedaling")
#: default node counts of the benchmark (the issue's cases)
DEFAULT_NODES = {"swing-up": 51, "simple-pedaling": 301, "pedaling": 201}
EVALUATION = ("objective", "gradient", "constraints")
DERIVATIVES = ("jacobian", "hessian")
CALLBACKS = EVALUATION + DERIVATIVES
#: the Newton solver's timing keys (SolverResult.info["timing"])
LINALG = ("assembly", "factorization", "solve")


class TimingProxy:
    """Forwards every attribute to ``nlp``; times the five value callbacks. ``mark()`` (pass it as
    the solver's per-iteration callback) starts a new iteration window. ``seconds[cat]`` and
    ``calls[cat]`` for cat in evaluation, derivatives, line_search; ``per_kind[name]`` = [calls, s]."""

    def __init__(self, nlp):
        self.nlp = nlp
        self.reset()

    def reset(self):
        self.seconds = dict(evaluation=0.0, derivatives=0.0, line_search=0.0)
        self.calls = dict(evaluation=0, derivatives=0, line_search=0)
        self.per_kind = {k: [0, 0.0] for k in CALLBACKS}
        self.marks = 0
        self._seen = set()

    def mark(self, record=None):
        self.marks += 1
        self._seen = set()

    def __getattr__(self, name):
        return getattr(self.nlp, name)

    def _timed(self, name, *args):
        t = time.perf_counter()
        out = getattr(self.nlp, name)(*args)
        dt = time.perf_counter() - t
        if self.marks and name in self._seen:
            cat = "line_search"
        else:
            cat = "evaluation" if name in EVALUATION else "derivatives"
            if self.marks:
                self._seen.add(name)
        self.seconds[cat] += dt
        self.calls[cat] += 1
        self.per_kind[name][0] += 1
        self.per_kind[name][1] += dt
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


def callback_times(nlp, x, lam=None, repeat=5) -> dict:
    """Fastest of ``repeat`` calls of each callback at x (seconds), after one warm-up call."""
    lam = np.zeros(nlp.m) if lam is None else lam
    calls = dict(objective=(x,), gradient=(x,), constraints=(x,), jacobian=(x,), hessian=(x, lam, 1.0))
    out = {}
    for name, args in calls.items():
        f = getattr(nlp, name)
        f(*args)
        best = np.inf
        for _ in range(max(repeat, 1)):
            t = time.perf_counter()
            f(*args)
            best = min(best, time.perf_counter() - t)
        out[name] = best
    return out


def build(problem, nodes, guess="default"):
    """(Problem, x0) of a benchmark problem; ``guess``: 'default' (the registry's; the straight line
    for the swing-up) or 'straight-line'."""
    from ..guess import repair_closures, straight_line_guess

    if problem not in PROBLEMS:
        raise InputError(f"--problem {problem}: expected one of {', '.join(PROBLEMS)}")
    nodes = nodes or DEFAULT_NODES[problem]
    if problem == "swing-up":
        from .referee_swingup import swingup_problem

        prob, entry = swingup_problem(nodes), None
    else:
        from .. import pipeline

        entry = pipeline.start(problem, nodes=nodes)
        prob = entry.problem
    if guess == "straight-line" or entry is None:
        x0 = straight_line_guess(prob)
    else:
        g = pipeline.initial_guess(entry)
        x0 = np.asarray(getattr(g, "x", g), float)
    x0, _ = repair_closures(prob, x0)
    return prob, x0


def _row(name, res, wall, proxy):
    it = max(int(res.iterations), 1)
    timing = res.info.get("timing", {}) if isinstance(res.info, dict) else {}
    parts = dict(evaluation=proxy.seconds["evaluation"], derivatives=proxy.seconds["derivatives"])
    for k in LINALG:
        parts[k] = float(timing.get(k, 0.0))
    parts["line_search"] = proxy.seconds["line_search"]
    parts["rest"] = wall - sum(parts.values())
    return dict(solver=name, iterations=int(res.iterations), wall_s=wall, per_iteration_s=wall / it,
                parts_s=parts, reported_linalg=bool(timing), calls=dict(proxy.calls),
                per_kind={k: dict(calls=c, seconds=s) for k, (c, s) in proxy.per_kind.items()},
                converged=bool(res.converged), status=res.status)


def phases(problem, solvers=("newton", "ipopt"), referee=True) -> int:
    """How many times :func:`run` calls its ``progress`` (the initial guess, each solver, the referee)."""
    return 1 + len(solvers) + int(referee and problem == "swing-up")


def run(problem, nodes=None, solvers=("newton", "ipopt"), tol=1e-9, max_iter=200, referee=True,
        codegen=None, guess="default", dynamics=None, progress=None) -> dict:
    """Run the benchmark; returns the result dict (the --json content). ``progress(label)``: called
    as each phase starts (:func:`phases` of them), e.g. to draw a progress bar."""
    progress = progress or (lambda label: None)
    from ..solvers.newton import NewtonOptions, solve_newton
    from ..transcription import Transcription

    load = os.getloadavg()
    progress("initial guess")
    prob, x0 = build(problem, nodes, guess)
    t = time.perf_counter()
    opts = {k: v for k, v in (("codegen_option", codegen), ("dynamics", dynamics)) if v is not None}
    nlp = Transcription(prob, **opts)
    setup = time.perf_counter() - t
    cg_info = getattr(nlp, "codegen_info", dict(mode="n/a", compiled={}, cache_hits=0, compile_s=0.0))
    cbt = callback_times(nlp, x0, np.random.default_rng(0).standard_normal(nlp.m))
    out = dict(problem=problem, nodes=prob.nodes, n=nlp.n, m=nlp.m, bounds=int(len(nlp.bound_rows()[0])),
               tol=tol, setup_s=setup, codegen=dict(cg_info), dynamics=getattr(nlp, "dynamics", "pinocchio"),
               hessian_nnz=int(len(nlp.hess_rows)), jacobian_nnz=int(len(nlp.jac_rows)), callbacks_at_guess_s=cbt,
               load_average=list(load), solvers=[])
    proxy = TimingProxy(nlp)
    for name in solvers:
        progress(name)
        proxy.reset()
        t, c0 = time.perf_counter(), time.process_time()
        if name == "newton":
            res = solve_newton(proxy, x0, options=NewtonOptions(tol=tol, max_iter=max_iter, verbose=False),
                               callback=proxy.mark)
        elif name == "ipopt":
            from ..solvers.ipopt import solve_ipopt

            res = solve_ipopt(proxy, x0, {"tol": tol, "max_iter": max_iter}, callback=proxy.mark,
                              report_residual=False)
        else:
            raise InputError(f"--solvers: unknown solver '{name}' (newton, ipopt)")
        wall, cpu = time.perf_counter() - t, time.process_time() - c0
        row = _row(name, res, wall, proxy)
        row["cpu_s"] = cpu
        row["cpu_per_iteration_s"] = cpu / max(int(res.iterations), 1)
        row["objective"] = float(nlp.objective(res.x))
        out["solvers"].append(row)
    if referee and problem == "swing-up":
        from .referee_swingup import solve_referee

        progress("referee")
        c0 = time.process_time()
        r = solve_referee(prob.nodes, x0, tol, max_iter=max_iter)
        r["cpu_s"] = time.process_time() - c0  # includes the referee's set-up
        r.pop("x")
        r["per_iteration_s"] = r["wall_s"] / max(r["iterations"], 1)
        out["referee"] = r
    return out


def _ms(s):
    return f"{1e3 * s:9.3f}"


def table_text(res) -> str:
    """The printed report of :func:`run`'s result."""
    cg = res["codegen"]
    ncomp = sum(cg["compiled"].values())
    lines = [f"{res['problem']}, {res['nodes']} nodes: {res['n']} unknowns, {res['m']} constraints, "
             f"{res['bounds']} bounds; tol {res['tol']:g}; load average {res['load_average'][0]:.2f}",
             f"multibody residual from {res['dynamics']}; nonzeros: Jacobian {res['jacobian_nnz']}, "
             f"Hessian (lower) {res['hessian_nnz']}",
             f"set-up {res['setup_s']:.3f} s (codegen {cg['mode']}: CasADi functions in C: {ncomp} of "
             f"{len(cg['compiled'])}, "
             f"{cg['cache_hits']} from the disk cache, {cg.get('reused', 0)} from this process's earlier builds, "
             f"{cg['compile_s']:.2f} s)",
             "callbacks at the initial guess (ms, fastest of 5): " + ", ".join(
                 f"{k} {1e3 * v:.3f}" for k, v in res["callbacks_at_guess_s"].items())]
    rows = res["solvers"]
    if rows:
        names = {"newton": "pinped Newton", "ipopt": "IPOPT (pinped NLP)"}
        head = f"{'per iteration':<28s}" + "".join(f"{names.get(r['solver'], r['solver']):>26s}" for r in rows)
        lines += ["", head,
                  f"{'iterations':<28s}" + "".join(f"{r['iterations']:>26d}" for r in rows),
                  f"{'whole solve (s)':<28s}" + "".join(f"{r['wall_s']:>26.4f}" for r in rows),
                  f"{'time per iteration (ms)':<28s}" + "".join(f"{1e3 * r['per_iteration_s']:>26.3f}" for r in rows)]
        labels = dict(evaluation="evaluation (f, grad f, c)", derivatives="derivatives (J, H)",
                      assembly="assembly", factorization="factorization", solve="solves",
                      line_search="line-search evaluations", rest="rest (Python; IPOPT: its own)")
        for key, label in labels.items():
            cells = []
            for r in rows:
                it = max(r["iterations"], 1)
                s = r["parts_s"][key]
                if key in LINALG and not r["reported_linalg"]:
                    cells.append(f"{'-':>26s}")
                else:
                    cells.append(f"{_ms(s / it)} ms {100 * s / r['wall_s']:6.1f} %".rjust(26))
            lines.append(f"  {label:<26s}" + "".join(cells))
        lines.append(f"{'CPU time per iteration (ms)':<28s}"
                     + "".join(f"{1e3 * r['cpu_per_iteration_s']:>26.3f}" for r in rows))
        lines.append(f"{'converged':<28s}" + "".join(f"{str(r['converged']):>26s}" for r in rows))
        lines.append(f"{'objective':<28s}" + "".join(f"{r['objective']:>26.12g}" for r in rows))
        if any(not r["reported_linalg"] for r in rows):
            lines.append("(-: not reported by that solver; its linear algebra is in 'rest')")
    ref = res.get("referee")
    if ref:
        lines += ["", f"referee, hand-written CasADi transcription + IPOPT (exact Hessian): {ref['iterations']} "
                      f"iterations, {ref['wall_s']:.4f} s, {1e3 * ref['per_iteration_s']:.3f} ms per iteration "
                      f"(CasADi's evaluations {1e3 * ref['callbacks_s'] / max(ref['iterations'], 1):.3f} ms per "
                      f"iteration), objective {ref['objective']:.12g}, {ref['status']}"]
        for r in rows:
            rel = abs(r["objective"] - ref["objective"]) / max(abs(ref["objective"]), 1e-300)
            ratio = r["per_iteration_s"] / ref["per_iteration_s"]
            lines.append(f"{r['solver']} / referee: time per iteration {ratio:.2f}, "
                         f"whole solve {r['wall_s'] / ref['wall_s']:.2f}; objective relative difference {rel:.1e}")
    return "\n".join(lines)
