"""Benchmark of the full pedaling solve at the defaults (2 cycles, dt = 0.01 s, 201 nodes, 60 rpm,
120 J/cycle): wall and CPU time, set-up time, peak memory, iterations and continuation steps, and a
cProfile summary of where the time goes.

    python tools/bench_pedaling.py [--out DIR] [--no-profile] [--top 25] [--no-ipopt] [build options]

With ``--out`` the result folder is written as ``pinped solve pedaling`` writes it, then checked with
``pinped verify`` (forward simulation). Build options: ``--cycles``, ``--dt``, ``--periodic``.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import resource
import time


def run(args):
    from pinped import pipeline
    from pinped.problems import pedaling
    from pinped.solvers.newton import NewtonOptions
    from pinped.transcription import Transcription

    t0, c0 = time.perf_counter(), time.process_time()
    problem = pedaling.build(cycles=args.cycles, dt=args.dt, periodic=args.periodic)
    t_build = time.perf_counter() - t0
    ts = time.perf_counter()
    nlp = Transcription(problem)
    t_transcribe = time.perf_counter() - ts
    del nlp
    sol = pipeline.run("pedaling", problem=problem, newton=NewtonOptions(verbose=False),
                       solver="ipopt" if args.ipopt else "newton")
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return problem, sol, dict(wall_s=wall, cpu_s=cpu, build_s=t_build, transcription_s=t_transcribe)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=None, help="write the result folder here and verify it")
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--top", type=int, default=25, help="profile rows (by cumulative time)")
    ap.add_argument("--ipopt", action="store_true", help="the referee path: the continuation's steps and the final solve by IPOPT")
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--periodic", action="store_true")
    args = ap.parse_args()
    prof = None if args.no_profile else cProfile.Profile()
    if prof:
        prof.enable()
    problem, sol, times = run(args)
    if prof:
        prof.disable()
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB
    e = sol.extra
    steps = e["continuation"]
    guess_s = steps[0]["wall_time_s"]
    report = dict(
        converged=sol.converged, status=sol.status, nodes=sol.nodes, unknowns=sol.unknowns,
        primal_unknowns=sol.primal_unknowns, max_constraint_violation=sol.max_constraint_violation,
        objective=sol.objective, goal_values=sol.goal_values, cadence_rpm=e["cadence_rpm"],
        work_last_cycle_J=e["work_last_cycle_J"], work_per_revolution_J=e["work_per_revolution_J"],
        pedal_angle_rms_deg=e["pedal_angle_rms_deg"],
        symmetry_error=e["symmetry_error"], final_newton_iterations=sol.iterations,
        convergence_order=e["convergence_order"], final_solve_s=sol.wall_time_s,
        continuation=[{k: r[k] for k in ("step", "solver", "converged", "iterations", "wall_time_s")} for r in steps],
        setup_s=times["build_s"] + times["transcription_s"] + guess_s, peak_memory_MB=peak_mb, **times)
    if args.out:
        sol.save(args.out)
        from pinped.verify import verify

        tv = time.perf_counter()
        r = verify(args.out)
        report["local_check_passed"] = r["local"]["passed"]
        report["local_q_max_rad"] = r["local"]["q_max_rad"]
        report["local_activation_max"] = r["local"]["activation_max"]
        report["forward_simulation_error"] = r["open_loop"]["forward_simulation_error"]
        report["verify_s"] = time.perf_counter() - tv
    print(json.dumps(report, indent=2))
    if prof:
        s = io.StringIO()
        pstats.Stats(prof, stream=s).sort_stats("cumulative").print_stats(args.top)
        print(s.getvalue())


if __name__ == "__main__":
    main()
