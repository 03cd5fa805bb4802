"""``pinped bench ...``: benchmarks (scaling study, solver comparison, robustness suite, iteration
cost, the whole solve command). The commands live in ``pinped.commands.bench_*``, one module per benchmark of
:mod:`pinped.bench` (which knows nothing of click); they are imported only when a ``bench``
sub-command is looked up, so ``pinped --help`` stays fast."""
import importlib

import click

from .root import main

#: module -> the click command it defines
BENCH_MODULES = {"pinped.commands.bench_scaling": "scaling_cmd", "pinped.commands.bench_solvers": "solvers_cmd",
                 "pinped.commands.bench_robustness": "robustness_cmd",
                 "pinped.commands.bench_iteration": "iteration_cmd", "pinped.commands.bench_pipeline": "pipeline_cmd"}


class LazyBenchGroup(click.Group):
    """A group that adds the commands of BENCH_MODULES when a sub-command is first looked up."""

    _loaded = False

    def _load(self):
        if LazyBenchGroup._loaded:
            return
        LazyBenchGroup._loaded = True
        for mod, name in BENCH_MODULES.items():
            try:
                self.add_command(getattr(importlib.import_module(mod), name))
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
    """Benchmarks: scaling, solvers, robustness, iteration, pipeline."""
