"""Warm starts across grids: a primal-dual point of one transcription carried to another of the same
problem on a different node count (grid refinement), or repeated over several cycles (tiling).

States follow the collocation's own interpolant: q and v (and the activations a) between two nodes
by the cubic Hermite polynomial through their values and rates (v, qdd; adot), which is what the
trapezoidal defects integrate; every other node variable (qdd, f, adot, controls) linearly, after
which :func:`consistent_node_rates` solves qdd, f and adot from the node rows.

Multipliers follow the scaling of the discretized Lagrangian (trapezoidal weights h): the
multipliers of the node constraints (dynamics, closures, activation dynamics) and of the bounds are
h times a continuous density, so they are interpolated and multiplied by h_new / h_old; the defect
multipliers are the costates (O(1)) and are interpolated at the interval midpoints; the boundary
rows (initial, final, periodic conditions) keep theirs. A start from a converged coarse solution
is then close to the fine solution in both primal and dual unknowns (the Newton method needs a
few iterations, not a fresh solve).
"""
from __future__ import annotations

import numpy as np


def _hermite_mid(s_old, y, dy, s_new, duration):
    """Cubic Hermite interpolation in normalized time of rows y (N0, k) with rates dy (per second)."""
    idx = np.clip(np.searchsorted(s_old, s_new, side="right") - 1, 0, len(s_old) - 2)
    h = (s_old[idx + 1] - s_old[idx])
    t = ((s_new - s_old[idx]) / h)[:, None]
    hs = (h * duration)[:, None]
    h00, h10 = 2 * t ** 3 - 3 * t ** 2 + 1, t ** 3 - 2 * t ** 2 + t
    h01, h11 = -2 * t ** 3 + 3 * t ** 2, t ** 3 - t ** 2
    return h00 * y[idx] + h10 * hs * dy[idx] + h01 * y[idx + 1] + h11 * hs * dy[idx + 1]


def _linear(s_old, Y, s_new):
    return np.column_stack([np.interp(s_new, s_old, Y[:, j]) for j in range(Y.shape[1])]) if Y.shape[1] \
        else np.zeros((len(s_new), 0))


def refine_primal(W, duration, layout, nodes):
    """Node variables (nodes, nw) from W (N0, nw) on a uniform grid over ``duration`` s."""
    N0 = W.shape[0]
    s0, s1 = np.linspace(0.0, 1.0, N0), np.linspace(0.0, 1.0, nodes)
    out = _linear(s0, W, s1)
    lay = layout
    for y, dy in ((lay.q, lay.v), (lay.v, lay.qdd), (lay.a, lay.adot)):
        if y.stop > y.start:
            out[:, y] = _hermite_mid(s0, W[:, y], W[:, dy], s1, duration)
    return out


def _bound_grid(nlp, nodes, lam_bounds):
    """Bound multipliers as an array (nodes, nw, 2) (lower, upper) for ``nlp``'s per-node bounds
    on ``nodes`` nodes (0 where a variable has no such bound)."""
    nw = nlp.nw
    lo, hi = np.isfinite(nlp.x_lb[:nw]), np.isfinite(nlp.x_ub[:nw])
    grid = np.zeros((nodes, nw, 2))
    n_lo = int(lo.sum()) * nodes
    grid[:, lo, 0] = lam_bounds[:n_lo].reshape(nodes, -1)
    grid[:, hi, 1] = lam_bounds[n_lo:].reshape(nodes, -1)
    return grid


def _bound_rows(nlp, grid):
    """The inverse of :func:`_bound_grid` for ``nlp`` (its node count)."""
    nw = nlp.nw
    lo, hi = np.isfinite(nlp.x_lb[:nw]), np.isfinite(nlp.x_ub[:nw])
    return np.concatenate([grid[:, lo, 0].ravel(), grid[:, hi, 1].ravel()])


def refine_multipliers(new, nodes, lam, lam_bounds):
    """(lam, lam_bounds) of transcription ``new`` from those of the same problem's transcription on
    ``nodes`` nodes (module docstring)."""
    N0, N1, nc = nodes, new.N, new.nc
    s0, s1 = np.linspace(0.0, 1.0, N0), np.linspace(0.0, 1.0, N1)
    ratio = (N0 - 1) / (N1 - 1)  # h_new / h_old
    node = _linear(s0, lam[:N0 * nc].reshape(N0, nc), s1) * ratio
    nd = new.n_defects // (N1 - 1)
    m0, m1 = s0[:-1] + 0.5 * np.diff(s0), s1[:-1] + 0.5 * np.diff(s1)
    defects = _linear(m0, lam[N0 * nc:N0 * nc + (N0 - 1) * nd].reshape(N0 - 1, nd), m1)
    boundary = lam[N0 * nc + (N0 - 1) * nd:]
    grid = _bound_grid(new, N0, lam_bounds)
    fine = _linear(s0, grid.reshape(N0, -1), s1).reshape(N1, new.nw, 2) * ratio
    return np.concatenate([node.ravel(), defects.ravel(), boundary]), _bound_rows(new, fine)


