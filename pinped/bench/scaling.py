"""``pinped bench scaling``: second-order collocation against the numerical-gradient (shooting)
method on the simplified pedaling problem, solution time against node count (Kaplan & Heegaard
2001, section 5, Fig. 2).

For each node count, in this order and in the same process:

1. the initial point: :func:`~pinped.problems.simple_pedaling.constant_speed_guess` with its torques
   clipped to the torque bounds; those clipped torques are the initial controls of BOTH methods
   (the shooting method has no other unknowns; L-BFGS-B would clip them anyway);
2. collocation: :func:`pinped.api.solve` with pinped's Newton solver, default options except
   ``check_inertia=False``: it stops when |E|_inf <= 1e-9 (E the gradient of the augmented
   Lagrangian), a first-order test like the shooting method's, as in the paper. The optional
   post-convergence check of the reduced Hessian's inertia is a second-order test the shooting
   method does not make either (at 201 and 301 nodes it also raised ARPACK's no-convergence error
   at commit 109f060);
3. shooting: :func:`pinped.bench.shooting.solve_shooting`, L-BFGS-B with forward-difference
   gradients; it counts as finished once its objective is <= (1 + 1e-3) x the collocation optimum
   at the same node count (L-BFGS-B's own ftol/gtol tests are off), or stops at the iteration or
   wall-time cap (column ``shooting_capped``), or when L-BFGS-B gives up and a restart from its last
   iterate makes no progress (``shooting_status`` 'L-BFGS-B: ...'). Only rows with
   ``shooting_reached_target`` True time a solution; the others give the time until the cap or give-up.

Times are wall-clock seconds of one run each, set-up included (building the transcription or the
shooting functions), after one untimed warm-up solve by each method on 5 nodes; CPU seconds of the
process are recorded beside them. Writes DIR/scaling.csv,
DIR/scaling.png, DIR/summary.json (slope of log collocation time against log nodes, caps,
versions) and prints the table.
"""
from __future__ import annotations

import csv
import io
import os
import platform
import time

import numpy as np

from ..errors import InputError, SolverError
from ..io import atomic

#: the shooting run is finished when its objective is within this relative distance of the collocation optimum
RELATIVE_TARGET = 1e-3
FULL_NODES = "21,51,101,201,301"
QUICK_NODES = "21,31"
#: shooting wall-time caps per node count (s): full study, --quick
FULL_CAP_S, QUICK_CAP_S = 1800.0, 4.0
CSV_COLUMNS = ("nodes", "collocation_unknowns", "shooting_unknowns", "collocation_iterations",
               "shooting_iterations", "collocation_s", "shooting_s", "ratio", "collocation_objective",
               "shooting_objective", "shooting_target", "shooting_reached_target", "shooting_capped",
               "shooting_status", "collocation_converged", "collocation_primal_unknowns", "shooting_evaluations",
               "shooting_failed_evaluations", "shooting_restarts", "shooting_integrations", "collocation_cpu_s",
               "shooting_cpu_s")


def parse_nodes(text):
    try:
        nodes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--nodes '{text}': expected comma-separated integers, e.g. {FULL_NODES}") from None
    if not nodes or min(nodes) < 3:
        raise InputError(f"--nodes '{text}': need node counts >= 3")
    return nodes


def run_one(nodes, max_time_s, max_iter, progress=None):
    """Both methods at one node count; returns a CSV row (dict). ``progress(elapsed_s, objective)``
    is called after every shooting iteration."""
    from .. import pipeline
    from ..api import solve
    from ..solvers.newton import NewtonOptions
    from .shooting import ShootingOptions, initial_controls, solve_shooting

    run = pipeline.start("simple-pedaling", nodes=nodes)
    problem, lay = run.problem, run.problem.layout
    x0 = pipeline.initial_guess(run).reshape(nodes, lay.size)
    U0 = initial_controls(problem, x0.ravel())
    x0[:, lay.u] = U0

    c0 = time.process_time()
    sol = solve(problem, initial_guess=x0.ravel(), options=NewtonOptions(verbose=False, check_inertia=False))
    coll_cpu = time.process_time() - c0
    target = sol.objective * (1 + RELATIVE_TARGET) if sol.converged else None

    c0 = time.process_time()
    res = solve_shooting(problem, U0, ShootingOptions(target=target, max_time_s=max_time_s, max_iter=max_iter,
                                                      ftol=0.0, gtol=0.0), progress=progress)
    shoot_cpu = time.process_time() - c0
    return dict(
        nodes=nodes, collocation_unknowns=sol.unknowns, shooting_unknowns=res.unknowns,
        collocation_iterations=sol.iterations, shooting_iterations=res.iterations,
        collocation_s=sol.wall_time_s, shooting_s=res.wall_time_s, ratio=res.wall_time_s / sol.wall_time_s,
        collocation_objective=sol.objective, shooting_objective=res.objective,
        shooting_target=target if target is not None else float("nan"),
        shooting_reached_target=res.reached_target, shooting_capped=res.capped,
        shooting_status=res.status, collocation_converged=sol.converged,
        collocation_primal_unknowns=sol.primal_unknowns, shooting_evaluations=res.evaluations,
        shooting_failed_evaluations=res.failed_evaluations, shooting_restarts=res.restarts,
        shooting_integrations=res.integrations,
        collocation_cpu_s=coll_cpu, shooting_cpu_s=shoot_cpu)


