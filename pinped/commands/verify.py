"""``pinped verify DIR``: re-integrate a result under its solved controls (pinped.verify): the
local check interval by interval, with a verdict, and the open-loop drift (a sensitivity figure)."""
import math

import click

from .root import main


@main.command("verify")
@click.argument("result_dir", type=click.Path(exists=True, file_okay=False))
@click.option("--tol-q", type=float, default=1e-3, show_default=True,  # pinped.verify.TOL_Q (not imported: fast --help)
              help="local check: largest allowed local error of a coordinate per interval (rad)")
@click.option("--tol-a", type=float, default=1e-2, show_default=True,  # pinped.verify.TOL_A
              help="local check: largest allowed local error of an activation per interval")
@click.option("--open-loop/--no-open-loop", default=True, show_default=True,
              help="also simulate the whole window open loop (slow; a sensitivity figure)")
@click.option("--quiet", is_flag=True, help="no progress bars")
def verify_cmd(result_dir, tol_q, tol_a, open_loop, quiet):
    """Re-integrate the equations of motion of RESULT_DIR's problem under its solved controls:
    each interval from its collocated start node (the local check: PASS when every local error is
    within the tolerances) and, with --open-loop, the whole window from the initial state (drift:
    how sensitive the motion is to its controls, not a check). The figures go to
    RESULT_DIR/summary.json (local_check, forward_simulation_error). Exit 0 on PASS, 1 on FAIL."""
    import sys
    import time

    from tqdm import tqdm

    t_start = time.perf_counter()

    from ..verify import verify

    bars = {}

    def progress(stage, done, total):
        if quiet:
            return
        bar = bars.get(stage)
        if bar is None:
            unit, fmt = ("interval", None) if stage == "local" else (
                "s", "{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]")
            bar = bars[stage] = tqdm(total=total, desc=stage, unit=unit, leave=False, bar_format=fmt,
                                     file=sys.stderr)
        bar.update(max(0.0, min(done, total)) - bar.n)

    try:
        r = verify(result_dir, open_loop=open_loop, tol_q=tol_q, tol_a=tol_a, progress=progress)
    finally:
        for bar in bars.values():
            bar.close()
    loc = r["local"]
    wq, wa = loc["worst_q"], loc["worst_activation"]
    click.echo(f"local check ({loc['intervals']} intervals, each re-integrated from its start node; "
               f"{loc['integrator']}):")
    click.echo(f"  q: max {loc['q_max_rad']:.3e} rad ({wq['variable']}, interval {wq['interval']} at "
               f"t = {wq['t_s']:.3g} s), median {loc['q_median_rad']:.3e} rad; tolerance {tol_q:g} rad")
    if wa is not None:
        click.echo(f"  activation: max {loc['activation_max']:.3e} ({wa['variable']}, interval {wa['interval']} at "
                   f"t = {wa['t_s']:.3g} s), median {loc['activation_median']:.3e}; tolerance {tol_a:g}")
    click.echo(f"  v: max {loc['v_max_rad_s']:.3e} rad/s, median {loc['v_median_rad_s']:.3e} rad/s "
               "(reported, no tolerance)")
    click.echo(f"  {loc['intervals_over_tolerance']} of {loc['intervals']} intervals over a tolerance")
    ol = r["open_loop"]
    if ol is not None and not math.isfinite(ol["forward_simulation_error"]):
        click.echo(f"open-loop drift over {ol['simulated_s']:.3g} s: the simulated motion is not finite "
                   f"(forward_simulation_error null in {result_dir}/summary.json)")
    elif ol is not None:
        worst = max(ol["q_max_error_rad"], key=ol["q_max_error_rad"].get)
        click.echo(f"open-loop drift over {ol['simulated_s']:.3g} s (sensitivity to the controls, not a check): "
                   f"max |q_sim - q| {ol['forward_simulation_error']:.3e} rad ({worst}), "
                   f"RMS {ol['q_rms_error_rad']:.3e} rad, max activation deviation "
                   f"{ol['activation_max_error']:.3e}; after the first interval {ol['error_by_node_rad'][1]:.3e} rad")
    click.echo(f"written to {result_dir}/summary.json")
    click.echo(f"local check: {'PASS' if loc['passed'] else 'FAIL'}; total wall time "
               f"{time.perf_counter() - t_start:.1f} s")
    sys.exit(0 if loc["passed"] else 1)
