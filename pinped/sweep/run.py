"""Running a sweep: one solve per point, each saved in ``DIR/points/<point>/`` (the usual result
files; summary.json also holds the point's ``sweep`` record), and ``DIR/sweep.csv`` with one row per
finished point, rewritten atomically after each one.

Continuation: with warm starts on, the points form a tree in normalized parameter space (each
numeric parameter scaled to [0, 1] over the sweep, each string parameter one-hot with distance 1
between values). Edges join every point to its 2d nearest neighbours (d: normalized dimensions).
The root of each connected group is the point nearest its centroid, solved cold (from the
problem's own guess); ``[continuation] roots = R`` adds roots, each the point farthest from the
others, so that R trees grow in parallel. Every other point's parent is its neighbour on the path
from a root with the least sum of cubed steps (``scipy.sparse.csgraph.dijkstra``): a chain of
nearest neighbours rather than one long jump, which plain lengths (or squares, by Pythagoras on a
grid) would rate the same. A point starts from the Solution of its nearest converged ancestor (its
parent unless that failed); if that warm start has not converged after ``warm_max_iter``
iterations (default 20), it is solved once more cold, and its ``iterations`` count both attempts.
From a neighbour inside its basin Newton converges in a few iterations; a longer warm start is a
stall (docs/sweeps.md), and the budget bounds its cost. Points are solved root outwards, so each
wave of a tree solves in parallel: a grid's tree is as deep as its radius in grid steps, while a
one-parameter sweep has two chains per root (give it more roots to use more workers).

Engines: ``workers=0`` solves in this process, one point after another; otherwise Dask
(``dask.distributed``): a LocalCluster of ``workers`` processes (one thread each), or the existing
cluster at ``scheduler``. Every point is a task that depends on its parent's task, so the tree, not
the scheduling, decides which solution each point starts from: serial and Dask runs do the same
arithmetic (identical objectives and iteration counts; tests/test_sweep.py). Workers send their
Solutions back to this process, which writes every file: the workers need no shared file system.
A failed point (exception, lost worker, no convergence) is recorded with its status. Rerunning
resumes: points whose summary.json exists (converged or not) are skipped, points that raised are
retried, and a folder solved with other settings raises an InputError rather than being mixed in.
"""
from __future__ import annotations

import csv
import io
import json
import logging
import resource
import sys
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InputError, PinpedError, SolverError
from ..io import atomic

log = logging.getLogger(__name__)

POINTS_DIR = "points"
#: a point's generated model (points with model parameters)
MODEL_FILE = "model.urdf"
#: leading columns of sweep.csv (after the point id and its build options); figures follow
COLUMNS = ("converged", "status", "iterations", "start", "objective", "max_constraint_violation",
           "wall_time_s", "task_time_s", "peak_rss_mb", "message")


@dataclass
class Outcome:
    """What a point's task returns: its sweep.csv row, its Solution (None after an exception) and
    the seed its children warm-start from (its own Solution if converged, else its parent's seed)."""

    index: int
    row: dict
    solution: object = None
    seed: object = None
    seed_point: str | None = None
    model_text: str = ""  # the URDF of a point with model parameters (written beside its result)


@dataclass
class SweepResult:
    """rows: sweep.csv rows of the finished points in spec order; solved / skipped: point ids
    solved in this run / saved by an earlier one; pending: points left (``limit``); elapsed_s: wall
    time of this run, engine start included."""

    out: Path
    rows: list
    solved: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    pending: int = 0
    elapsed_s: float = 0.0

    @property
    def iterations(self) -> int:
        return int(sum(r["iterations"] for r in self.rows))

    @property
    def failed(self) -> list:
        return [r["point"] for r in self.rows if not r["converged"]]


# --- continuation plan -------------------------------------------------------------------------

