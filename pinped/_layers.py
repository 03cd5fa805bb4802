"""The layers of pinped, bottom to top; a module imports only from its own layer or the ones below
it, and never in a cycle (``tests/test_layers.py`` walks the import graph, function-level imports
included; docs/method.md shows the same table).

Each entry: (layer name, module prefixes, what it holds). A module belongs to the layer of the
longest prefix that matches its dotted name.
"""
from __future__ import annotations

LAYERS = (
    ("base", ("pinped", "pinped.errors", "pinped.io", "pinped.bike_fit"),
     "errors; file formats (atomic writes, CSV and JSON reading, .sto, CSV exports, result folders)"),
    ("muscles", ("pinped.muscles",),
     "Hill curves, activation dynamics, path geometry on a kinematics object"),
    ("model", ("pinped.model",),
     "URDF + pinped tags -> immutable Model; symbolic kinematics; ModelFunctions (compiled CasADi)"),
    ("problem", ("pinped.goals", "pinped.problem", "pinped.links", "pinped.reference", "pinped.guess",
                 "pinped.contact"),
     "what to optimize: goals, loads (contact forces among them), bounds, links, generic initial guesses"),
    ("transcription", ("pinped.transcription",),
     "time grid, variable layout, defects, quadrature, sparse derivatives -> an NLP"),
    ("solvers", ("pinped.solvers",),
     "augmented-Lagrangian Newton, its linear algebra, IPOPT adapter: see only an NLP"),
    ("solution", ("pinped.solution", "pinped.api", "pinped.options", "pinped.warmstart", "pinped.describe",
                  "pinped.free_time"),
     "Solution; solve(problem) = transcription + guess + solver + packaging; warm starts"),
    ("outputs", ("pinped.viz",),
     "figures, meshcat playback"),
    ("applications", ("pinped.pipeline", "pinped.problems", "pinped.bench", "pinped.sweep",
                      "pinped.verify", "pinped.result_figures", "pinped.shooting", "pinped.model.bicycle"),
     "ready-made problems with guesses and continuations, the bicycle-rider generator (fitted to the "
     "pedaling problem), the solve pipeline, result figures, benchmarks, sweeps"),
    ("cli", ("pinped.cli", "pinped.commands", "pinped.__main__", "pinped.progress"),
     "the pinped command and its progress bars; the only layer that imports click or prints"),
)

#: the only layers that may import click
CLICK_LAYERS = ("cli",)

#: modules whose importlib imports on attribute access are no edges: ``pinped/__init__`` names the
#: public API (``pinped.solve``, ``pinped.Problem``, ...) lazily; every module imports that package
#: first, so it sits at the bottom and imports nothing else when loaded
FACADES = ("pinped",)


def layer_of(module: str) -> int:
    """Index in LAYERS of the layer holding the dotted ``module`` name (longest matching prefix)."""
    best, best_len = None, -1
    for i, (_, prefixes, _) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best_len:
                best, best_len = i, len(p)
    if best is None:
        raise KeyError(f"{module}: in no layer of pinped._layers.LAYERS")
    return best
