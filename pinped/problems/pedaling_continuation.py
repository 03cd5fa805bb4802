"""Continuation for the pedaling problem: how a solution is reached from the kinematic guess.

Measured (docs/pedaling.md, "Continuation"): from the kinematic guess the generalized Newton method
does not converge on the pedaling problem (one cycle, dt = 0.04 s: 60 iterations, |E| stalls at
1e-2), and the stall sits on the activation dynamics. Eq. 27's two branches differ by
c1 = 1/tau_rise - 1/tau_fall (50 1/s for 15/60 ms); pinped blends them over |u - a| < 0.01
(``pinped.muscles.dynamics.ACTIVATION_BLEND``), which makes adot's second derivatives ~ c1 u / 0.01.
Newton stalls where an excitation sits within that blend of its activation (measured: |u - a| =
0.008 at the stalled rows), even for c1 = 3.3 1/s. With c1 = 0 (tau_rise = tau_fall) the
activation dynamics are linear and the same solve converges in 8 full Newton steps (26 and 201 nodes).

Steps (each warm-starts the next; :func:`continuation` records them):

1. ``linear``: the problem with every muscle's tau_rise set to its tau_fall (linear activation
   dynamics), Newton from the kinematic guess;
2. ``ipopt``: the problem itself, IPOPT (the ``ipopt`` extra) from step 1 (measured at 26 nodes: 63
   iterations, against 221 from the kinematic guess), when IPOPT is installed;
   otherwise ``newton-c1``: Newton along c1 = s (1/tau_rise - 1/tau_fall), s from 0 to 1 with
   adaptive steps (measured at 26 nodes: stalls near s = 0.44, so it ends unconverged);
3. the final solve, by the generalized Newton method from step 2's solution (``solve_pedaling``,
   or the CLI's ``pinped solve pedaling``): its terminal convergence is the one reported.
"""
from __future__ import annotations

import dataclasses
import time

#: IPOPT options of step 2: start near the warm start (small barrier and bound push)
IPOPT_OPTIONS = dict(mu_init=1e-4, bound_push=1e-6, bound_frac=1e-6, max_iter=1000, print_level=0)
#: Newton iteration cap of the continuation steps
STEP_ITERATIONS = 30


def activation_model(model, s):
    """``model`` with eq. 27's nonlinearity scaled by s in [0, 1]: c1 -> s c1 (tau_rise from
    1/tau_rise = 1/tau_fall + s c1), tau_fall kept; s = 0 gives linear activation dynamics."""
    muscles = []
    for m in model.muscles:
        c1 = s * (1.0 / m.tau_rise - 1.0 / m.tau_fall)
        muscles.append(dataclasses.replace(m, tau_rise=1.0 / (c1 + 1.0 / m.tau_fall)))
    return dataclasses.replace(model, muscles=tuple(muscles))


def _ipopt_available():
    try:
        import cyipopt  # noqa: F401
    except ImportError:
        return False
    return True


def continuation(problem, log=None, use_ipopt=None):
    """Run steps 1-2 for ``problem`` (built by :func:`pinped.problems.pedaling.build`) and return
    the warm start of the final solve (a Solution). The steps are recorded in
    ``problem.pedaling.continuation`` (name, solver, nodes, converged, iterations, wall time)."""
    from ..api import solve
    from ..solvers.newton import NewtonOptions
    from .loads import transcribe
    from .pedaling import build
    from .pedaling_guess import kinematic_pedaling_guess

    st = problem.pedaling
    st.continuation = []
    say = log or (lambda msg: None)
    newton = NewtonOptions(max_iter=STEP_ITERATIONS, verbose=False)

    def step(name, p, solver, guess, options):
        t0 = time.perf_counter()
        sol = solve(p, solver=solver, initial_guess=guess, options=options, nlp=transcribe(p))
        rec = dict(step=name, solver=solver, nodes=p.nodes, converged=bool(sol.converged),
                   iterations=int(sol.iterations), wall_time_s=time.perf_counter() - t0, status=sol.status)
        st.continuation.append(rec)
        say(f"continuation {name}: {'converged' if sol.converged else 'NOT converged'} after "
            f"{sol.iterations} {solver} iterations, {rec['wall_time_s']:.1f} s")
        return sol

    t0 = time.perf_counter()
    x0 = kinematic_pedaling_guess(problem)
    st.continuation.append(dict(step="kinematic guess", solver=None, nodes=problem.nodes, converged=None,
                                iterations=0, wall_time_s=time.perf_counter() - t0, status="built"))
    linear = build(**st.options, model=activation_model(problem.model, 0.0))
    sol = step("linear", linear, "newton", x0, newton)
    if use_ipopt is None:
        use_ipopt = _ipopt_available()
    if use_ipopt:
        return step("ipopt", problem, "ipopt", sol, dict(IPOPT_OPTIONS))
    s, ds = 0.0, 0.25
    while s < 1.0 and ds >= 1.0 / 256:
        s1 = min(1.0, s + ds)
        new = step(f"newton-c1 s={s1:.4g}", build(**st.options, model=activation_model(problem.model, s1)),
                   "newton", sol, newton)
        if new.converged:
            sol, s = new, s1
            ds *= 1.5 if new.iterations <= 6 else 1.0
        else:
            ds /= 2
    return sol


def solve_pedaling(problem, options=None, callback=None, log=None, use_ipopt=None):
    """Continuation (:func:`continuation`) then the final generalized-Newton solve of ``problem``;
    returns the Solution with the pedaling summary fields in ``extra``."""
    from ..api import solve
    from .loads import transcribe
    from .pedaling import summarize

    t0 = time.perf_counter()
    warm = continuation(problem, log, use_ipopt)
    sol = solve(problem, initial_guess=warm, options=options, callback=callback, nlp=transcribe(problem))
    sol.extra.update(summarize(problem, sol))
    sol.extra["total_wall_time_s"] = time.perf_counter() - t0
    return sol
