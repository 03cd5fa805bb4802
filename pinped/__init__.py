"""pinped: predictive neuromuscular optimal control by second-order direct collocation.

Kaplan & Heegaard 2001: trapezoidal collocation, augmented-Lagrangian saddle-point problem, solved by
a generalized Newton method with exact first and second derivatives. Typical use::

    import pinped
    model = pinped.load_model("models/simple_pedal.urdf")
    problem = pinped.Problem(model, duration=1.0, nodes=51)
    ...
    solution = pinped.solve(problem)
"""
from . import goals
from .api import solve
from .errors import InputError, ModelError, PinpedError, ProblemError, SolverError
from .model import load_model
from .problem import Problem
from .solution import Solution

__all__ = ["goals", "solve", "load_model", "Problem", "Solution", "PinpedError", "ModelError",
           "InputError", "ProblemError", "SolverError"]
__version__ = "0.1.0"
