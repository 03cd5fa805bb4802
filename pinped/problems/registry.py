"""The ready-made problems by CLI name: how to build one, its default initial guess, and the
problem-specific figures added to its summary."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable


@dataclass
class Entry:
    build: Callable  # (**options) -> Problem
    guess: Callable  # (problem) -> x0, or (problem, solver, should_stop=, resume=, nlp=) -> warm start when ``guess_by_solver``
    summarize: Callable | None = None  # (problem, solution) -> dict of extra summary fields
    guess_by_solver: bool = False  # the guess runs a solver (a continuation): the solve's own
    #: model parameters a sweep may set besides the build options, with their defaults (passed to
    #: ``make_model``)
    model_parameters: dict = field(default_factory=dict)
    make_model: Callable | None = None  # (**model parameters) -> (Model, URDF text); build(model=...)
    #: (build_options of a saved summary) -> the build options that rebuild the problem it was
    #: solved for (fills in options that older versions did not record, with their defaults then)
    saved_options: Callable | None = None
    #: solves the built problem instead of pinped.api.solve, same arguments (e.g. a free final time)
    solve: Callable | None = None


def _simple():
    from .simple_pedaling import constant_speed_guess, simple_pedaling

    return Entry(simple_pedaling, constant_speed_guess)


def _pedaling():
    """Build, the continuation as the initial guess, the pedaling summary; the bicycle-rider's
    fit parameters as model parameters of a sweep."""
    from ..model import bicycle
    from .pedaling import build, saved_options, summarize
    from .pedaling_continuation import continuation

    return Entry(build, continuation, summarize, guess_by_solver=True, model_parameters=bicycle.defaults(),
                 make_model=bicycle.sweep_model, saved_options=saved_options)


def _walking():
    """Moco's example2DWalking prediction (:mod:`pinped.problems.walking`), its own solve."""
    from .walking import build, guess, solve, summarize

    return Entry(build=build, guess=guess, summarize=summarize, solve=solve)


PROBLEMS = {"simple-pedaling": _simple, "pedaling": _pedaling, "walking": _walking}


def get(name) -> Entry:
    from ..errors import InputError

    if name not in PROBLEMS:
        raise InputError(f"unknown problem '{name}'; known: {', '.join(PROBLEMS)}")
    return PROBLEMS[name]()
