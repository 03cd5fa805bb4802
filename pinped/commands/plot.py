"""``pinped plot DIR``: the figures of a result folder, PNG and PDF."""
import click

from ..cli import main


@main.command("plot")
@click.argument("result_dir", type=click.Path(exists=True, file_okay=False))
@click.option("--emg", type=click.Path(dir_okay=False), default=None,
              help="EMG CSV to overlay on the activations (format: docs/results.md)")
@click.option("--out", "out", type=click.Path(file_okay=False), default=None,
              help="folder for the figures (default: RESULT_DIR)")
@click.option("--side", type=click.Choice(["r", "l"]), default="r", show_default=True,
              help="leg whose muscles the activation figure shows")
def plot_cmd(result_dir, emg, out, side):
    """Write activations, tracking, convergence and sparsity figures of RESULT_DIR."""
    from ..viz.results import plot_results

    written, notes = plot_results(result_dir, out, emg, side)
    for path in written:
        click.echo(f"wrote {path}")
    for note in notes:
        click.echo(f"skipped {note}")
