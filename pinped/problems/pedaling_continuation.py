"""Continuation for the pedaling problem: how a solution is reached from the kinematic guess.

Measured (docs/pedaling.md, "Initial guess and continuation"): from the kinematic guess the
generalized Newton method does not converge on the pedaling problem, and its stalls sit on the
activation dynamics. Eq. 27's two branches differ by c1 = 1/tau_rise - 1/tau_fall (50 1/s for
15/60 ms); pinped blends them over |u - a| < 0.01 (``pinped.muscles.dynamics.ACTIVATION_BLEND``),
so adot's second derivatives reach ~c1 u / 0.01 and Newton stalls where an excitation sits within
that blend of its activation. With c1 = 0 (tau_rise = tau_fall) the activation dynamics are linear
and Newton converges from the guess in 8 full steps (26, 51 and 201 nodes).

Steps (each warm-starts the next; the time grids are the target's with the number of intervals
halved while it stays even and the time step stays <= ``COARSEST_DT``):

1. ``kinematic guess`` on the coarsest grid (:mod:`pinped.problems.pedaling_guess`);
2. ``linear``: the problem on that grid with every tau_rise set to its tau_fall, generalized Newton;
3. ``ipopt``: the problem itself on each grid, coarse to fine, by IPOPT (the ``ipopt`` extra),
   warm-started by interpolation in time. Measured: Newton from the 101-node solution interpolated
   to 201 nodes does not converge (25 iterations), IPOPT does. For several cycles (not
   ``periodic``) steps 1-3 solve the one-cycle periodic problem instead (half the nodes), and
   ``cycles tiled, ipopt`` solves the problem from that cycle repeated (:func:`tile_cycles`;
   measured at the defaults: 46 IPOPT iterations at 201 nodes from the tiled cycle, 102 from the
   two-cycle 101-node solution; Newton from the tiled cycle does not converge in 25);
4. the final solve by the generalized Newton method from step 3 (with its multipliers); its
   iterations and terminal convergence order are the ones reported.

Without IPOPT, steps 3 are skipped and the final Newton solve starts from step 2 (measured: it does
not converge; the status says so).
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

#: IPOPT options of step 3: start near the warm start (small barrier and bound push)
IPOPT_OPTIONS = dict(mu_init=1e-4, bound_push=1e-6, bound_frac=1e-6, max_iter=1000, print_level=0)
#: Newton iteration cap of step 2
STEP_ITERATIONS = 30
#: coarsest time step of the grid sequence (s)
COARSEST_DT = 0.04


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


def ipopt_available():
    try:
        import cyipopt  # noqa: F401
    except ImportError:
        return False
    return True


def tile_cycles(solution, problem):
    """Node-major x0 for the multi-cycle ``problem`` from a one-cycle periodic ``solution`` on the
    grid of one of its cycles: the cycle repeated, the crank angle advanced by 2 pi each time."""
    lay, cycles = problem.layout, problem.pedaling.cycles
    W = np.asarray(solution.x, float).reshape(solution.nodes, lay.size)
    n = solution.nodes - 1  # intervals per cycle
    X = np.vstack([W] + [W[1:]] * (cycles - 1))
    ic = lay.index("q:crank")
    for c in range(1, cycles):
        X[c * n + 1:(c + 1) * n + 1, ic] += 2 * np.pi * c
    return X.ravel()


def continuation(problem, log=None, use_ipopt=None):
    """Run steps 1-3 for ``problem`` (built by :func:`pinped.problems.pedaling.build`) and return
    the warm start of the final solve (a Solution). The steps are recorded in
    ``problem.pedaling.continuation`` (step, solver, nodes, converged, iterations, wall time, status)."""
    from ..api import solve
    from ..solvers.newton import NewtonOptions
    from .pedaling import build
    from .pedaling_guess import kinematic_pedaling_guess

    st = problem.pedaling
    st.continuation = []
    say = log or (lambda msg: None)
    use_ipopt = ipopt_available() if use_ipopt is None else use_ipopt
    per_cycle = (problem.nodes - 1) / st.cycles
    tile = use_ipopt and st.cycles > 1 and not st.periodic and float(per_cycle).is_integer()
    opts = {**st.options, "periodic": True, "cycles": 1} if tile else dict(st.options)
    target = int(per_cycle) + 1 if tile else problem.nodes
    levels = grids(target, st.cycle if tile else problem.duration) if use_ipopt else [target]

    def record(name, solver, nodes, t0, sol=None):
        rec = dict(step=name, solver=solver, nodes=nodes, converged=None if sol is None else bool(sol.converged),
                   iterations=0 if sol is None else int(sol.iterations), wall_time_s=time.perf_counter() - t0,
                   status="built" if sol is None else sol.status)
        st.continuation.append(rec)
        say(f"continuation {name} ({nodes} nodes): " + ("built" if sol is None else
            f"{'converged' if sol.converged else 'NOT converged'} after {sol.iterations} {solver} iterations")
            + f", {rec['wall_time_s']:.1f} s")

    def on(nodes, model=None):
        if not tile and nodes == problem.nodes and model is None:
            return problem
        return build(**{**opts, "nodes": nodes}, model=model or problem.model)

    kind = "periodic cycle, " if tile else ""
    t0 = time.perf_counter()
    linear = on(levels[0], model=activation_model(problem.model, 0.0))
    x0 = kinematic_pedaling_guess(linear)
    record(f"{kind}kinematic guess", None, levels[0], t0)
    t0 = time.perf_counter()
    sol = solve(linear, initial_guess=x0, options=NewtonOptions(max_iter=STEP_ITERATIONS, verbose=False))
    record(f"{kind}linear", "newton", levels[0], t0, sol)
    if not use_ipopt:
        return sol
    for nodes in levels:
        t0 = time.perf_counter()
        p = on(nodes)
        sol = solve(p, solver="ipopt", initial_guess=sol, options=dict(IPOPT_OPTIONS))
        record(f"{kind}ipopt", "ipopt", nodes, t0, sol)
    if tile:
        t0 = time.perf_counter()
        sol = solve(problem, solver="ipopt", initial_guess=tile_cycles(sol, problem), options=dict(IPOPT_OPTIONS))
        record(f"{st.cycles} cycles tiled, ipopt", "ipopt", problem.nodes, t0, sol)
    return sol


def solve_pedaling(problem, options=None, callback=None, log=None, use_ipopt=None):
    """Continuation (:func:`continuation`) then the final generalized-Newton solve of ``problem``;
    returns the Solution with the pedaling summary fields in ``extra`` and ``total_wall_time_s``."""
    from ..api import solve
    from .pedaling import summarize

    t0 = time.perf_counter()
    warm = continuation(problem, log, use_ipopt)
    sol = solve(problem, initial_guess=warm, options=options, callback=callback)
    sol.extra.update(summarize(problem, sol))
    sol.extra["total_wall_time_s"] = time.perf_counter() - t0
    return sol
