"""The ready-made problems by CLI name: how to build one, its default initial guess, and the
problem-specific figures added to its summary."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable


@dataclass
class Entry:
    build: Callable  # (**options) -> Problem
    guess: Callable  # (problem) -> x0, or (problem, solver) -> warm start when ``guess_by_solver``
    summarize: Callable | None = None  # (problem, solution) -> dict of extra summary fields
    guess_by_solver: bool = False  # the guess runs a solver (a continuation): the solve's own
    #: model parameters a sweep may set besides the build options, with their defaults (passed to
    #: ``make_model``)
    model_parameters: dict = field(default_factory=dict)
    make_model: Callable | None = None  # (**model parameters) -> (Model, URDF text); build(model=...)
    #: solves the built problem instead of pinped.api.solve, same arguments (e.g. a free final time)
    solve: Callable | None = None


def _simple():
    from .simple_pedaling import constant_speed_guess, simple_pedaling

    return Entry(simple_pedaling, constant_speed_guess)


def _pedaling():
    from ..model import bicycle
    from .pedaling import entry

    e = entry()
    e.model_parameters = bicycle.defaults()
    e.make_model = bicycle.sweep_model
    return e


def _walking():
    from .walking import entry

    return entry()


PROBLEMS = {"simple-pedaling": _simple, "pedaling": _pedaling, "walking": _walking}


def get(name) -> Entry:
    from ..errors import InputError

    if name not in PROBLEMS:
        raise InputError(f"unknown problem '{name}'; known: {', '.join(PROBLEMS)}")
    return PROBLEMS[name]()
