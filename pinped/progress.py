"""Progress bars for long commands (tqdm on stderr): redrawn twice a second on a terminal, every
30 s when stderr is a file or a pipe (a CI log), so that a long run shows it is alive without
flooding the log."""
import sys

#: seconds between redraws: (terminal, file or pipe)
REDRAW_S = (0.5, 30.0)


def bar(**kwargs):
    """A ``tqdm`` progress bar on stderr; keyword arguments are tqdm's."""
    from tqdm import tqdm

    tty = hasattr(sys.stderr, "isatty") and sys.stderr.isatty()
    kwargs.setdefault("mininterval", REDRAW_S[0] if tty else REDRAW_S[1])
    kwargs.setdefault("dynamic_ncols", True)
    return tqdm(file=sys.stderr, **kwargs)


def write(line: str):
    """Print a line to stdout without breaking a progress bar on the terminal."""
    from tqdm import tqdm

    tqdm.write(line, file=sys.stdout)


def phases(total: int, desc: str):
    """(callback, close) for a command of ``total`` phases: ``callback(label)`` advances a bar as
    each phase starts (the label shown beside it); ``close()`` ends the bar and returns the wall
    time since the first call (s)."""
    import time

    b = bar(total=total, desc=desc, unit="phase")
    t0, seen = time.perf_counter(), [0]

    def callback(label):
        if seen[0]:
            b.update(1)
        seen[0] += 1
        b.set_postfix_str(label, refresh=True)

    def close():
        b.update(total - b.n)
        b.close()
        return time.perf_counter() - t0

    return callback, close
