"""``pinped sweep SPEC --out DIR`` (run a parameter sweep) and ``pinped sweep-plot CSV`` (its figure)."""
from __future__ import annotations

import sys
from pathlib import Path

import click

from .root import main
from ..errors import InputError

#: sweep.csv columns the printed table shows after the swept parameters
TABLE = ("status", "iterations", "start", "objective", "wall_time_s")
MAX_TABLE_ROWS = 50


def table(rows, parameters) -> str:
    """Fixed-width text table of the finished points."""
    cols = ["point", *parameters, *TABLE]

    def fmt(v):
        if isinstance(v, float):
            return f"{v:.6g}"
        return str(v)

    cells = [cols] + [[fmt(r.get(c, "")) for c in cols] for r in rows]
    widths = [max(len(row[j]) for row in cells) for j in range(len(cols))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in cells)


@main.command("sweep")
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="sweep folder")
@click.option("--workers", type=click.IntRange(min=0), default=2, show_default=True,
              help="worker processes of the local Dask cluster (0: no Dask, one point after another here)")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="submit to the Dask scheduler at ADDRESS (e.g. tcp://host:8786) instead")
@click.option("--no-warm-start", is_flag=True, help="start every point from the problem's own guess")
@click.option("--limit", type=click.IntRange(min=1), default=None,
              help="solve at most N points now (rerun the same command to continue)")
@click.option("--quiet", is_flag=True, help="no progress bar and no table")
def sweep_cmd(spec, out, workers, scheduler, no_warm_start, limit, quiet):
    """Solve a ready-made problem at every point of the sweep SPEC (TOML): one result folder per
    point in DIR/points/, the table DIR/sweep.csv and the figure DIR/sweep.png. Rerunning the same
    command skips the points already solved. Exit status 1 if a point failed."""
    import time

    from ..sweep import load_spec, run_sweep
    from ..sweep.plot import plot_sweep

    from ..progress import bar

    t0 = time.perf_counter()
    s = load_spec(spec)
    with bar(total=len(s.points), desc="sweep", unit="point", disable=quiet) as b:
        def shown(done, total, failed):
            b.n = done
            b.set_postfix(failed=failed, refresh=False)
            b.refresh()

        res = run_sweep(s, out, workers=workers, scheduler=scheduler, warm_start=not no_warm_start,
                        limit=limit, progress=shown)
    out = Path(out)
    figure = ""
    if res.rows:
        try:
            plot_sweep(out / "sweep.csv", s.plot["x"], s.plot["y"], s.plot["hue"], out=out / "sweep.png")
            figure = f", figure {out / 'sweep.png'}"
        except InputError as e:
            click.echo(f"pinped: warning: no figure: {e}", err=True)
    if not quiet and res.rows:
        click.echo(table(res.rows, s.parameters) if len(res.rows) <= MAX_TABLE_ROWS
                   else f"({len(res.rows)} rows: see sweep.csv)")
    n = len(s.points)
    done = len(res.rows)
    pending = f"; {res.pending} still to solve (rerun to continue)" if res.pending else ""
    rate = (f" in {res.elapsed_s:.1f} s ({60 * len(res.solved) / res.elapsed_s:.1f} per minute)"
            if res.solved else "")
    click.echo(f"{done} of {n} points finished ({len(res.solved)} solved now{rate}, {len(res.skipped)} from an "
               f"earlier run), {done - len(res.failed)} converged, {len(res.failed)} failed{pending}; "
               f"{res.iterations} Newton iterations in all ({'cold starts' if no_warm_start else 'warm starts'}). "
               f"Table {out / 'sweep.csv'}{figure}. Total wall time {time.perf_counter() - t0:.1f} s.")
    sys.exit(1 if res.failed else 0)


@main.command("sweep-plot")
@click.argument("csv", type=click.Path(dir_okay=False))
@click.option("--x", "x", required=True, help="swept parameter on the horizontal axis")
@click.option("--y", "y", default="objective", show_default=True, help="any sweep.csv column")
@click.option("--hue", default=None, help="second swept parameter: one line per value")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="figure file (.png, .pdf, .svg)")
def sweep_plot_cmd(csv, x, y, hue, out):
    """Plot a column of a sweep.csv against one or two swept parameters."""
    from ..sweep.plot import plot_sweep

    plot_sweep(csv, x, y, hue, out=out)
    click.echo(f"Figure in {out}.")
