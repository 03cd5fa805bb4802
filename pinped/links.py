"""Linear equalities between node variables at different nodes (e.g. the half-cycle symmetry of
the pedaling problem): ``sum_i c_i x[node_i, variable_i] = rhs``.

The transcription collocates conditions at the first and last node only (initial, final,
periodic); :func:`link` records a row on the problem (``problem.node_links``) and :func:`apply`
appends the recorded rows to a built :class:`~pinped.transcription.Transcription` as further
linear rows of ``A x = b`` (constraint values, Jacobian pattern and values, ``m``).
:func:`pinped.api.solve` applies them to every NLP it solves.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .errors import ProblemError


def link(problem, terms, rhs=0.0):
    """Record ``sum c x[node, variable] = rhs`` for ``terms`` [(node, variable name, c), ...]."""
    lay = problem.layout
    rows = problem.__dict__.setdefault("node_links", [])
    out = []
    for node, name, c in terms:
        if not 0 <= int(node) < problem.nodes:
            raise ProblemError(f"link on '{name}': node {node} outside 0..{problem.nodes - 1}")
        out.append((int(node), lay.index(name), float(c)))
    rows.append((tuple(out), float(rhs)))


def links(problem) -> list:
    """The recorded rows of ``problem`` (empty list without any)."""
    return getattr(problem, "node_links", [])


def extend_multipliers(nlp, lam, x=None):
    """Equality multipliers ``lam`` for ``nlp`` with its link rows: given for its rows without the
    links (e.g. a warm start tiled from a one-cycle problem's multipliers), the links' appended;
    ``lam`` unchanged otherwise (None, or already of length ``nlp.m``). A link row whose first
    variable is unbounded and in no other link row (the symmetry's left variable) gets the
    multiplier that zeroes the Lagrangian's gradient along that variable at ``x`` (grad f + J^T lam
    = 0, the solvers' sign); the others, and all of them without ``x``, get 0."""
    k = getattr(nlp, "links_applied", 0)
    if lam is None or not k or len(lam) != nlp.m - k:
        return lam
    out = np.concatenate([np.asarray(lam, float), np.zeros(k)])
    if x is None:
        return out
    x = np.asarray(x, float)
    rows = links(nlp.problem)
    uses = {}
    for terms, _ in rows:
        for node, j, _c in terms:
            col = node * nlp.nw + j
            uses[col] = uses.get(col, 0) + 1
    grad = nlp.gradient(x) + nlp.jacobian_matrix(x).T @ out
    m0 = nlp.m - k
    for i, (terms, _) in enumerate(rows):
        node, j, c = terms[0]
        col = node * nlp.nw + j
        if uses[col] == 1 and not np.isfinite(nlp.x_lb[col]) and not np.isfinite(nlp.x_ub[col]) and c:
            out[m0 + i] = -grad[col] / c
    return out


def apply(nlp):
    """Append the problem's link rows to ``nlp`` (once; a no-op without links). Returns ``nlp``."""
    problem = getattr(nlp, "problem", None)
    rows = links(problem) if problem is not None else []
    if not rows or getattr(nlp, "links_applied", 0):
        return nlp
    r, c, v = [], [], []
    for k, (terms, _) in enumerate(rows):
        for node, j, coef in terms:
            r.append(k)
            c.append(node * nlp.nw + j)
            v.append(coef)
    extra = sp.coo_matrix((v, (r, c)), shape=(len(rows), nlp.n))
    extra.sum_duplicates()
    m0 = nlp.m
    nlp.A = sp.vstack([nlp.A, extra.tocsr()]).tocsr()
    nlp.b = np.concatenate([nlp.b, [rhs for _, rhs in rows]])
    nlp.jac_rows = np.concatenate([nlp.jac_rows, m0 + extra.row])
    nlp.jac_cols = np.concatenate([nlp.jac_cols, extra.col])
    nlp._A_vals = np.concatenate([nlp._A_vals, extra.data])
    nlp.m = m0 + len(rows)
    nlp.links_applied = len(rows)
    return nlp
