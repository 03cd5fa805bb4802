"""``pinped models``: the models shipped inside the package and where they are."""
import click

from .root import main


@main.command("models")
@click.option("--path", "path_of", metavar="NAME", default=None,
              help="print only the path of the shipped model NAME (with or without .urdf)")
def models_cmd(path_of):
    """List the shipped models (URDF files inside the installed package): name, path, description.
    Any command that takes a model file accepts these paths; ``pinped check model NAME`` takes the
    name."""
    from ..errors import InputError
    from ..problems import model_path, shipped_models

    if path_of is not None:
        p = model_path(path_of)
        if not p.exists():
            names = ", ".join(n for n, _, _ in shipped_models())
            raise InputError(f"pinped models --path {path_of}: no such shipped model (shipped: {names})")
        click.echo(str(p))
        return
    rows = shipped_models()
    width = max(len(n) for n, _, _ in rows)
    for name, path, desc in rows:
        click.echo(f"{name.ljust(width)}  {path}")
        if desc:
            click.echo(f"{''.ljust(width)}  {desc}")
