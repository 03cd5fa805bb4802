"""``pinped bench ...``: benchmarks (scaling study, solver comparison, robustness suite, iteration
cost). The commands live in ``pinped.commands.bench_*``, one module per benchmark of
:mod:`pinped.bench` (which knows nothing of click); they are imported only when a ``bench``
sub-command is looked up, so ``pinped --help`` stays fast."""
import importlib

import click

from .root import main

BENCH_MODULES = ("pinped.commands.bench_scaling", "pinped.commands.bench_solvers",
                 "pinped.commands.bench_robustness", "pinped.commands.bench_iteration")


class LazyBenchGroup(click.Group):
    """A group whose sub-commands register themselves when their modules are first imported."""

    _loaded = False

    def _load(self):
        if LazyBenchGroup._loaded:
            return
        LazyBenchGroup._loaded = True
        for mod in BENCH_MODULES:
            try:
                importlib.import_module(mod)
            except ModuleNotFoundError as e:
                if e.name != mod:  # a real missing dependency inside the module: report it
                    raise

    def list_commands(self, ctx):
        self._load()
        return super().list_commands(ctx)

    def get_command(self, ctx, name):
        self._load()
        return super().get_command(ctx, name)


@main.group("bench", cls=LazyBenchGroup)
def bench():
    """Benchmarks: scaling, solvers, robustness, iteration."""
