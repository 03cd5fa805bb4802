"""Continuation for the pedaling problem: how the generalized Newton method reaches a solution from
the kinematic guess, each step warm-starting the next in primal and dual unknowns.

Steps (the time grids are the target's with the number of intervals halved while it stays even and
the time step stays <= ``COARSEST_DT``):

1. ``kinematic guess`` on the coarsest grid (:mod:`pinped.problems.pedaling_guess`);
2. ``linear``: the problem on that grid with every tau_rise set to its tau_fall (eq. 27 linear in
   u - a), Newton from the kinematic guess;
3. the problem itself on each grid, coarse to fine, Newton warm-started by the collocation's own
   interpolant and rescaled multipliers (:mod:`pinped.transcription.refine`). For several cycles
   (not ``periodic``) steps 1-3 solve the one-cycle periodic problem on the grid of one cycle;
4. the warm start of the final solve: the last solution, on the target grid; for several cycles
   that cycle repeated (:func:`tile_cycles`) with its multipliers
   (:func:`~pinped.transcription.refine.tile_multipliers`), made feasible around each junction of two
   copies (the cycle's excitations, hence its activation rates, are not periodic, so the copies'
   activation defects disagree there; :func:`~pinped.transcription.refine.restore_feasibility`).

Every step runs pinped's Newton method (``solver="newton"``); ``solver="ipopt"`` runs steps 3, and
for several cycles the tiled problem, by IPOPT instead (the ``ipopt`` extra), as a referee of the
same NLPs.
"""
from __future__ import annotations

import dataclasses
import logging
import time

import numpy as np

log = logging.getLogger(__name__)

#: IPOPT options of step 3 with ``solver="ipopt"``: start near the warm start (its x and
#: multipliers: small barrier, bound pushes and multiplier push)
IPOPT_OPTIONS = dict(mu_init=1e-4, bound_push=1e-6, bound_frac=1e-6, warm_start_bound_push=1e-6,
                     warm_start_bound_frac=1e-6, warm_start_mult_bound_push=1e-6, max_iter=1000, print_level=0)
#: Newton iteration cap of each step
STEP_ITERATIONS = 300
#: coarsest time step of the grid sequence (s)
COARSEST_DT = 0.04
#: the tiled warm start is made feasible on this many nodes either side of each junction of two
#: cycles (:func:`~pinped.transcription.refine.restore_feasibility`)
JUNCTION_NODES = 5


def activation_model(model, s):
    """``model`` with eq. 27's nonlinearity scaled by s in [0, 1]: c1 -> s c1 (tau_rise from
    1/tau_rise = 1/tau_fall + s c1), tau_fall kept; s = 0 gives linear activation dynamics."""
    muscles = []
    for m in model.muscles:
        c1 = s * (1.0 / m.tau_rise - 1.0 / m.tau_fall)
        muscles.append(dataclasses.replace(m, tau_rise=1.0 / (c1 + 1.0 / m.tau_fall)))
    return dataclasses.replace(model, muscles=tuple(muscles))


