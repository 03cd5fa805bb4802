"""The figures of a result folder (``pinped plot DIR``): what they need beyond the saved arrays is
recovered here, above the figures of :mod:`pinped.viz.figures` (which draw arrays only): the
ready-made problem that produced the result (rebuilt from :mod:`pinped.problems.registry` with the
saved node count), the references of its goals, and the pattern of its Newton matrix; and
``plot_results``, which writes every figure that applies. An application: it uses the ready-made
problems, the transcription and the solver's saddle system."""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from . import goals
from .errors import InputError
from .solution import Solution
from .viz import figures
from .viz.emg import LITERATURE, group_label, leg_muscles, only, read_emg


def rebuild_problem(solution):
    """The registry problem named by ``solution.problem``, built with the ``build_options`` its
    summary recorded (or at ``solution.nodes`` nodes with default options otherwise), or None when
    the solution does not come from a ready-made problem."""
    from .problems import registry

    if solution.problem not in registry.PROBLEMS:
        return None
    opts = solution.extra.get("build_options") or {"nodes": solution.nodes}
    entry = registry.get(solution.problem)
    import inspect

    opts = entry.saved_options(opts) if entry.saved_options else opts  # options older versions did not record
    known = inspect.signature(entry.build).parameters
    return entry.build(**{k: v for k, v in opts.items() if k in known})  # options of other versions dropped


def _evaluate(reference, arg):
    """A goal reference (number, or CasADi-compatible function) evaluated at the values ``arg``."""
    if not callable(reference):
        return np.full(len(arg), float(reference))
    s = ca.SX.sym("s")
    f = ca.Function("reference", [s], [ca.SX(reference(s))])
    return np.asarray(f.map(len(arg))(np.asarray(arg, float)[None, :])).ravel()


def goal_references(problem, solution) -> dict:
    """{variable: (N,) reference at the solution nodes} from the problem's TargetSpeed and Track
    goals (a Track reference is a function of time, or of the goal's ``of`` variable)."""
    refs = {}
    for goal, _ in problem.goals:
        if isinstance(goal, goals.TargetSpeed):
            refs[f"v:{goal.coordinate}"] = np.full(len(solution.time), goal.value)
        elif isinstance(goal, goals.Track):
            arg = solution.time if goal.of is None else figures.variable_values(solution, goal.of)
            refs[goal.variable] = _evaluate(goal.reference, arg)
    return refs


class _NodeColumns:
    """``node.q(name)`` etc. as (N,) arrays of a solution, so a goal's node function can be
    evaluated at every node at once."""

    def __init__(self, solution):
        self._sol = solution

    def q(self, name):
        return figures.variable_values(self._sol, f"q:{name}")

    def v(self, name):
        return figures.variable_values(self._sol, f"v:{name}")


def pedal_angle_series(problem, solution) -> dict:
    """{'pedal angle r': (values, reference)} (rad) for the pedaling problem: each foot's absolute
    angle (:func:`pinped.problems.pedaling.pedal_angle`) against the Fourier reference of the crank
    angle, the left foot's reference half a cycle later. Empty for other problems."""
    from .problems.pedaling import PedalingSetup, pedal_angle

    setup = problem.setup
    if not isinstance(setup, PedalingSetup):
        return {}

    nodes = _NodeColumns(solution)
    crank = nodes.q("crank")
    ref = goals.fourier(setup.reference)
    return {f"pedal angle {side}": (np.asarray(pedal_angle(nodes, side), float), _evaluate(ref, crank + shift))
            for side, shift in (("r", 0.0), ("l", np.pi))}


def newton_pattern(problem):
    """The structural pattern of the Newton matrix of ``problem`` as the Newton solver builds it."""
    from . import links
    from .solvers.saddle import SaddleSystem
    from .transcription import Transcription

    return SaddleSystem(links.apply(Transcription(problem))).pattern()


def literature_emg_for(solution, side="r"):
    """The shipped published EMG on/off table (:data:`pinped.viz.emg.LITERATURE`) for the muscle
    groups of leg ``side`` of ``solution``, or None when it has none of them."""
    emg = only(read_emg(LITERATURE), {group_label(n) for n, _ in leg_muscles(solution.muscle_names, side)} - {None})
    return emg if emg.labels() else None


def emg_agreement(solution, emg, side="r") -> list:
    """Per muscle of leg ``side`` with EMG bursts: (muscle, group, peak crank angle deg, peak
    activation, share of the activation inside the bursts) over the last revolution of the
    solution (:func:`pinped.viz.emg.burst_agreement`)."""
    from .viz.emg import burst_agreement

    angle = figures.crank_angle_deg(solution, side)
    k = np.flatnonzero(angle > angle[-1] - 360.0 + 1e-9)  # the last revolution, its first node once
    rows = []
    for name, title in leg_muscles(solution.muscle_names, side):
        if title not in emg.bursts:
            continue
        a = solution.activation[k, solution.muscle_names.index(name)]
        share, peak = burst_agreement(angle[k], a, emg.bursts[title])
        rows.append((name, title, peak, float(a.max()), share))
    return rows