def coordinates(spec) -> np.ndarray:
    """(n_points, d) normalized parameter coordinates (see the module docstring)."""
    n, cols = len(spec.points), []
    for k in spec.parameters:
        vals = [p[k] for p in spec.points]
        if all(isinstance(v, (int, float)) for v in vals):
            a = np.array(vals, float)
            span = a.max() - a.min()
            cols.append(((a - a.min()) / span if span > 0 else np.zeros(n))[:, None])
        else:
            cats = sorted({str(v) for v in vals})
            cols.append(np.array([[str(v) == c for c in cats] for v in vals], float) / np.sqrt(2))
    return np.hstack(cols)


def plan(spec, warm_start=True):
    """Solve order (parents first) and continuation parent of every point (-1: cold start)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components, dijkstra
    from scipy.spatial import cKDTree

    n = len(spec.points)
    if not warm_start or n == 1:
        return list(range(n)), [-1] * n
    X = coordinates(spec)
    k = min(n - 1, 2 * X.shape[1])
    dist, nb = cKDTree(X).query(X, k + 1)
    G = coo_matrix((dist[:, 1:].ravel() ** 3 + 1e-12, (np.repeat(np.arange(n), k), nb[:, 1:].ravel())),
                   shape=(n, n)).tocsr()
    G = G.maximum(G.T)
    _, label = connected_components(G, directed=False)
    roots = []
    for c in np.unique(label):
        members = np.flatnonzero(label == c)
        centre = X[members].mean(axis=0)
        roots.append(int(min(members, key=lambda j: (np.linalg.norm(X[j] - centre), j))))
    gap = np.min(np.linalg.norm(X[:, None, :] - X[roots][None], axis=2), axis=1)
    while len(roots) < min(spec.roots, n):  # more trees: the point farthest from every root
        j = int(np.argmax(gap))
        roots.append(j)
        gap = np.minimum(gap, np.linalg.norm(X - X[j], axis=1))
    d, pred, _ = dijkstra(G, directed=False, indices=roots, return_predecessors=True, min_only=True)
    order = sorted(range(n), key=lambda j: (d[j], j))
    return order, [int(p) if p >= 0 else -1 for p in pred]


# --- one point ---------------------------------------------------------------------------------

def _settings(spec, i, warm_start):
    """What a point's result depends on; a saved point must match it to be reused."""
    return dict(problem=spec.problem, build_options=spec.build_options(i), solver_options=spec.solver,
                warm_start=bool(warm_start), warm_max_iter=spec.warm_max_iter if warm_start else None,
                roots=spec.roots if warm_start else None)


def _peak_rss_mb():
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 2 ** 20 if sys.platform == "darwin" else r / 2 ** 10


def _flatten(d, prefix=""):
    """Scalar entries of a (nested) summary dict as {prefix_key: value}; arrays and lists stay out."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}_"))
        elif isinstance(v, (bool, int, float, str, np.generic)):
            out[f"{prefix}{k}"] = v.item() if isinstance(v, np.generic) else v
    return out


def figures(run, sol, earlier_iterations=0) -> dict:
    """The point's own figures: goal values, peak activation per muscle, the muscles' work per
    joint and its hip / knee / ankle split (pinped.muscles.work; over the last crank cycle of a
    pedaling problem, else the whole motion), and the scalars of the problem's ``summarize``
    (added to the Solution's summary with the run's timings, :func:`pinped.pipeline.package`)."""
    from .. import pipeline

    problem = run.problem
    out = {f"goal_{k}": float(v) for k, v in sol.goal_values.items()}
    for j, m in enumerate(sol.muscle_names):
        out[f"peak_activation_{m}"] = float(np.max(sol.activation[:, j]))
    if sol.muscle_names and np.all(np.isfinite(sol.q)) and np.all(np.isfinite(sol.activation)):
        from ..muscles.work import joint_work, work_split

        nodes = None
        from ..problems.pedaling import PedalingSetup, last_cycle

        if isinstance(problem.setup, PedalingSetup):
            nodes = last_cycle(problem)
        work = joint_work(problem.functions, sol, nodes)
        out.update({f"joint_work_{c}_J": w for c, w in work.items()})
        out.update(work_split(work))
    out.update(_flatten(pipeline.package(run, sol, earlier_iterations)))
    return out


def _onto_model(problem, seed):
    """A neighbour's Solution on another generated model: its node values with the closures of this
    model re-solved, every coordinate free to move (a raised seat moves the ankles too); the
    multipliers are kept."""
    from ..guess import repair_closures
    from ..warmstart import interpolate_solution

    x, _ = repair_closures(problem, interpolate_solution(seed, problem), move_independent=True)
    return replace(seed, x=x, nodes=problem.nodes)


def solve_point(index, point, settings, parameters, parent) -> Outcome:
    """Build and solve one point (on a Dask worker or in this process); never raises. The
    solvers' numerical RuntimeWarnings are not shown (a worker's stderr reaches the terminal);
    the point's status says what happened.

    parent: the parent's Outcome (its ``seed`` is the warm start) or None (cold start)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"pinped\.solvers\..*")
        return _solve_point(index, point, settings, parameters, parent)