def grids(nodes, duration):
    """Node counts of the continuation, coarse to fine, ending with ``nodes``."""
    out = [nodes]
    while (out[0] - 1) % 2 == 0 and 2 * duration / (out[0] - 1) <= COARSEST_DT + 1e-12 and out[0] > 3:
        out.insert(0, (out[0] - 1) // 2 + 1)
    return out


def tile_cycles(solution, problem):
    """Node-major x0 for the multi-cycle ``problem`` from a one-cycle periodic ``solution`` on the
    grid of one of its cycles: the cycle repeated, the crank angle advanced by 2 pi each time."""
    lay, cycles = problem.layout, problem.setup.cycles
    W = np.asarray(solution.x, float).reshape(solution.nodes, lay.size)
    n = solution.nodes - 1  # intervals per cycle
    X = np.vstack([W] + [W[1:]] * (cycles - 1))
    ic = lay.index("q:crank")
    for c in range(1, cycles):
        X[c * n + 1:(c + 1) * n + 1, ic] += 2 * np.pi * c
    return X.ravel()


class ContinuationInterrupted(Exception):
    """``should_stop`` ended a step; ``solution``: the last finished step's Solution (None before
    the first), ``step``: its name; a checkpoint that ``continuation(..., resume=solution)`` goes on
    from."""

    def __init__(self, solution, step):
        super().__init__(f"interrupted in the continuation after the step '{step}'")
        self.solution, self.step = solution, step


def continuation(problem, solver="newton", progress=None, should_stop=None, resume=None, nlp=None):
    """Run steps 1-3 for ``problem`` (built by :func:`pinped.problems.pedaling.build`) and return
    the warm start of the final solve (:class:`~pinped.warmstart.WarmStart`, step 4). The steps are
    recorded in ``problem.setup.continuation`` (step, solver, nodes, converged, iterations, wall
    time, status). ``progress(record)``: called after each step. Raises SolverError when a step
    does not converge (its status says why), :class:`ContinuationInterrupted` when ``should_stop()``
    ends one. ``resume``: the Solution of a finished step (a checkpoint): the steps up to its grid are
    skipped. ``nlp``: the NLP of ``problem`` when the caller has built it (the tiled warm start is
    made on it), else it is built here."""
    from ..api import solve
    from ..errors import SolverError
    from ..solvers.newton import NewtonOptions
    from ..transcription import Transcription
    from ..transcription.refine import restore_feasibility, tile_multipliers
    from ..warmstart import WarmStart
    from .pedaling import build
    from .pedaling_guess import kinematic_pedaling_guess

    st = problem.setup
    st.continuation = []
    per_cycle = (problem.nodes - 1) / st.cycles
    tile = st.cycles > 1 and not st.periodic and float(per_cycle).is_integer()
    opts = {**st.options, "periodic": True, "cycles": 1} if tile else dict(st.options)
    target = int(per_cycle) + 1 if tile else problem.nodes
    levels = grids(target, st.cycle if tile else problem.duration)
    if not tile:
        levels = levels[:-1]  # the final solve is the target itself
    newton = NewtonOptions(max_iter=STEP_ITERATIONS, verbose=False)

    def record(name, step_solver, nodes, t0, sol=None):
        rec = dict(step=name, solver=step_solver, nodes=nodes, converged=None if sol is None else bool(sol.converged),
                   iterations=0 if sol is None else int(sol.iterations), wall_time_s=time.perf_counter() - t0,
                   status="built" if sol is None else sol.status)
        st.continuation.append(rec)
        log.info("continuation %s (%d nodes): %s, %.1f s", name, nodes, "built" if sol is None else
                 f"{'converged' if sol.converged else 'NOT converged'} after {sol.iterations} {step_solver} iterations",
                 rec["wall_time_s"])
        if progress:
            progress(rec)
        if sol is not None and not sol.converged:
            raise SolverError(f"pedaling continuation, step '{name}' ({nodes} nodes): {sol.status}")

    def on(nodes, model=None):
        return build(**{**opts, "nodes": nodes}, model=model or problem.model)

    kind = "periodic cycle, " if tile else ""
    last = [None, "none"]  # the last finished step's Solution and name

    def step(name, step_solver, nodes, p, guess, options, nlp=None):
        t0 = time.perf_counter()
        sol = solve(p, solver=step_solver, initial_guess=guess, options=options, nlp=nlp, should_stop=should_stop)
        if sol.extra.get("status_code") == "interrupted":
            raise ContinuationInterrupted(*last)
        record(name, step_solver, nodes, t0, sol)
        sol.extra["continuation_checkpoint"] = name
        last[:] = [sol, name]
        return sol

    coarse = levels[0] if levels else problem.nodes
    if resume is None:
        t0 = time.perf_counter()
        linear = on(coarse, model=activation_model(problem.model, 0.0))
        x0 = kinematic_pedaling_guess(linear)
        record(f"{kind}kinematic guess", None, coarse, t0)
        sol = step(f"{kind}linear", "newton", coarse, linear, x0, newton)
    else:
        sol = resume
        linear_done = str(resume.extra.get("continuation_checkpoint", "")).endswith("linear")
        levels = [n for n in levels if n > resume.nodes or (linear_done and n == resume.nodes)]
        record(f"{kind}resumed from a checkpoint ({resume.extra.get('continuation_checkpoint', 'a solution')})",
               None, resume.nodes, time.perf_counter())
    cycle_nlp = Transcription(on(sol.nodes)) if resume is not None and not levels else None
    for nodes in levels:
        p = on(nodes)
        cycle_nlp = Transcription(p)
        sol = step(f"{kind}{nodes} nodes", solver, nodes, p, sol,
                   dict(IPOPT_OPTIONS) if solver == "ipopt" else newton, cycle_nlp)
    if not tile:
        return sol
    nlp = nlp or Transcription(problem)
    lam, lam_b = tile_multipliers(cycle_nlp, nlp, sol.lam, sol.lam_bounds, st.cycles)
    x = tile_cycles(sol, problem)
    n_int = sol.nodes - 1
    for c in range(1, st.cycles):  # where two copies meet, their activation defects disagree
        x = restore_feasibility(nlp, x, np.arange(c * n_int - JUNCTION_NODES, c * n_int + JUNCTION_NODES + 1))
    warm = WarmStart(x, lam, lam_b)
    if solver != "ipopt":
        return warm
    # the referee: IPOPT solves the tiled problem with its warm-start settings too
    return step(f"{st.cycles} cycles tiled", "ipopt", problem.nodes, problem, warm, dict(IPOPT_OPTIONS), nlp)
