"""``pinped bench pipeline``: the whole solve command, Newton against IPOPT (:mod:`pinped.bench.pipeline`)."""
import json
import os

import click

from ..bench.pipeline import csv_text, run, table_text
from ..errors import InputError
from ..io import atomic


@click.command("pipeline")
@click.option("--problem", default="pedaling", show_default=True, help="ready-made problem of `pinped solve`")
@click.option("--out", required=True, type=click.Path(file_okay=False), help="folder of the runs and the results")
@click.option("--repeat", type=int, default=3, show_default=True, help="counted runs of each solver")
@click.option("--warmup", type=int, default=1, show_default=True, help="runs of each solver first, not counted")
@click.option("--nodes", type=int, default=None, help="passed to `pinped solve --nodes`")
def pipeline_cmd(problem, out, repeat, warmup, nodes):
    """The whole `pinped solve PROBLEM` with pinped's Newton method against `--solver ipopt`, each
    a separate process, in turn: wall time, CPU time, peak memory and the ratio run by run."""
    from ..problems import registry
    from ..solvers.ipopt import require_cyipopt

    if repeat < 1 or warmup < 0:
        raise InputError(f"--repeat {repeat} / --warmup {warmup}: need at least one counted run and no negative warm-up")
    registry.get(problem)  # an unknown problem: the registry's one-line error
    require_cyipopt()
    extra = ["--nodes", str(nodes)] if nodes is not None else []
    os.makedirs(out, exist_ok=True)
    res = run(problem, out, repeat, warmup, extra, progress=lambda label: click.echo(f"  {label} ...", err=True))
    atomic.write_text(os.path.join(out, "pipeline.csv"), csv_text(res["rows"]))
    atomic.write_text(os.path.join(out, "summary.json"), json.dumps(res, indent=1, default=float) + "\n")
    click.echo(table_text(res))
    click.echo(f"results in {out}/ (pipeline.csv, summary.json)")
