"""Human-readable descriptions of a problem: its sizes and the decision-vector layout.

``print(describe(problem))`` shows the time grid, the NLP's sizes and sparsity, the goals and a table
of the variables of one node: their index j in the node (``x[k * nw + j]`` is that variable at node
k), bounds and initial / final / periodicity conditions.
"""
from __future__ import annotations

import numpy as np


def _num(v) -> str:
    return "" if v is None else ("-inf" if v == -np.inf else "inf" if v == np.inf else f"{v:.6g}")


def layout_rows(problem) -> list[dict]:
    """One dict per variable of a node: index, name, lower, upper, initial, final, periodic offset
    (None where the problem sets nothing)."""
    lo, hi = problem.variable_bounds()
    return [dict(index=j, name=name, lower=lo[j], upper=hi[j], initial=problem.initial_values.get(name),
                 final=problem.final_values.get(name), periodic=problem.periodic_offsets.get(name))
            for j, name in enumerate(problem.layout.names)]


def layout_table(problem) -> str:
    """The variables of one node as an aligned text table."""
    head = ("j", "variable", "lower", "upper", "initial", "final", "periodic +")
    rows = [(str(r["index"]), r["name"], _num(r["lower"]), _num(r["upper"]), _num(r["initial"]),
             _num(r["final"]), _num(r["periodic"])) for r in layout_rows(problem)]
    widths = [max(len(x) for x in col) for col in zip(head, *rows)]
    return "\n".join("  ".join(x.ljust(w) for x, w in zip(line, widths)).rstrip() for line in [head, *rows])


def describe(problem, nlp=None) -> str:
    """Sizes, sparsity, goals and the node layout of ``problem`` (``nlp``: its Transcription, built
    when not given)."""
    if nlp is None:
        from .transcription import Transcription

        nlp = Transcription(problem)
    model, N = problem.model, problem.nodes
    m_cond = nlp.m - nlp.m_nodes - nlp.n_defects
    lines = [
        f"problem '{problem.name}': {N} nodes on [0, {problem.duration:.6g}] s (h = {nlp.h:.6g} s), "
        f"{problem.quadrature} quadrature of the cost",
        f"model {model.where}: {model.nq} coordinates, {len(model.loops)} loop closures, "
        f"{len(problem.muscle_names)} muscles in use",
        f"unknowns: {nlp.n} = {nlp.nw} per node x {N} nodes, node-major (x[k*{nlp.nw} + j] = variable j at node k)",
        f"equality constraints: {nlp.m} = {nlp.nc} per node x {N} + {nlp.n_defects} defects + {m_cond} conditions",
        f"bound inequalities: {len(nlp.bound_rows()[0])}; nonzeros: Jacobian {len(nlp.jac_rows)}, "
        f"Hessian lower triangle {len(nlp.hess_rows)}",
        "goals:" + ("" if problem.goals else " none"),
    ]
    lines += [f"  {weight:<10.6g} x {goal.name} ({type(goal).__name__})" for goal, weight in problem.goals]
    lines += ["variables of one node:", layout_table(problem)]
    return "\n".join(lines)
