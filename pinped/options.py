"""Solver options checked where they enter pinped (the API's ``solve``, the CLI, the sweep spec),
so that a bad value is a one-line error before the solve starts, never an assertion, a run to the
iteration cap or a "converged" initial guess.

Rules: ``tol`` a finite number > 0; ``max_iter`` an integer >= 0; ``r_u``, ``mu_min``,
``delta_init``, ``delta_max`` finite numbers > 0; ``armijo`` in (0, 1); ``min_step`` and
``short_step`` in (0, 1]; ``watchdog_trigger`` and ``watchdog_steps`` integers >= 1;
``delta_tiny``, ``lm_floor``, ``check_shift`` and ``switch_delta`` finite numbers > 0;
``filter_gamma_theta`` and ``filter_gamma_f`` in (0, 1); ``switch_s_theta`` a number > 1 and
``switch_s_f`` a number >= 1 (Waechter & Biegler 2006, sec. 2.3);
``globalization`` "filter" or "none"; ``linear_solver`` "superlu", "ldl" or "banded"; flags true or
false. Any other NewtonOptions field must have the type of its default. IPOPT options:
``tol`` and ``max_iter`` as above, every value a string, an integer or a finite number.
"""
from __future__ import annotations

import math
from dataclasses import fields
from numbers import Integral, Real

from .errors import SolverError


def _number(v):
    return isinstance(v, Real) and not isinstance(v, bool)


def _integer(v):
    return isinstance(v, Integral) and not isinstance(v, bool)


def _finite(v):
    return _number(v) and math.isfinite(v)


#: field -> (test, what is expected)
NEWTON_RULES = {
    "tol": (lambda v: _finite(v) and v > 0, "a finite number > 0"),
    "max_iter": (lambda v: _integer(v) and v >= 0, "an integer >= 0"),
    "r_u": (lambda v: _finite(v) and v > 0, "a finite number > 0"),
    "mu_min": (lambda v: _finite(v) and v > 0, "a finite number > 0"),
    "delta_init": (lambda v: _finite(v) and v > 0, "a finite number > 0"),
    "delta_max": (lambda v: _finite(v) and v > 0, "a finite number > 0"),
    "armijo": (lambda v: _finite(v) and 0 < v < 1, "a number in (0, 1)"),
    "min_step": (lambda v: _finite(v) and 0 < v <= 1, "a number in (0, 1]"),
    "globalization": (lambda v: v in ("filter", "none"), "'filter' or 'none'"),
    "linear_solver": (lambda v: v in ("auto", "superlu", "ldl", "banded"), "'auto', 'superlu', 'ldl' or 'banded'"),
    "watchdog_trigger": (lambda v: _integer(v) and v >= 1, "an integer >= 1"),
    "watchdog_steps": (lambda v: _integer(v) and v >= 1, "an integer >= 1"),
    "short_step": (lambda v: _finite(v) and 0 < v <= 1, "a number in (0, 1]"),
    "delta_tiny": (lambda v: _finite(v) and v > 0, "a finite number > 0"),
    "lm_floor": (lambda v: _finite(v) and v > 0, "a finite number > 0"),
    "check_shift": (lambda v: _finite(v) and v > 0, "a finite number > 0"),
    "filter_gamma_theta": (lambda v: _finite(v) and 0 < v < 1, "a number in (0, 1)"),
    "filter_gamma_f": (lambda v: _finite(v) and 0 < v < 1, "a number in (0, 1)"),
    "switch_delta": (lambda v: _finite(v) and v > 0, "a finite number > 0"),
    "switch_s_theta": (lambda v: _finite(v) and v > 1, "a number > 1"),
    "switch_s_f": (lambda v: _finite(v) and v >= 1, "a number >= 1"),
}


def _by_default(default):
    if isinstance(default, bool):
        return lambda v: isinstance(v, bool), "true or false"
    if isinstance(default, int):
        return lambda v: _integer(v), "an integer"
    if isinstance(default, float):
        return lambda v: _finite(v), "a finite number"
    if isinstance(default, str):
        return lambda v: isinstance(v, str), "a string"
    return lambda v: True, "a value"


def newton_problems(values: dict) -> list:
    """[(field, value, expected)] of the entries of ``values`` (NewtonOptions fields) that break
    the rules; unknown fields are reported as such."""
    from .solvers.newton import NewtonOptions

    defaults = {f.name: f.default for f in fields(NewtonOptions)}
    bad = []
    for k, v in values.items():
        if k not in defaults:
            bad.append((k, v, f"a NewtonOptions field ({', '.join(defaults)})"))
            continue
        test, what = NEWTON_RULES.get(k, _by_default(defaults[k]))
        try:
            ok = bool(test(v))
        except TypeError:
            ok = False
        if not ok:
            bad.append((k, v, what))
    return bad


def check_newton_options(opts, name=lambda f: f"NewtonOptions.{f}"):
    """SolverError for the first field of ``opts`` (a NewtonOptions or a dict of fields) that
    breaks the rules; ``name(field)`` is how the message names it (e.g. ``--max-iter``)."""
    values = opts if isinstance(opts, dict) else {f.name: getattr(opts, f.name) for f in fields(opts)}
    bad = newton_problems(values)
    if bad:
        k, v, what = bad[0]
        raise SolverError(f"{name(k)} = {_show(v)}: expected {what}")


def check_ipopt_options(opts, name=lambda k: f"IPOPT option '{k}'"):
    """SolverError for a bad IPOPT option of the dict ``opts`` (None: IPOPT's defaults)."""
    if opts is None or not isinstance(opts, dict):
        return  # solve_ipopt reports options of the wrong kind, NewtonOptions are checked as such
    for k, v in opts.items():
        if k == "tol" and not NEWTON_RULES["tol"][0](v):
            raise SolverError(f"{name(k)} = {_show(v)}: expected {NEWTON_RULES['tol'][1]}")
        if k == "max_iter" and not NEWTON_RULES["max_iter"][0](v):
            raise SolverError(f"{name(k)} = {_show(v)}: expected {NEWTON_RULES['max_iter'][1]}")
        if not (isinstance(v, str) or _integer(v) or _finite(v)):
            raise SolverError(f"{name(k)} = {_show(v)}: expected a string, an integer or a finite number")


def check_options(solver, options):
    """The checks of ``solve(problem, solver, options=...)``."""
    from .solvers.newton import NewtonOptions

    if isinstance(options, NewtonOptions):
        check_newton_options(options)
    elif solver == "ipopt":
        check_ipopt_options(options)
    elif options is not None:
        raise SolverError(f"options of the Newton solver: expected a NewtonOptions, got {type(options).__name__}")


def _show(v):
    s = repr(v)
    return s if len(s) <= 40 else s[:40] + "..."