def warm_up():
    """One untimed solve by each method on a 5-node problem, so that neither pays for first-call
    costs (lazy imports, first CasADi and Pinocchio calls) inside the study."""
    from .. import pipeline
    from ..api import solve
    from ..solvers.newton import NewtonOptions
    from .shooting import ShootingOptions, initial_controls, solve_shooting

    run = pipeline.start("simple-pedaling", nodes=5)
    problem, x0 = run.problem, pipeline.initial_guess(run)
    solve(problem, initial_guess=x0, options=NewtonOptions(verbose=False, max_iter=3, check_inertia=False))
    try:
        solve_shooting(problem, initial_controls(problem, x0), ShootingOptions(max_iter=2))
    except SolverError:  # a warm-up only: the calls it made are what counts
        pass


def loglog_slope(nodes, seconds):
    """Least-squares slope of log(seconds) against log(nodes); None with fewer than 2 points."""
    if len(nodes) < 2:
        return None
    return float(np.polyfit(np.log(nodes), np.log(seconds), 1)[0])


def csv_text(rows):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def _outcome(row):
    """'solved' (shooting reached the target), 'capped' (time or iteration cap) or 'stalled'."""
    return "solved" if row["shooting_reached_target"] else ("capped" if row["shooting_capped"] else "stalled")


def table_text(rows):
    head = (f"{'nodes':>5} {'coll unk':>8} {'shoot unk':>9} {'coll it':>7} {'shoot it':>8} {'coll s':>8} "
            f"{'shoot s':>9} {'ratio':>8} {'coll J':>11} {'shoot J':>11}  shooting")
    lines = [head]
    for r in rows:
        bound = "" if r["shooting_reached_target"] else ">="
        lines.append(f"{r['nodes']:5d} {r['collocation_unknowns']:8d} {r['shooting_unknowns']:9d} "
                     f"{r['collocation_iterations']:7d} {r['shooting_iterations']:8d} {r['collocation_s']:8.3f} "
                     f"{r['shooting_s']:9.2f} {bound + format(r['ratio'], '.0f'):>8} "
                     f"{r['collocation_objective']:11.6g} {r['shooting_objective']:11.6g}  "
                     f"{_outcome(r)}: {r['shooting_status']}")
    lines.append("ratio '>=': the shooting method did not reach the collocation optimum (capped or stalled); "
                 "its time is a lower bound")
    return "\n".join(lines)


def plot_png(rows, path):
    """Normalized solution time (by the collocation time at the smallest node count), log scale,
    against nodes: shooting (x; circled where it did not reach the collocation optimum, its time
    then a lower bound) and collocation (dots), as Fig. 2."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = np.array([r["nodes"] for r in rows])
    tc = np.array([r["collocation_s"] for r in rows])
    ts = np.array([r["shooting_s"] for r in rows])
    unsolved = np.array([not r["shooting_reached_target"] for r in rows])
    ref = tc[np.argmin(n)]
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ax.semilogy(n, ts / ref, "x-", color="C3", label="numerical gradient (shooting, L-BFGS-B)")
    if unsolved.any():
        ax.semilogy(n[unsolved], ts[unsolved] / ref, "o", mfc="none", color="C3", ms=10,
                    label="shooting stopped short of the optimum\n(capped or stalled: a lower bound)")
    ax.semilogy(n, tc / ref, "o-", color="C0", label="second-order direct collocation")
    for ni, a, b, u in zip(n, ts / ref, ts / tc, unsolved):
        ax.annotate(f"{'>=' if u else ''}{b:.0f}x", (ni, a), textcoords="offset points", xytext=(4, 6), fontsize=8)
    ax.set_xlabel("number of nodes")
    ax.set_ylabel(f"solution time / collocation time at {n.min()} nodes")
    ax.set_title("Simplified pedaling: solution time scaling")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="center right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130)
    plt.close(fig)
    atomic.write_bytes(path, buf.getvalue())


def versions():
    import casadi
    import pinocchio
    import scipy

    return {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "casadi": casadi.__version__, "pinocchio": pinocchio.__version__, "cpus": os.cpu_count(),
            "machine": platform.machine()}
