"""``pinped bench robustness``: the convergence suite (:mod:`pinped.bench.robustness`)."""
import os
import time

import click

from ..bench.robustness import (CASES, FULL_CAP_S, GUESSES, MAX_ITER, PERTURBATION_SEED, QUICK_CAP_S,
    csv_text, format_row, run_case, summary, summary_text, table_text, targets)
from ..errors import InputError
from ..io import atomic


@click.command("robustness")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="result folder")
@click.option("--quick", is_flag=True, help=f"CI-sized run: fewer nodes, {QUICK_CAP_S:g} s cap per run")
@click.option("--problems", "problem_names", default=None,
              help=f"comma-separated subset of {', '.join(CASES)} [default: all]")
@click.option("--max-time", type=float, default=None,
              help=f"wall-time cap per run, s [default: {FULL_CAP_S:g}; --quick: {QUICK_CAP_S:g}]")
def robustness_cmd(out, quick, problem_names, max_time):
    """Convergence suite: every problem x initial guess x solver (pinped's globalization variants
    and IPOPT); writes DIR/robustness.csv and DIR/summary.json and prints success rates and median
    iterations per solver."""
    names = [s.strip() for s in problem_names.split(",") if s.strip()] if problem_names else list(CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        raise InputError(f"--problems: unknown problem(s) {', '.join(unknown)}; known: {', '.join(CASES)}")
    cap = max_time if max_time is not None else (QUICK_CAP_S if quick else FULL_CAP_S)
    if not cap > 0:
        raise InputError(f"--max-time {cap}: need a positive number of seconds")
    t0 = time.perf_counter()
    click.echo(f"caps per run (every solver): {MAX_ITER} iterations, wall time {cap:g} s")
    rows, notes = [], {}

    def echo(row, reference=False):
        click.echo(("reference " if reference else "") + format_row(row))

    for name in names:
        case = CASES[name]
        nodes = case.quick_nodes if quick else case.nodes
        click.echo(f"== {name}, {nodes} nodes")
        case_rows, notes[name] = run_case(case, nodes, cap, echo=echo)
        notes[name]["nodes"] = nodes
        rows += case_rows
        atomic.write_text(os.path.join(out, "robustness.csv"), csv_text(rows))  # partial results survive
    atomic.write_json(os.path.join(out, "summary.json"), {
        "solvers": summary(rows), "targets": targets(rows), "problems": notes, "cap_s": cap, "max_iter": MAX_ITER,
        "guesses": list(GUESSES),
        "perturbation_seed": PERTURBATION_SEED, "quick": bool(quick)})
    click.echo(table_text(rows))
    click.echo(summary_text(rows))
    click.echo(f"results in {out}/ (robustness.csv, summary.json); total wall time {time.perf_counter() - t0:.1f} s")
