"""The ready-made problems by CLI name: how to build one, its default initial guess, and the
problem-specific figures added to its summary."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass
class Entry:
    build: Callable  # (**options) -> Problem
    guess: Callable  # (problem) -> x0
    summarize: Callable | None = None  # (problem, solution) -> dict of extra summary fields


def _simple():
    from .simple_pedaling import constant_speed_guess, simple_pedaling

    return Entry(simple_pedaling, constant_speed_guess)


def _pedaling():
    from .pedaling import entry

    return entry()


PROBLEMS = {"simple-pedaling": _simple, "pedaling": _pedaling}


def get(name) -> Entry:
    from ..errors import InputError

    if name not in PROBLEMS:
        raise InputError(f"unknown problem '{name}'; known: {', '.join(PROBLEMS)}")
    return PROBLEMS[name]()
