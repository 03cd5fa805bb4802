"""``pinped plot DIR``: the figures of a result folder, PNG and PDF; ``pinped plot DIR/sweep.csv
--x PARAM --y COLUMN [--hue PARAM]``: a summary column of a sweep against its parameters."""
from pathlib import Path

import click

from .root import main
from ..errors import InputError


@main.command("plot")
@click.argument("target", type=click.Path(exists=True))
@click.option("--emg", type=click.Path(dir_okay=False), default=None,
              help="EMG CSV to overlay on the activations (format: docs/results.md; default: the shipped "
                   "table of published on/off angles, pinped/data/emg_onoff_literature.csv)")
@click.option("--no-emg", is_flag=True, help="no EMG overlay on the activations")
@click.option("--out", "out", type=click.Path(), default=None,
              help="folder for the figures (default: the result folder); for a sweep CSV, the figure file")
@click.option("--side", type=click.Choice(["r", "l"]), default="r", show_default=True,
              help="leg whose muscles the activation figure shows")
@click.option("--x", "x", default=None, help="sweep CSV: the parameter on the x axis")
@click.option("--y", "y", default="objective", show_default=True, help="sweep CSV: the column to plot")
@click.option("--hue", default=None, help="sweep CSV: one line per value of this parameter")
def plot_cmd(target, emg, no_emg, out, side, x, y, hue):
    """Write the figures of a result folder TARGET, or plot a sweep CSV TARGET."""
    if Path(target).is_file():
        from ..sweep.plot import plot_sweep

        if x is None:
            raise InputError(f"{target}: plotting a sweep CSV needs --x PARAMETER")
        fig_path = Path(out) if out else Path(target).with_name(f"{Path(target).stem}_{y}_vs_{x}.png")
        plot_sweep(target, x, y, hue, out=fig_path)
        click.echo(f"wrote {fig_path}")
        return
    from ..result_figures import plot_results

    written, notes = plot_results(target, out, None if no_emg else emg, side, literature_emg=not no_emg)
    for path in written:
        click.echo(f"wrote {path}")
    for note in notes:
        click.echo(f"skipped {note}")
