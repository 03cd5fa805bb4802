"""``pinped play DIR``: play a solved motion in the browser (meshcat), live or as an HTML file."""
import click

from .root import main


@main.command("play")
@click.argument("result_dir", type=click.Path(exists=True, file_okay=False))
@click.option("--html", "html", type=click.Path(dir_okay=False), default=None,
              help="write a standalone HTML animation to this file instead of serving it live")
@click.option("--loops", type=click.IntRange(min=1), default=None,
              help="live: stop after this many cycles (default: until Ctrl-C)")
def play_cmd(result_dir, html, loops):
    """Play the motion of RESULT_DIR in a loop at real time: a meshcat viewer on 127.0.0.1
    (open the printed URL), or with --html a file that plays in any browser without a server."""
    from ..solution import Solution
    from ..viz.playback import play_live, write_html

    sol = Solution.load(result_dir)
    if html:
        click.echo(f"wrote {write_html(sol, html)}")
        return
    try:
        play_live(sol, loops=loops, echo=click.echo)
    except KeyboardInterrupt:
        click.echo("stopped")
