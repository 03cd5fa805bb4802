"""Foot-ground contact as loads of a problem: every model with ``<pinped:contact>`` elements gets
the smooth sphere / half-space forces of its spheres (the force law: :mod:`pinped.model.contact`) in
its problems: :class:`~pinped.problem.Problem` adds them as loads named ``contact_<coordinate>``
(``Problem(..., contact=False)`` leaves them out), through :meth:`~pinped.problem.Problem.add_load`,
so the transcription treats them as any other load.
"""
from __future__ import annotations

import casadi as ca

from .model.contact import contact_forces, select_spheres

#: name prefix of the loads that carry the contact forces
LOAD_PREFIX = "contact_"


def add_contact_loads(problem, spheres=None):
    """Add the contact forces of the model's spheres (all, or those named) to ``problem`` as loads
    ``contact_<coordinate>`` on every coordinate they act on; returns the loads. The expression is
    built once per node and shared by the loads of that node."""
    from .goals import NodeSymbols

    model = problem.model
    chosen = select_spheres(model, spheres)
    if not chosen:
        return []
    key = ("pinped.contact", tuple(s.name for s in chosen))

    def generalized(node):
        cache = node.__dict__.setdefault("_pinped_cache", {})
        if key not in cache:
            lay = node._layout
            q, v = node.w[lay.q], node.w[lay.v]
            cache[key] = contact_forces(model, node.kinematics, q, v, [s.name for s in chosen])
        return cache[key]

    lay = problem.layout
    probe = generalized(NodeSymbols(lay, ca.SX.sym("w", lay.size), ca.SX.sym("t")))
    loads = []
    for i, c in enumerate(model.coordinate_names):
        if probe[i].is_zero():
            continue  # the spheres exert no force along this coordinate (another branch of the tree)
        loads.append(problem.add_load(c, lambda node, i=i: generalized(node)[i], name=f"{LOAD_PREFIX}{c}"))
    return loads
