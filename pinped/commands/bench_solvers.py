"""``pinped bench solvers``: the Newton solver against IPOPT (:mod:`pinped.bench.solvers`)."""
import click

from .. import progress
from ..bench.solvers import parse_options, phases, run_bench


@click.command("solvers")
@click.option("--problem", required=True, help="registry problem: simple-pedaling, pedaling")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="result folder")
@click.option("--nodes", type=int, default=None, help="number of time nodes (default: the problem's)")
@click.option("--tol", type=float, default=1e-9, show_default=True, help="pinped |E|_inf tolerance = IPOPT tolerances")
@click.option("--max-iter", type=int, default=200, show_default=True)
@click.option("--repeat", type=int, default=3, show_default=True, help="runs per solver (fastest is reported)")
@click.option("--ipopt-option", "ipopt_option", multiple=True, metavar="KEY=VALUE",
              help="extra IPOPT option for both IPOPT runs (repeatable), e.g. mu_strategy=adaptive")
@click.option("--multipliers", type=click.Choice(["default", "guess"]), default="default", show_default=True,
              help="initial multipliers: each solver's default, or the guess's (a Solution, e.g. pedaling's continuation)")
def solvers_cmd(problem, out, nodes, tol, max_iter, repeat, ipopt_option, multipliers):
    """pinped's Newton solver against IPOPT on the same NLP; writes DIR/solvers.csv and
    DIR/profile_pinped.txt and prints the wall-time ratios."""
    step, close = progress.phases(phases(repeat), f"bench solvers {problem}")
    try:
        rows = run_bench(problem, out, nodes, tol, max_iter, repeat, parse_options(ipopt_option), progress.write,
                         multipliers, step)
    finally:
        wall = close()
    click.echo(f"Total wall time {wall:.1f} s.")
    if not all(r["converged"] for r in rows):
        raise SystemExit(1)