def write_emg_agreement(solution, emg, side, path) -> str:
    """``path`` (CSV, written atomically): :func:`emg_agreement` with the bursts compared."""
    from .io.atomic import write_text

    lines = [f"# pinped plot: activation of the last revolution against the EMG bursts of {Path(emg.path).name}",
             "muscle,group,peak_deg,peak_activation,share_inside_bursts,bursts_deg"]
    for name, title, peak, amax, share in emg_agreement(solution, emg, side):
        spans = " ".join(f"{on:g}-{off:g}" for on, off in emg.bursts[title])
        lines.append(f"{name},{title},{peak:.0f},{amax:.3f},{share:.3f},{spans}")
    write_text(path, "\n".join(lines) + "\n")
    return str(path)


def plot_results(result_dir, out_dir=None, emg=None, side="r", literature_emg=True) -> tuple:
    """Write the figures of a result folder into ``out_dir`` (default: the folder itself) as PNG and
    PDF. ``emg`` an EMG CSV to overlay on the activations; without one, the shipped table of
    published on/off angles (:data:`pinped.viz.emg.LITERATURE`) for the muscle groups the solution
    has, unless ``literature_emg`` is False. Returns (written paths, notes on figures left out and why)."""
    sol = Solution.load(result_dir)
    out = Path(out_dir) if out_dir is not None else Path(result_dir)
    emg_data = read_emg(emg) if emg is not None else None
    if emg_data is not None and not sol.muscle_names:
        raise InputError(f"{emg}: EMG given, but the solution in {result_dir} has no muscles")
    if emg_data is None and literature_emg and sol.muscle_names:
        emg_data = literature_emg_for(sol, side)
    written, notes = [], []
    problem = rebuild_problem(sol)
    walking = problem is not None and getattr(problem.model, "contacts", ()) and "crank" not in sol.coordinate_names
    if walking and sol.muscle_names:  # a gait: ground reactions and activations over the gait cycle
        from .problems.walking import ground_reactions
        from .viz.gait import gait_figure

        written += figures.save_figure(gait_figure(problem, sol, ground_reactions(problem, sol)), out / "gait")
    elif sol.muscle_names:
        written += figures.save_figure(figures.activations_figure(sol, emg_data, side), out / "activations")
        if emg_data is not None and emg_data.bursts and "crank" in sol.coordinate_names:
            written.append(write_emg_agreement(sol, emg_data, side, out / "emg_agreement.csv"))
    else:
        notes.append("activations: the solution has no muscles")
    refs = goal_references(problem, sol) if problem is not None else {}
    series = pedal_angle_series(problem, sol) if problem is not None else {}
    if "crank" in sol.coordinate_names or refs or series:
        written += figures.save_figure(figures.tracking_figure(sol, refs, series), out / "tracking")
    else:
        notes.append("tracking: no crank coordinate and no tracked variable")
    from .problems.pedaling import PedalingSetup

    if problem is not None and isinstance(problem.setup, PedalingSetup):
        from .problems.pedaling import last_cycle
        from .problems.pedaling_power import joint_moments, work_split

        moments = joint_moments(problem.model, sol)
        powers = {n: tau * w for n, (tau, w) in moments.items()}
        k = last_cycle(problem)
        ic = sol.coordinate_names.index("crank")
        revs = (sol.q[k[-1], ic] - sol.q[k[0], ic]) / (2 * np.pi)
        split = work_split(sol.time[k], {n: (tau[k], w[k]) for n, (tau, w) in moments.items()}, revs)
        written += figures.save_figure(figures.joint_power_figure(sol, powers, k, split), out / "joint_power")
    written += figures.save_figure(figures.convergence_figure(sol), out / "convergence")
    if problem is None:
        notes.append(f"sparsity: '{sol.problem}' is not a ready-made problem, so its NLP cannot be rebuilt "
                     "(use pinped.viz.figures.sparsity_figure from Python)")
    else:
        pattern = newton_pattern(problem)
        if pattern.shape[0] == sol.unknowns:
            written += figures.save_figure(figures.sparsity_figure(pattern), out / "sparsity")
        else:
            notes.append(f"sparsity: the rebuilt '{sol.problem}' has {pattern.shape[0]} unknowns, the "
                         f"solution {sol.unknowns} (solved with other options)")
    return written, notes
