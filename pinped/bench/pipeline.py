"""``pinped bench pipeline``: the whole ``pinped solve PROBLEM`` command with pinped's Newton method
against the same command with ``--solver ipopt`` (for pedaling: the continuation and the final solve
through IPOPT, the referee path), each a separate process, run in turn (Newton, IPOPT, Newton, ...)
so that a drift of the machine's speed falls on both alike.

Per run: the process's wall time (s), its CPU time (user + system, s) and peak resident memory
(MiB), from ``os.wait4`` of the child (the operating system's accounting of that process alone),
and from its ``summary.json``: converged, total_iterations, objective. A run's output folder is
``OUT/<solver>_<k>``. The ratio wall(Newton) / wall(IPOPT) is taken run by run (the k-th Newton run
against the k-th IPOPT run) and summarized by its median, min and max. Warm-up runs (``warmup`` of
each, first) are not counted: the first run on a new model compiles its generated code.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

#: solver -> the extra arguments of ``pinped solve``
SOLVER_ARGS = {"newton": [], "ipopt": ["--solver", "ipopt", "--max-iter", "1000"]}
CSV_COLUMNS = ("solver", "run", "counted", "wall_s", "cpu_s", "peak_mib", "exit_code", "converged",
               "total_iterations", "objective")


def command(problem, solver, out, extra=()):
    """The ``pinped solve`` command line of one run (this Python, ``-m pinped``)."""
    return [sys.executable, "-m", "pinped", "solve", problem, *SOLVER_ARGS[solver], *extra, "--quiet",
            "--out", str(out)]


def run_once(cmd, env=None) -> dict:
    """Run ``cmd`` as a child process (output discarded); its wall time, CPU time and peak memory."""
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here, so that Popen does not wait again
    return dict(wall_s=wall, cpu_s=usage.ru_utime + usage.ru_stime, peak_mib=usage.ru_maxrss / 1024.0,
                exit_code=proc.returncode)


def _summary(out) -> dict:
    try:
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
    except (OSError, ValueError):
        return dict(converged=False, total_iterations=None, objective=None)
    return dict(converged=bool(s.get("converged")), total_iterations=s.get("total_iterations"),
                objective=s.get("objective"))


def run(problem, out, repeat=3, warmup=1, extra=(), progress=None) -> dict:
    """``warmup`` + ``repeat`` runs of each solver in turn; returns {'rows': [...], 'summary': ...,
    'load_average': (before, after)}. ``progress(label)`` is called before each run."""
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    load0 = os.getloadavg()
    rows = []
    for k in range(warmup + repeat):
        for solver in SOLVER_ARGS:
            folder = os.path.join(out, f"{solver}_{k}")
            if progress:
                progress(f"{solver} {k + 1 - warmup}" if k >= warmup else f"{solver} warm-up")
            row = dict(solver=solver, run=k, counted=k >= warmup, **run_once(command(problem, solver, folder, extra), env))
            row.update(_summary(folder))
            rows.append(row)
    return dict(problem=problem, repeat=repeat, warmup=warmup, extra=list(extra), rows=rows,
                summary=summarize(rows), load_average=[list(load0), list(os.getloadavg())])


def _spread(values):
    v = np.asarray(values, float)
    return dict(median=float(np.median(v)), min=float(v.min()), max=float(v.max())) if len(v) else None


def summarize(rows) -> dict:
    """Per solver: median / min / max of wall, CPU and peak memory over the counted runs, the
    converged count and the iterations; and the run-by-run ratio wall(newton) / wall(ipopt)."""
    counted = [r for r in rows if r["counted"]]
    out = {}
    for solver in SOLVER_ARGS:
        rs = [r for r in counted if r["solver"] == solver]
        out[solver] = dict(runs=len(rs), converged=sum(r["converged"] for r in rs),
                           iterations=sorted({r["total_iterations"] for r in rs if r["total_iterations"] is not None}),
                           objective=sorted({r["objective"] for r in rs if r["objective"] is not None}),
                           **{k: _spread([r[k] for r in rs]) for k in ("wall_s", "cpu_s", "peak_mib")})
    newton = {r["run"]: r["wall_s"] for r in counted if r["solver"] == "newton"}
    ipopt = {r["run"]: r["wall_s"] for r in counted if r["solver"] == "ipopt"}
    out["wall_ratio_newton_over_ipopt"] = _spread([newton[k] / ipopt[k] for k in newton if k in ipopt])
    return out


def csv_text(rows) -> str:
    lines = [",".join(CSV_COLUMNS)]
    lines += [",".join("" if r.get(c) is None else str(r.get(c)) for c in CSV_COLUMNS) for r in rows]
    return "\n".join(lines) + "\n"


def table_text(res) -> str:
    """The printed summary."""
    s = res["summary"]

    def fmt(d, unit="s", digits=1):
        return "-" if d is None else f"{d['median']:.{digits}f} {unit} ({d['min']:.{digits}f}-{d['max']:.{digits}f})"

    lines = [f"pinped solve {res['problem']} {' '.join(res['extra'])}".rstrip()
             + f": Newton against --solver ipopt, in turn, {res['repeat']} counted runs each after "
             f"{res['warmup']} warm-up; load average {res['load_average'][0][0]:.2f} before, "
             f"{res['load_average'][1][0]:.2f} after",
             f"{'solver':8} {'converged':>9} {'iterations':>12} {'wall, median (min-max)':>26} "
             f"{'CPU':>24} {'peak memory':>26}"]
    for solver in SOLVER_ARGS:
        d = s[solver]
        its = "/".join(str(i) for i in d["iterations"]) or "-"
        lines.append(f"{solver:8} {d['converged']:>4}/{d['runs']:<4} {its:>12} {fmt(d['wall_s']):>26} "
                     f"{fmt(d['cpu_s']):>24} {fmt(d['peak_mib'], 'MiB', 0):>26}")
    r = s["wall_ratio_newton_over_ipopt"]
    lines.append("wall(newton) / wall(ipopt), run by run: " + ("-" if r is None else
                 f"{r['median']:.3f} (min {r['min']:.3f}, max {r['max']:.3f})"))
    return "\n".join(lines)
