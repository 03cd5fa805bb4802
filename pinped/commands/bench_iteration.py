"""``pinped bench iteration``: time per iteration of the Newton solver and IPOPT (:mod:`pinped.bench.iteration`)."""
import json

import click

from .. import progress
from ..bench.iteration import PROBLEMS, phases, run, table_text
from ..errors import InputError
from ..io import atomic


@click.command("iteration")
@click.option("--problem", required=True, type=click.Choice(PROBLEMS), help="benchmark problem")
@click.option("--nodes", type=int, default=None,
              help="time nodes (default: swing-up 51, simple-pedaling 301, pedaling 201)")
@click.option("--solvers", default="newton,ipopt", show_default=True, help="comma-separated: newton, ipopt")
@click.option("--tol", type=float, default=1e-9, show_default=True, help="pinped |E|_inf tolerance = IPOPT tolerances")
@click.option("--max-iter", type=int, default=200, show_default=True)
@click.option("--guess", type=click.Choice(["default", "straight-line"]), default="default", show_default=True,
              help="initial guess: the problem's (pedaling: its continuation), or the straight line")
@click.option("--referee/--no-referee", default=True, show_default=True,
              help="swing-up: also solve the hand-written CasADi + IPOPT transcription")
@click.option("--codegen", type=click.Choice(["auto", "all", "none"]), default=None,
              help="compile the CasADi functions to C: where it pays, all, none (default: PINPED_CODEGEN, auto)")
@click.option("--dynamics", type=click.Choice(["pinocchio", "casadi", "auto"]), default=None,
              help="multibody residual: Pinocchio (FD Hessian) or CasADi (exact); default PINPED_DYNAMICS, pinocchio")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="also write the results as JSON")
def iteration_cmd(problem, nodes, solvers, tol, max_iter, guess, referee, codegen, dynamics, json_path):
    """Time per iteration of pinped's Newton solver and IPOPT on the same NLP, split into evaluation,
    derivatives, assembly, factorization, solves, line search and the rest."""
    if nodes is not None and nodes < 3:
        raise InputError(f"--nodes {nodes}: need at least 3 nodes")
    names = [s.strip() for s in solvers.split(",") if s.strip()]
    bad = [s for s in names if s not in ("newton", "ipopt")]
    if bad:
        raise InputError(f"--solvers: unknown solver '{bad[0]}' (expected newton, ipopt)")
    if "ipopt" in names:
        from ..solvers.ipopt import require_cyipopt

        require_cyipopt()
    step, close = progress.phases(phases(problem, names, referee), f"bench iteration {problem}")
    try:
        res = run(problem, nodes, names, tol, max_iter, referee, codegen, guess, dynamics, step)
    finally:
        wall = close()
    click.echo(table_text(res))
    if json_path:
        atomic.write_text(json_path, json.dumps(res, indent=1, default=float) + "\n")
        click.echo(f"results in {json_path}")
    click.echo(f"Total wall time {wall:.1f} s.")
