"""``pinped model bicycle-rider``: generate the bicycle-rider with bike-fit parameters, checked."""
import click

from .root import main
from ..bike_fit import LIMITS, PARAMETERS, UNITS, BikeFit

HELP = {"seat_height": "hip joint centres above the crank axis",
        "seat_setback": "hip joint centres behind the crank axis",
        "crank_length": "crank arm length",
        "cleat_x": "pedal spindle on the foot, anterior of the MTP joint centre (foot frame)",
        "cleat_y": "pedal spindle on the foot, above the MTP joint centre (foot frame)",
        "thigh_scale": "thigh length factor", "shank_scale": "shank length factor",
        "foot_scale": "foot length factor"}


@main.group("model")
def model_group():
    """Generate models from named parameters."""


def _fit_options(f):
    for name in reversed(PARAMETERS):
        default = BikeFit.__dataclass_fields__[name].default
        lo, hi = LIMITS[name]
        unit = "" if UNITS[name] == "factor" else f" ({UNITS[name]})"
        f = click.option(f"--{name.replace('_', '-')}", name, type=float, default=default, show_default=True,
                         help=f"{HELP[name]}{unit}, {lo:g} .. {hi:g}")(f)
    return f


@model_group.command("bicycle-rider")
@_fit_options
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="URDF file to write")
@click.option("--no-check", is_flag=True, help="write without checking the crank revolution")
def bicycle_rider_cmd(out, no_check, **fit):
    """Write the bicycle-rider URDF with these bike-fit parameters (defaults: the shipped
    models/bicycle_rider.urdf). The model is checked first: the feet must follow the pedaling
    problem's reference pedal angles over a whole crank revolution with every leg joint within its
    range (the range the muscle paths were fitted on); otherwise nothing is written (exit 2)."""
    from ..model.bicycle import make_bicycle_rider

    _, report = make_bicycle_rider(BikeFit(**fit), out=out, check=not no_check)
    for line in report.lines() if report else []:
        click.echo(line)
    click.echo(f"wrote {out}")
