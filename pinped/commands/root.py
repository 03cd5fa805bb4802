"""The root ``pinped`` click group; the sub-command modules of :mod:`pinped.commands` and
:mod:`pinped.cli` add their commands to it."""
import click

from .. import __version__


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", "-V", prog_name="pinped", message="%(prog)s %(version)s")
def main():
    """pinped: predictive neuromuscular optimal control by second-order direct collocation."""
