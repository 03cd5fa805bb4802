"""``pinped bench scaling``: collocation against the shooting baseline (:mod:`pinped.bench.scaling`)."""
import os
import time

import click

from ..bench.scaling import (FULL_CAP_S, FULL_NODES, QUICK_CAP_S, QUICK_NODES, RELATIVE_TARGET, csv_text,
    loglog_slope, parse_nodes, plot_png, run_one, table_text, versions, warm_up)
from ..errors import InputError
from ..io import atomic
from ..progress import bar, write


@click.command("scaling")
@click.option("--nodes", default=None,
              help=f"comma-separated node counts [default: {FULL_NODES}; --quick: {QUICK_NODES}]")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="result folder")
@click.option("--quick", is_flag=True, help=f"CI-sized run: nodes {QUICK_NODES}, {QUICK_CAP_S:g} s shooting cap")
@click.option("--max-time", type=float, default=None,
              help=f"shooting wall-time cap per node count, s [default: {FULL_CAP_S:g}; --quick: {QUICK_CAP_S:g}]")
@click.option("--max-iter", type=int, default=100000, show_default=True, help="shooting L-BFGS-B iteration cap")
def scaling_cmd(nodes, out, quick, max_time, max_iter):
    """Collocation vs the numerical-gradient method on simple pedaling, as paper Fig. 2:
    writes DIR/scaling.csv, DIR/scaling.png, DIR/summary.json and prints the table."""
    node_list = parse_nodes(nodes or (QUICK_NODES if quick else FULL_NODES))
    cap = max_time if max_time is not None else (QUICK_CAP_S if quick else FULL_CAP_S)
    if not cap > 0 or max_iter < 1:
        raise InputError("--max-time and --max-iter must be positive")
    t_start = time.perf_counter()
    warm_up()
    rows = []
    for n in node_list:
        write(f"nodes {n}: collocation, then shooting (cap {cap:g} s, {max_iter} iterations) ...")
        with bar(desc=f"  shooting, {n} nodes", unit="it", leave=False) as shooting:
            def shown(elapsed, objective, shooting=shooting):
                shooting.set_postfix_str(f"J {objective:.6g}, {elapsed:.0f} of {cap:g} s cap", refresh=False)
                shooting.update()

            rows.append(run_one(n, cap, max_iter, progress=shown))
        r = rows[-1]
        write(f"  collocation {r['collocation_s']:.3f} s, J = {r['collocation_objective']:.8g}; shooting "
              f"{r['shooting_s']:.1f} s, J = {r['shooting_objective']:.8g} ({r['shooting_status']})")
        atomic.write_text(os.path.join(out, "scaling.csv"), csv_text(rows))  # partial results survive
    slope = loglog_slope([r["nodes"] for r in rows], [r["collocation_s"] for r in rows])
    plot_png(rows, os.path.join(out, "scaling.png"))
    atomic.write_json(os.path.join(out, "summary.json"), {
        "collocation_loglog_slope": slope,
        "shooting_loglog_slope": loglog_slope([r["nodes"] for r in rows], [r["shooting_s"] for r in rows]),
        "relative_target": RELATIVE_TARGET, "shooting_max_time_s": cap, "shooting_max_iter": max_iter,
        "nodes": node_list, "versions": versions()})
    click.echo(table_text(rows))
    if slope is not None:
        click.echo(f"collocation time ~ nodes^{slope:.2f} (least-squares slope of log time against log nodes)")
    click.echo(f"results in {out}/ (scaling.csv, scaling.png, summary.json); total wall time "
               f"{time.perf_counter() - t_start:.1f} s")
