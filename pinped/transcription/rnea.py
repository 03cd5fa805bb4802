"""Second derivatives of the inverse dynamics, all nodes at once, from Pinocchio's analytic first
derivatives (its Python wheel has no second-order RNEA).

tau = RNEA(q, v, a) = M(q) a + b(q, v), b quadratic in v. For multipliers lam (n,) of the
multibody residual at a node, :func:`rnea_hessians` gives H = d2(lam . tau)/d(q, v, a)2 (3n x 3n)
from g(q, v) = lam . dtau/d(q, v, a) (``pinocchio.computeRNEADerivatives``):

- columns along q: central differences of g in the tangent space, q (+) +-h e_j (``pin.integrate``;
  plain addition on vector-valued joints), error O(h^2) + O(eps/h) (h = :data:`RNEA_FD_STEP`);
- the v-v block: lam . db/dv is linear in v and zero at v = 0, so its column j is exactly
  lam . dtau/dv at (q, e_j) (no difference, no rounding);
- tau is linear in a: the a-a and a-v blocks are 0; the v-q and a-q blocks come with the q columns
  and the q-v and q-a blocks by symmetry.

3n calls of ``computeRNEADerivatives`` per node, made in one flat loop that only stores Pinocchio's
output; the contractions with lam and the assembly are numpy operations over all nodes.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

#: central-difference step for the second derivatives of RNEA along q (rad); error O(h^2)
RNEA_FD_STEP = 1e-5
#: joints whose configuration is a vector with q (+) dq = q + dq
_VECTOR_JOINTS = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
                  "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
                  "JointModelTranslation"}


@lru_cache(maxsize=None)
def _upper(n):
    return np.triu(np.ones((n, n), bool))


def sym_mass_matrix(M):
    """Pinocchio fills only the upper triangle of the mass matrix: mirror it. M (..., n, n)."""
    return np.where(_upper(M.shape[-1]), M, np.swapaxes(M, -1, -2))


def _perturbed(pm, Qn, h):
    """(N, 2, n, nq): q (+) h e_j and q (+) -h e_j for every node q (rows of Qn (N, nq))."""
    n = pm.nv
    steps = h * np.stack([np.eye(n), -np.eye(n)])  # (2, n, n)
    if pm.nq == n and all(j.shortname() in _VECTOR_JOINTS for j in pm.joints[1:]):
        return Qn[:, None, None, :] + steps[None]
    return np.array([[[pin.integrate(pm, q, d) for d in sd] for sd in steps] for q in Qn])


def rnea_hessians(pm, data, Q, V, A, Lam, h=RNEA_FD_STEP):
    """Hessians (N, 3n, 3n) of lam_k . RNEA(q_k, v_k, a_k) w.r.t. (q, v, a) at N nodes (module
    docstring). Q (nq, N), V, A, Lam (n, N): one column per node (rad, rad/s, rad/s^2; lam in the
    units of 1/tau). ``data``: a Pinocchio data of ``pm`` used as workspace."""
    n, nq, N = pm.nv, pm.nq, Q.shape[1]
    Qn, Vn, An = (np.ascontiguousarray(np.asarray(X, float).T) for X in (Q, V, A))
    qs, vs = np.empty((N, 3, n, nq)), np.empty((N, 3, n, n))
    qs[:, :2] = _perturbed(pm, Qn, h)
    qs[:, 2] = Qn[:, None, :]
    vs[:, :2] = Vn[:, None, None, :]
    vs[:, 2] = np.eye(n)
    G = np.empty((N, 3, n, 3, n, n))  # node, call kind (+h, -h, v = e_j), j, (dq, dv, M), n, n
    Gf, qf, vf, af = G.reshape(-1, 3, n, n), qs.reshape(-1, nq), vs.reshape(-1, n), np.repeat(An, 3 * n, axis=0)
    for i in range(len(Gf)):  # Pinocchio returns views of data's buffers: copy them out
        Gf[i] = pin.computeRNEADerivatives(pm, data, qf[i], vf[i], af[i])
    G[:, :2, :, 2] = sym_mass_matrix(G[:, :2, :, 2])
    g = np.einsum("ki,ksjbil->ksjbl", np.asarray(Lam, float).T, G)  # lam . blocks: (N, 3, n, 3, n)
    H = np.zeros((N, 3 * n, 3 * n))
    H[:, :, :n] = ((g[:, 0] - g[:, 1]) / (2 * h)).reshape(N, n, 3 * n).transpose(0, 2, 1)
    H[:, n:2 * n, n:2 * n] = g[:, 2, :, 1].transpose(0, 2, 1)
    H[:, :n, n:] = np.swapaxes(H[:, n:, :n], 1, 2)
    return 0.5 * (H + np.swapaxes(H, 1, 2))


def rnea_hessian(pm, data, q, v, a, lam, h=RNEA_FD_STEP):
    """:func:`rnea_hessians` at one node: q (nq,), v, a, lam (n,) -> (3n, 3n)."""
    return rnea_hessians(pm, data, *(np.asarray(z, float)[:, None] for z in (q, v, a, lam)), h=h)[0]
