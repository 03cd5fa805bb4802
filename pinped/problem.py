"""The problem-building API: what to optimize on a model over a time interval.

A :class:`Problem` holds a model, the time grid (``duration`` s, ``nodes`` equally spaced nodes),
actuators (joint torques; the model's muscles), weighted goals, bounds, boundary conditions and
periodicity. It knows nothing of collocation: :mod:`pinped.transcription` turns it into an NLP.

Variables of one node, by name (see :class:`NodeLayout`):
``q:<coord>`` (rad or m), ``v:<coord>`` (rad/s), ``qdd:<coord>`` (rad/s^2), ``f:<loop>.<axis>``
(loop-closure force on ``to_link``, N, world axes), ``a:<muscle>`` activation and ``adot:<muscle>``
its rate (1/s), ``u:<control>`` controls (torques in N m, excitations in [0, 1]).

Loads (:meth:`Problem.add_load`) are generalized forces that are not controls (a crank brake, a
spring, a constant external force): CasADi expressions of one node's q, v, qdd and t, added to the
multibody residual ``RNEA - B u - Jphi^T f - tau_muscles - g_loads = 0`` by the transcription.
A model's contact spheres (``<pinped:contact>``) become such loads, ``contact_<coordinate>``
(:mod:`pinped.contact`; ``contact=False`` leaves them out). A free final time is
:mod:`pinped.free_time`; links between nodes (symmetry) are :mod:`pinped.links`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from .errors import PinpedError, ProblemError
from .goals import Goal, NodeSymbols
from .model.functions import ModelFunctions

_AXIS_NAMES = "xyz"
#: most time nodes a problem may have
MAX_NODES = 100_000
#: memory per unknown of a solve (bytes), measured on simple-pedaling at 501 and 2001 nodes
BYTES_PER_UNKNOWN = 2900


class NodeLayout:
    """Names and offsets of the variables of one node, in order: q, v, qdd, f, a, adot, u.
    Frozen: its attributes cannot be set once it is built (:attr:`Problem.layout` builds one per
    set of actuators)."""

    def __init__(self, model, torque_names, muscle_names):
        self.model = model
        n = model.nq
        c = model.coordinate_names
        self.names = ([f"q:{x}" for x in c] + [f"v:{x}" for x in c] + [f"qdd:{x}" for x in c]
                      + [f"f:{lp.name}.{_AXIS_NAMES[a]}" for lp in model.loops for a in model.plane_axes]
                      + [f"a:{m}" for m in muscle_names] + [f"adot:{m}" for m in muscle_names]
                      + [f"u:{t}" for t in torque_names] + [f"u:{m}" for m in muscle_names])
        self._index = {nm: i for i, nm in enumerate(self.names)}
        self.n = n
        self.nf = model.n_closure
        self.nm = len(muscle_names)
        self.nt = len(torque_names)
        self.q = slice(0, n)
        self.v = slice(n, 2 * n)
        self.qdd = slice(2 * n, 3 * n)
        self.f = slice(3 * n, 3 * n + self.nf)
        o = 3 * n + self.nf
        self.a = slice(o, o + self.nm)
        self.adot = slice(o + self.nm, o + 2 * self.nm)
        o += 2 * self.nm
        self.u = slice(o, o + self.nt + self.nm)
        self.u_torque = slice(o, o + self.nt)
        self.u_muscle = slice(o + self.nt, o + self.nt + self.nm)
        self.size = o + self.nt + self.nm
        self.control_indices = list(range(self.u.start, self.u.stop))
        self._frozen = True

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False):
            raise AttributeError(f"NodeLayout is frozen: cannot set '{name}'")
        object.__setattr__(self, name, value)

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise ProblemError(f"no variable named '{name}'; variables of a node: {', '.join(self.names)}") from None


@dataclass
class Torque:
    """A joint-torque actuator on one coordinate (N m, or N on a prismatic joint)."""

    name: str
    coordinate: str
    lower: float
    upper: float


def _load_value(load, node):
    """``load.torque(node)`` as an SX scalar; None if it is not a scalar."""
    val = load.torque(node)
    if isinstance(val, (int, float, np.integer, np.floating)):
        return ca.SX(float(val))
    if isinstance(val, (ca.SX, ca.DM)) and val.shape == (1, 1):
        return ca.SX(val)
    return None


@dataclass
class Load:
    """A generalized force ``torque(node)`` along ``coordinate`` that is not a control: ``torque``
    maps a :class:`~pinped.goals.NodeSymbols` to a CasADi SX scalar (N m, or N on a prismatic
    joint; positive along the coordinate) of the node's q, v, qdd and t."""

    name: str
    coordinate: str
    torque: Callable