def _solve_point(index, point, settings, parameters, parent) -> Outcome:
    from .. import pipeline
    from ..solvers.newton import NewtonOptions

    t0 = time.perf_counter()
    seed, seed_point = (parent.seed, parent.seed_point) if parent is not None else (None, None)
    row = {"point": point, **settings["build_options"]}
    start, iters, wall, sol, text = "cold", 0, 0.0, None, ""
    try:
        run = pipeline.start(settings["problem"], t0=t0, **settings["build_options"])
        problem, text = run.problem, run.model_text
        run.transcription()
        opts = NewtonOptions(**settings["solver_options"])
        if seed is not None:
            start = f"warm:{seed_point}"
            warm = replace(opts, max_iter=min(opts.max_iter, settings["warm_max_iter"]))
            try:
                sol = pipeline.solve(run, _onto_model(problem, seed) if run.model_parameters else seed, newton=warm)
                iters, wall = sol.iterations, sol.wall_time_s
            except PinpedError:  # e.g. a layout the seed does not fit: start cold instead
                sol = None
        if sol is None or not sol.converged:
            start = "cold" if seed is None else start + "+cold"
            sol = pipeline.solve(run, pipeline.initial_guess(run), newton=opts)
            iters, wall = iters + sol.iterations, wall + sol.wall_time_s
        figs = figures(run, sol, iters - sol.iterations)
    except Exception as e:  # noqa: BLE001 -- a failed point is recorded, the sweep goes on
        row.update(converged=False, status="error", iterations=iters, start=start,
                   task_time_s=time.perf_counter() - t0, peak_rss_mb=_peak_rss_mb(),
                   message=f"{type(e).__name__}: {e}".splitlines()[0])
        return Outcome(index, row, None, seed, seed_point, text)
    row.update(converged=bool(sol.converged), status="converged" if sol.converged else "not converged",
               iterations=int(iters), start=start, objective=float(sol.objective),
               max_constraint_violation=float(sol.max_constraint_violation), wall_time_s=wall,
               task_time_s=time.perf_counter() - t0, peak_rss_mb=_peak_rss_mb(), message=sol.status)
    for k, v in figs.items():
        row.setdefault(k, v)
    sol.extra["sweep"] = dict(point=point, parameters=parameters, **settings, row=row)
    if sol.converged:
        seed, seed_point = sol, point
    return Outcome(index, row, sol, seed, seed_point, text)


# --- the sweep ---------------------------------------------------------------------------------

def point_dir(out, point) -> Path:
    return Path(out) / POINTS_DIR / point


def _saved_row(spec, out, i, point, warm_start):
    """The saved row of point i, or None if it has no summary.json yet."""
    f = point_dir(out, point) / "summary.json"
    if not f.exists():
        return None
    try:
        rec = json.loads(f.read_text()).get("sweep")
    except ValueError as e:
        raise InputError(f"{f}: unreadable ({e}); delete {f.parent} to solve the point again") from None
    if not isinstance(rec, dict) or "row" not in rec:
        raise InputError(f"{f.parent}: not written by `pinped sweep`; use another --out")
    for k, want in _settings(spec, i, warm_start).items():
        if rec.get(k) != want:
            raise InputError(f"{f.parent}: solved with {k} = {rec.get(k)!r} but {spec.path} now gives "
                             f"{want!r}; use another --out or delete that folder")
    return rec["row"]


