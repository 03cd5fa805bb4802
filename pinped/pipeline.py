"""The solve pipeline of the ready-made problems, in the order it runs:

1. :func:`start`: the problem entry (:mod:`pinped.problems.registry`) and its problem, built with
   the given options;
2. :func:`initial_guess`: the entry's own guess (for the pedaling problem the continuation, which
   itself solves), a saved result, or the rest of an interrupted continuation;
3. :func:`solve`: :func:`pinped.api.solve` on the problem's NLP with the solver's options;
4. :func:`package`: the entry's summary figures and the timings of the whole run in ``sol.extra``;
5. :func:`write`: the result folder (:meth:`pinped.solution.Solution.save`).

:func:`run` chains them. ``pinped solve`` (:mod:`pinped.cli`), the sweeps
(:func:`pinped.sweep.run.solve_point`) and the benchmarks call these functions rather than
repeating the sequence; the CLI adds only what a terminal needs (signals, the result folder check,
the printed summary). Nothing here prints: progress goes to the ``pinped`` loggers.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass

log = logging.getLogger(__name__)

#: IPOPT options of a solve started from a Solution: barrier and bound pushes small, so that IPOPT
#: starts next to the point instead of moving it into the interior
IPOPT_WARM_START = {"mu_init": 1e-4, "warm_start_bound_push": 1e-6, "warm_start_bound_frac": 1e-6,
                    "warm_start_mult_bound_push": 1e-6}


@dataclass
class Run:
    """One pass through the pipeline: the entry, its problem, the problem's NLP (built on first
    use) and the clock of the run (``t0``, :func:`time.perf_counter` s); ``model_parameters`` and
    ``model_text``: the parameters of a generated model (a sweep's) and its URDF."""

    entry: object
    problem: object
    t0: float
    model_parameters: dict = dataclasses.field(default_factory=dict)
    model_text: str = ""
    nlp: object = None
    setup_time_s: float = 0.0  # building the NLP
    guess_time_s: float = 0.0  # from t0 to the end of the initial guess (continuation included)

    def transcription(self):
        """The problem's NLP, built once (its build time is ``setup_time_s``)."""
        if self.nlp is None:
            from .transcription import Transcription

            t = time.perf_counter()
            self.nlp = Transcription(self.problem)
            self.setup_time_s = time.perf_counter() - t
        return self.nlp


def start(name, t0=None, problem=None, **options) -> Run:
    """Stage 1: the registry entry ``name`` and its problem built with ``options`` (None values left
    out: the problem's defaults), or ``problem`` when given (one the entry built, e.g. with options
    a caller chose). Options that are model parameters of the entry (e.g. the bicycle-rider's bike
    fit) make its model first (``entry.make_model``)."""
    from .problems import registry

    t0 = time.perf_counter() if t0 is None else t0
    entry = registry.get(name)
    if problem is not None:
        return Run(entry, problem, t0)
    kw = {k: v for k, v in options.items() if v is not None}
    fit = {k: kw.pop(k) for k in list(kw) if k in entry.model_parameters}
    text = ""
    if fit:
        kw["model"], text = entry.make_model(**fit)
    return Run(entry, entry.build(**kw), t0, fit, text)


def initial_guess(run: Run, solver="newton", checkpoint=None, should_stop=None):
    """Stage 2: the initial guess of ``run.problem``: the entry's own (an array, or for an entry
    that guesses by solving, the continuation's warm start; it raises
    :class:`~pinped.problems.pedaling_continuation.ContinuationInterrupted` when ``should_stop()``
    ends it), the saved Solution ``checkpoint`` (a warm start), or, from a checkpoint of an
    interrupted continuation, the rest of the continuation."""
    entry, problem = run.entry, run.problem
    if not entry.guess_by_solver:
        guess = checkpoint if checkpoint is not None else entry.guess(problem)
    elif checkpoint is not None and "continuation_checkpoint" not in checkpoint.extra:
        guess = checkpoint
    else:
        guess = entry.guess(problem, solver, should_stop=should_stop, resume=checkpoint, nlp=run.transcription())
    run.guess_time_s = time.perf_counter() - run.t0
    return guess


def ipopt_warm_start(guess) -> dict:
    """:data:`IPOPT_WARM_START` when ``guess`` is a Solution or a WarmStart (a point with its
    multipliers, e.g. the continuation's last step: IPOPT starts next to it), else {}."""
    from .solution import Solution
    from .warmstart import WarmStart

    return dict(IPOPT_WARM_START) if isinstance(guess, (Solution, WarmStart)) else {}


def solver_options(solver, newton=None, guess=None, verbose=False):
    """The ``options`` of :func:`pinped.api.solve`: a copy of ``newton`` (a NewtonOptions, default
    the defaults; the caller's object is never changed) with ``verbose``; for IPOPT its tolerance
    and iteration cap, with :func:`ipopt_warm_start` of ``guess``."""
    from .solvers.newton import NewtonOptions

    opts = dataclasses.replace(newton or NewtonOptions(), verbose=verbose)
    if solver != "ipopt":
        return opts
    return {"tol": opts.tol, "max_iter": opts.max_iter, **ipopt_warm_start(guess)}


def solve(run: Run, guess, solver="newton", newton=None, callback=None, should_stop=None, verbose=False):
    """Stage 3: :func:`pinped.api.solve` (or the entry's own ``solve``, e.g. walking with a free
    final time) of ``run.problem`` from ``guess`` on the run's NLP."""
    from .api import solve as api_solve

    return (run.entry.solve or api_solve)(run.problem, solver=solver, initial_guess=guess,
                     options=solver_options(solver, newton, guess, verbose), callback=callback,
                     should_stop=should_stop, nlp=run.transcription())


def summarize(run: Run, sol) -> dict:
    """The entry's summary figures of ``sol`` (``entry.summarize``; {} without one), added to
    ``sol.extra``."""
    extra = run.entry.summarize(run.problem, sol) if run.entry.summarize else {}
    sol.extra.update(extra)
    return extra


def package(run: Run, sol, earlier_iterations=0):
    """Stage 4: the entry's summary figures (:func:`summarize`), then ``setup_time_s`` (the NLP
    build), ``guess_time_s`` (problem, initial guess and continuation), ``total_wall_time_s`` and
    ``total_iterations`` (every iteration the run made: continuation steps, ``earlier_iterations``
    of attempts before this solve, and the final solve) in ``sol.extra``; returns the entry's
    figures."""
    extra = summarize(run, sol)
    steps = sol.extra.get("continuation") or []
    sol.extra.update(setup_time_s=run.setup_time_s, guess_time_s=run.guess_time_s,
                     total_wall_time_s=time.perf_counter() - run.t0,
                     total_iterations=sol.iterations + int(earlier_iterations)
                     + sum(int(r["iterations"]) for r in steps))
    return extra


def write(sol, out):
    """Stage 5: the result folder ``out`` (summary.json last; :meth:`Solution.save`)."""
    path = sol.save(out)
    log.info("%s: results in %s/", sol.problem, out)
    return path


def run(name, out=None, solver="newton", newton=None, checkpoint=None, callback=None, should_stop=None,
        verbose=False, problem=None, **build_options):
    """Stages 1-5 for the ready-made problem ``name`` (built with ``build_options``, or the given
    ``problem``): returns the packaged Solution, saved in ``out`` unless it is None."""
    r = start(name, problem=problem, **build_options)
    r.transcription()
    guess = initial_guess(r, solver, checkpoint, should_stop)
    sol = solve(r, guess, solver, newton, callback, should_stop, verbose)
    package(r, sol)
    if out is not None:
        write(sol, out)
    return sol