@dataclass
class Problem:
    """An optimal-control problem on ``model`` over [0, duration] s with ``nodes`` time nodes.

    ``quadrature`` integrates the cost: ``"trapezoid"`` (default, matches the trapezoidal defects)
    or ``"simpson"`` (eq. 9 of Kaplan & Heegaard 2001; needs an odd node count).

    Only the declared fields can be set (a misspelt or ad-hoc attribute is an AttributeError);
    what a ready-made problem records about itself goes in ``setup``. ``functions`` holds the
    model's compiled CasADi functions (:class:`~pinped.model.functions.ModelFunctions`), made
    once per problem.
    """

    model: object
    duration: float
    nodes: int
    quadrature: str = "trapezoid"
    name: str = "problem"
    torques: list = field(default_factory=list)
    muscles: bool = False
    goals: list = field(default_factory=list)
    bounds: dict = field(default_factory=dict)
    initial_values: dict = field(default_factory=dict)
    final_values: dict = field(default_factory=dict)
    periodic_offsets: dict = field(default_factory=dict)
    loads: list = field(default_factory=list)
    #: apply the URDF's <dynamics damping> as viscous loads -d * v (Model.damping)
    urdf_damping: bool = True
    #: bound the coordinates by the URDF's <limit> (Model.urdf_limits)
    urdf_limits: bool = False
    #: apply the model's contact spheres (<pinped:contact>, Model.contacts) as loads (pinped.contact)
    contact: bool = True
    #: settings of a ready-made problem (e.g. the pedaling problem's
    #: :class:`~pinped.problems.pedaling.PedalingSetup`); None for a problem built by hand
    setup: object = None
    functions: ModelFunctions = field(init=False, repr=False, compare=False)
    _layout: tuple = field(default=None, init=False, repr=False, compare=False)

    def __setattr__(self, name, value):
        if name not in self.__dataclass_fields__:
            raise AttributeError(f"Problem has no field '{name}' (problem-specific settings go in Problem.setup)")
        object.__setattr__(self, name, value)

    def __post_init__(self):
        self.functions = ModelFunctions(self.model)
        if not (isinstance(self.nodes, (int, np.integer)) and not isinstance(self.nodes, bool)
                and self.nodes >= 3):
            raise ProblemError(f"nodes = {self.nodes!r}: need an integer >= 3")
        if self.nodes > MAX_NODES:
            gb = self.nodes * (3 * self.model.nq + self.model.n_closure) * BYTES_PER_UNKNOWN / 1e9
            raise ProblemError(f"nodes = {self.nodes}: pinped accepts at most {MAX_NODES} nodes (the "
                               f"transcription would need about {gb:.3g} GB or more)")
        if self.quadrature not in ("trapezoid", "simpson"):
            raise ProblemError(f"quadrature '{self.quadrature}': expected 'trapezoid' or 'simpson'")
        if self.quadrature == "simpson" and self.nodes % 2 == 0:
            raise ProblemError(f"Simpson's rule needs an odd node count (an even number of intervals); got nodes = {self.nodes}")
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ProblemError(f"duration = {self.duration}: need a positive number of seconds")
        if self.urdf_damping:
            for c, d in getattr(self.model, "damping", {}).items():
                if not any(ld.name == f"damping_{c}" for ld in self.loads):  # dataclasses.replace keeps it
                    self.add_load(c, lambda node, c=c, d=d: -d * node.v(c), name=f"damping_{c}")
        if self.urdf_limits:
            for c, (lo, hi) in getattr(self.model, "urdf_limits", {}).items():
                self.bound(f"q:{c}", lo, hi)
        if self.contact and getattr(self.model, "contacts", ()):
            from .contact import LOAD_PREFIX, add_contact_loads

            if not any(ld.name.startswith(LOAD_PREFIX) for ld in self.loads):  # dataclasses.replace keeps them
                add_contact_loads(self)

    # --- actuators -------------------------------------------------------------------------
    def add_torque(self, coordinate, lower=-np.inf, upper=np.inf, name=None) -> str:
        """Add a torque actuator on ``coordinate`` with bounds [lower, upper]; returns its name."""
        self.model.coordinate_index(coordinate)
        name = name or f"tau_{coordinate}"
        self._check_bound(f"u:{name}", lower, upper)
        self.torques.append(Torque(name, coordinate, float(lower), float(upper)))
        return name

    def add_load(self, coordinate, torque, name=None) -> Load:
        """Add the generalized force ``torque(node)`` (SX scalar, N m or N) on ``coordinate``, e.g. a
        brake ``lambda node: -3.0 * node.v("crank")``; it may depend on the node's q, v, qdd and t
        only. Kept in ``problem.loads``; returns the :class:`Load`."""
        name = name or f"load_{coordinate}"
        where = f"load '{name}' of problem '{self.name}'"
        if coordinate not in self.model.coordinate_names:
            raise ProblemError(f"{where}: no coordinate named '{coordinate}' "
                               f"(coordinates: {', '.join(self.model.coordinate_names)})")
        if not callable(torque):
            raise ProblemError(f"{where}: torque must be a function of the node symbols returning a CasADi scalar")
        if any(ld.name == name for ld in self.loads):
            raise ProblemError(f"{where}: a load of that name exists already")
        load = Load(name, coordinate, torque)
        lay = self.layout
        w, t = ca.SX.sym("w", lay.size), ca.SX.sym("t")
        try:
            expr = _load_value(load, NodeSymbols(lay, w, t))
        except PinpedError as e:
            raise ProblemError(f"{where}: {e}") from None
        if expr is None:
            raise ProblemError(f"{where}: torque(node) must return a CasADi SX scalar or a number")
        deps = np.flatnonzero(ca.which_depends(expr, w, 1, False))
        other = [lay.names[i] for i in deps if i >= lay.qdd.stop]
        if other:
            raise ProblemError(f"{where}: the torque depends on {', '.join(other)}; a load may depend on "
                               "the node's q, v, qdd and t only")
        if expr.is_constant() and not np.isfinite(float(ca.evalf(expr))):
            raise ProblemError(f"{where}: the torque is not finite")
        self.loads.append(load)
        return load

    def load_forces(self, node: NodeSymbols) -> ca.SX:
        """Generalized forces (model.nq,) SX of all loads at ``node`` (N m or N, Pinocchio's q order)."""
        g = ca.SX.zeros(self.model.nq)
        for ld in self.loads:
            g[self.model.coordinate_index(ld.coordinate)] += _load_value(ld, node)
        return g

    def load_function(self) -> ca.Function:
        """CasADi Function (w (layout.size,), t) -> generalized forces (model.nq,) of all loads."""
        lay = self.layout
        w, t = ca.SX.sym("w", lay.size), ca.SX.sym("t")
        return ca.Function("loads", [w, t], [self.load_forces(NodeSymbols(lay, w, t))])

    def use_muscles(self):
        """Actuate with the model's muscles (excitations u in [0, 1], activations as states)."""
        if not self.model.muscles:
            raise ProblemError(f"{self.model.where}: the model declares no muscles")
        self.muscles = True

    @property
    def muscle_names(self):
        return [m.name for m in self.model.muscles] if self.muscles else []

    @property
    def layout(self) -> NodeLayout:
        """The frozen :class:`NodeLayout` of one node, built once and rebuilt only when the
        actuators (torques, muscles) change."""
        key = (tuple(t.name for t in self.torques), tuple(self.muscle_names))
        if self._layout is None or self._layout[0] != key:
            self._layout = (key, NodeLayout(self.model, list(key[0]), list(key[1])))
        return self._layout[1]

    @property
    def times(self) -> np.ndarray:
        return np.linspace(0.0, self.duration, self.nodes)

    # --- goals and conditions --------------------------------------------------------------
    def add_goal(self, goal: Goal, weight: float = 1.0):
        """Add ``weight`` x goal to the cost."""
        if not isinstance(goal, Goal):
            raise ProblemError(f"add_goal expects a pinped.goals.Goal, got {type(goal).__name__}")
        if not np.isfinite(weight):
            raise ProblemError(f"goal '{goal.name}': weight {weight} is not finite")
        goal.check(self)
        self.goals.append((goal, float(weight)))
        return goal

    def _check_bound(self, name, lower, upper):
        if np.isnan(lower) or np.isnan(upper) or lower > upper:
            raise ProblemError(f"bounds on '{name}': lower {lower} > upper {upper} (or NaN)")

    def bound(self, variable, lower=-np.inf, upper=np.inf):
        """Bound a node variable at every node: lower <= variable <= upper (inequalities)."""
        self.layout.index(variable)
        self._check_bound(variable, lower, upper)
        self.bounds[variable] = (float(lower), float(upper))

    def initial(self, variable, value):
        """Fix the variable at the first node (equality)."""
        self.layout.index(variable)
        self.initial_values[variable] = float(value)

    def final(self, variable, value):
        """Fix the variable at the last node (equality)."""
        self.layout.index(variable)
        self.final_values[variable] = float(value)

    def periodic(self, variables, offsets=None):
        """Require variable(end) = variable(start) + offset for each named variable."""
        offsets = offsets or {}
        for v in variables:
            self.layout.index(v)
            self.periodic_offsets[v] = float(offsets.get(v, 0.0))

    def variable_bounds(self):
        """(lower, upper) arrays of shape (layout.size,) for one node."""
        lay = self.layout
        lo = np.full(lay.size, -np.inf)
        hi = np.full(lay.size, np.inf)
        for t in self.torques:
            i = lay.index(f"u:{t.name}")
            lo[i], hi[i] = t.lower, t.upper
        for m in self.muscle_names:
            i = lay.index(f"u:{m}")
            lo[i], hi[i] = 0.0, 1.0
        for name, (l, h) in self.bounds.items():
            i = lay.index(name)
            lo[i], hi[i] = l, h
        return lo, hi