def write_csv(path, rows, lead):
    """sweep.csv: the ``lead`` columns (point id, build options), COLUMNS, then the figures in order
    of first appearance; a value a row lacks is left empty."""
    cols = list(dict.fromkeys(k for r in rows for k in r))
    ordered = list(dict.fromkeys([*lead, *(c for c in COLUMNS if c in cols), *cols]))
    buf = io.StringIO()
    w = csv.DictWriter(buf, ordered, restval="", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic.write_text(path, buf.getvalue())


def run_sweep(spec, out, workers=2, scheduler=None, warm_start=True, limit=None, progress=None,
              client=None) -> SweepResult:
    """Solve every point of ``spec`` not already saved in ``out`` (at most ``limit`` of them).

    workers=0: serially in this process; else on Dask (``client``, or the cluster at ``scheduler``,
    or a LocalCluster of ``workers`` processes). Returns the finished rows and what was solved.
    ``progress(done, total, failed)``: called at the start and after every finished point (the CLI
    draws its bar with it; None or False: no calls); each finished point is also logged (INFO,
    ``pinped.sweep.run``)."""
    if not callable(progress):
        progress = None
    t0 = time.perf_counter()
    out = Path(out)
    n = len(spec.points)
    ids = [spec.point_id(i) for i in range(n)]
    order, parent = plan(spec, warm_start)
    rows = {}
    for i in range(n):
        r = _saved_row(spec, out, i, ids[i], warm_start)
        if r is not None:
            rows[i] = r
    skipped = [ids[i] for i in sorted(rows)]
    todo = [i for i in order if i not in rows][: limit]
    out.mkdir(parents=True, exist_ok=True)
    atomic.write_text(out / "spec.toml", spec.text)
    solved = []

    def report():
        failed = sum(not r["converged"] for r in rows.values())
        if progress is not None:
            progress(len(rows), n, failed)
        return failed

    report()

    def finish(o: Outcome):
        if o.model_text:
            urdf = point_dir(out, ids[o.index]) / MODEL_FILE
            urdf.parent.mkdir(parents=True, exist_ok=True)
            atomic.write_text(urdf, o.model_text)
            if o.solution is not None:
                o.solution.model_path = str(urdf.resolve())
        if o.solution is not None:
            o.solution.save(point_dir(out, ids[o.index]))
        rows[o.index] = o.row
        solved.append(ids[o.index])
        write_csv(out / "sweep.csv", [rows[j] for j in sorted(rows)], lead)
        failed = report()
        log.info("sweep point %s: %s (%d of %d points done, %d failed)", ids[o.index], o.row["status"],
                 len(rows), n, failed)

    lead = ["point", *spec.parameters, *spec.options]
    task = [(i, ids[i], _settings(spec, i, warm_start), spec.points[i]) for i in range(n)]
    seeds = _Seeds(parent, dict(rows), out, ids)  # the rows saved before this run
    if todo and client is not None:
        _run_dask(client, task, todo, seeds, finish)
    elif todo and (workers or scheduler):
        with dask_client(workers, scheduler) as c:
            _run_dask(c, task, todo, seeds, finish)
    elif todo:
        _run_serial(task, todo, seeds, finish)
    if rows:
        write_csv(out / "sweep.csv", [rows[j] for j in sorted(rows)], lead)
    return SweepResult(out, [rows[j] for j in sorted(rows)], solved, skipped, n - len(rows),
                       time.perf_counter() - t0)


def _resolve(i, parent, rows):
    """The point whose outcome seeds the children of point i: i itself, or, through points saved
    unconverged in an earlier run, their nearest ancestor; -1 for none."""
    while i >= 0 and i in rows and not rows[i]["converged"]:
        i = parent[i]
    return i


class _Seeds:
    """Parent handles for the tasks: the live handle (Outcome or future) of a point solved in this
    run, or the Solution of a point saved converged earlier (loaded once, then ``ship``-ed)."""

    def __init__(self, parent, rows, out, ids, ship=lambda o: o):
        self.parent, self.rows, self.out, self.ids, self.ship = parent, rows, out, ids, ship
        self.live, self.saved = {}, {}

    def source(self, j):
        return _resolve(self.parent[j], self.parent, self.rows)

    def handle(self, j):
        r = self.source(j)
        if r < 0:
            return None
        if r not in self.rows:
            return self.live[r]
        if r not in self.saved:
            from ..solution import Solution

            sol = Solution.load(point_dir(self.out, self.ids[r]))
            self.saved[r] = self.ship(Outcome(r, self.rows[r], None, sol, self.ids[r]))
        return self.saved[r]


def _run_serial(task, todo, seeds, finish):
    uses = {}
    for j in todo:
        s = seeds.source(j)
        uses[s] = uses.get(s, 0) + 1
    for j in todo:
        o = solve_point(*task[j], seeds.handle(j))
        finish(o)
        o.solution = None
        if uses.get(j):
            seeds.live[j] = o
        s = seeds.source(j)
        uses[s] -= 1
        if uses[s] == 0:  # no point left to start from it
            seeds.live.pop(s, None)
            seeds.saved.pop(s, None)


def _run_dask(client, task, todo, seeds, finish):
    from distributed import as_completed

    seeds.ship = lambda o: client.scatter(o, hash=False)
    index = {}
    for rank, j in enumerate(todo):
        fut = client.submit(solve_point, *task[j], seeds.handle(j), key=f"pinped-sweep-{task[j][1]}-{time.time_ns()}",
                            pure=False, priority=len(todo) - rank)
        seeds.live[j] = fut
        index[fut.key] = j
    futures = list(seeds.live.values())
    seeds.live.clear()
    seeds.saved.clear()  # the scheduler keeps what the pending tasks still depend on
    try:
        for fut in as_completed(futures):
            futures.remove(fut)
            j = index[fut.key]
            try:
                o = fut.result()
            except Exception as e:  # noqa: BLE001 -- a lost worker or an unpicklable result
                row = {"point": task[j][1], **task[j][2]["build_options"], "converged": False,
                       "status": "error", "iterations": 0, "message": f"{type(e).__name__}: {e}".splitlines()[0]}
                o = Outcome(j, row)
            finish(o)
            del o, fut
    finally:
        if futures:
            client.cancel(futures)


@contextmanager
def dask_client(workers=2, scheduler=None):
    """A distributed Client: on the scheduler at ``scheduler``, or on a LocalCluster of ``workers``
    processes with one thread each (closed on exit)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise SolverError("sweeps run on Dask: install the 'sweep' extra (pip install 'pinped[sweep]'), "
                          "or pass --workers 0 to solve the points one by one in this process") from None
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as e:
            raise SolverError(f"cannot connect to the Dask scheduler at {scheduler} ({e})") from None
        except Exception as e:  # noqa: BLE001 -- a malformed address: ValueError, TypeError, ...
            msg = " ".join(str(e).split())[:200] or type(e).__name__
            raise InputError(f"--scheduler {scheduler}: not a Dask scheduler address ({msg}); "
                             "expected e.g. tcp://host:8786") from None
    else:
        if workers < 1:
            raise InputError(f"--workers {workers}: expected >= 1 (or 0 to run without Dask)")
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
        client = Client(cluster)
    try:
        _check_workers(client, scheduler or "the local cluster")
        if cluster is not None:  # Ctrl-C reaches the whole process group: let this process stop them
            client.run(_ignore_sigint)
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _ignore_sigint():
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _check_workers(client, where, timeout=60):
    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        raise SolverError(f"no Dask worker joined {where} within {timeout} s") from None

    def importable():
        import pinped.sweep.run  # noqa: F401 -- what the tasks need

    try:
        client.run(importable)
    except Exception as e:  # noqa: BLE001 -- whatever the workers raise
        raise SolverError(f"the Dask workers of {where} cannot import pinped ({type(e).__name__}: {e}); "
                          "install the same pinped on every worker") from None