def tile_multipliers(cycle, multi, lam, lam_bounds, cycles):
    """(lam, lam_bounds) of the ``cycles``-cycle transcription ``multi`` from those of the one-cycle
    periodic transcription ``cycle`` on the grid of one cycle: node, defect and bound multipliers
    repeated cycle by cycle (the shared nodes keep the first cycle's), boundary rows matched by
    name where both problems have them and 0 elsewhere."""
    N0, nc = cycle.N, cycle.nc
    n_int = N0 - 1
    node = lam[:N0 * nc].reshape(N0, nc)
    node = np.vstack([node] + [node[1:]] * (cycles - 1))
    nd = cycle.n_defects // n_int
    defects = np.tile(lam[N0 * nc:N0 * nc + cycle.n_defects].reshape(n_int, nd), (cycles, 1))
    boundary = np.zeros(multi.m - multi.m_nodes - multi.n_defects)
    names_old = cycle.boundary_names
    b_old = dict(zip(names_old, lam[N0 * nc + cycle.n_defects:]))
    for i, name in enumerate(multi.boundary_names):
        boundary[i] = b_old.get(name, 0.0)
    grid = _bound_grid(cycle, N0, lam_bounds)
    grid = np.vstack([grid] + [grid[1:]] * (cycles - 1))
    return np.concatenate([node.ravel(), defects.ravel(), boundary]), _bound_rows(multi, grid)


#: :func:`consistent_node_rates` keeps a node's interpolated values of a kind (qdd, f, adot) where the
#: solved ones exceed this many times the largest |value| of that kind in the guess
RATE_RANGE = 2.0


def consistent_node_rates(nlp, x):
    """x (node-major, (nlp.n,)) with, at every node, the unknowns that the node constraints
    determine -- the accelerations qdd, the closure forces f and the activation rates adot -- solved
    from the multibody, acceleration-closure and activation rows, q, v, a and the controls kept.
    Those rows are linear in these unknowns, so one Newton step on them (the NLP's own Jacobian)
    solves them to rounding. An interpolated warm start leaves them unsolved at the new nodes (qdd,
    f and adot interpolated linearly: on pedaling, residuals of about 10 N m and 10 /s there, where
    the rest of the KKT residual is 1e-2). Returns x unchanged where that block is singular; a node keeps
    its interpolated values of a kind where the solved ones leave :data:`RATE_RANGE` (stiff contact)."""
    import scipy.sparse.linalg as spla

    lay, N, nc, nw = nlp.layout, nlp.N, nlp.nc, nlp.nw
    model, n = nlp.model, nlp.n_coord
    nl = model.n_closure if model.loops else 0
    rows = np.r_[0:n, n + 2 * nl:nc]  # multibody, acceleration closure, activation rows of a node
    cols = np.r_[lay.qdd, lay.f, lay.adot]
    if len(rows) != len(cols):
        return x
    R = (np.arange(N)[:, None] * nc + rows).ravel()
    C = (np.arange(N)[:, None] * nw + cols).ravel()
    B = nlp.jacobian_matrix(x)[R][:, C].tocsc()
    with np.errstate(all="ignore"):
        try:
            step = spla.spsolve(B, -nlp.constraints(x)[R])
        except RuntimeError:  # exactly singular
            return x
    if not np.all(np.isfinite(step)):
        return x
    out = np.array(x, float)
    out[C] += step
    # where the model is stiff (contact), the rows at an interpolated state can demand accelerations
    # far outside anything the guess has (walking, 21 -> 41 nodes: 9,000 rad/s^2 against 577): such a
    # node keeps its interpolated values of that kind
    W, W0 = out.reshape(N, nw), np.asarray(x, float).reshape(N, nw)
    for kind in (lay.qdd, lay.f, lay.adot):
        if kind.stop > kind.start:
            bound = RATE_RANGE * max(1.0, float(np.max(np.abs(W0[:, kind]))))
            wild = np.any(np.abs(W[:, kind]) > bound, axis=1)
            W[wild, kind] = W0[wild, kind]
    return out


def restore_feasibility(nlp, x, nodes, iterations=6):
    """x (node-major, (nlp.n,)) with the variables of ``nodes`` moved by Gauss-Newton steps of least
    norm (in the units of ``nlp.variable_scale(x)``) onto the constraint rows that involve them, the
    other variables kept: a local feasibility restoration, e.g. where the copies of a tiled cycle meet
    and their activation defects disagree. Returns the iterate with the smallest violation of those
    rows (x itself if no step improves it). The block is small (a few nodes: about 1,000 unknowns),
    so each step is a dense least-squares solve (``numpy.linalg.lstsq``: least norm, and rank
    deficiency allowed)."""
    nw = nlp.nw
    cols = (np.asarray(nodes)[:, None] * nw + np.arange(nw)).ravel()
    scale = nlp.variable_scale(x)[cols]
    y = np.array(x, float)
    J = nlp.jacobian_matrix(y)
    rows = np.unique(J.tocsc()[:, cols].tocoo().row)
    c = nlp.constraints(y)[rows]
    best, best_violation = y.copy(), np.max(np.abs(c), initial=0.0)
    for i in range(iterations):
        if i:
            with np.errstate(all="ignore"):
                J = nlp.jacobian_matrix(y)
        A = J.tocsr()[rows][:, cols].toarray() * scale
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(A))):
            break
        y[cols] += scale * np.linalg.lstsq(A, -c, rcond=None)[0]
        with np.errstate(all="ignore"):
            c = nlp.constraints(y)[rows]
        violation = np.max(np.abs(c), initial=0.0)
        if violation < best_violation:
            best, best_violation = y.copy(), violation
    return best
