"""Variable scaling of an NLP: the problem the Newton method iterates on, in units of each
variable's typical magnitude.

With x = D xs (D diagonal, positive) the scaled NLP is

    minimize f(D xs)  subject to  c(D xs) = 0,  x_lb / D <= xs <= x_ub / D

so gradient, Jacobian and Hessian carry the factors of D; the equality multipliers are the same,
a bound multiplier is multiplied by its variable's D. Newton's step itself does not depend on D,
but everything that measures the iterate does: the primal shift of the inertia control (delta I
in scaled units is delta D^-2 in physical ones), the KKT residual's size and so the stopping test.
Measured on the pedaling continuation (closing note of the solver issue): with the pedal forces
(~400 N) and accelerations in physical units, a shift that is small for the forces swamps the
curvature of the activations, and the iteration wanders; in scaled units it converges in about
half the iterations.
"""
from __future__ import annotations

import numpy as np


class ScaledNLP:
    """``nlp`` (the interface of :class:`pinped.transcription.nlp.NLP`) seen in the scaled variables
    xs = x / scale (``scale``: (n,), > 0)."""

    def __init__(self, nlp, scale):
        self.inner = nlp
        self.scale = d = np.asarray(scale, float)
        if d.shape != (nlp.n,) or not np.all(d > 0):
            raise ValueError("scale: expected n positive factors")
        self.n, self.m = nlp.n, nlp.m
        self.x_lb, self.x_ub = nlp.x_lb / d, nlp.x_ub / d
        self.jac_rows, self.jac_cols = nlp.jac_rows, nlp.jac_cols
        self.hess_rows, self.hess_cols = nlp.hess_rows, nlp.hess_cols
        self._jac_factor = d[np.asarray(nlp.jac_cols)]
        self._hess_factor = d[np.asarray(nlp.hess_rows)] * d[np.asarray(nlp.hess_cols)]

    def objective(self, xs):
        return self.inner.objective(xs * self.scale)

    def gradient(self, xs):
        return self.scale * self.inner.gradient(xs * self.scale)

    def constraints(self, xs):
        return self.inner.constraints(xs * self.scale)

    def jacobian(self, xs):
        return self._jac_factor * self.inner.jacobian(xs * self.scale)

    def hessian(self, xs, lam, sigma=1.0):
        return self._hess_factor * self.inner.hessian(xs * self.scale, lam, sigma)

    def bound_rows(self):
        """The inner NLP's bound rows with the bounds in scaled units."""
        k, sign, b = self.inner.bound_rows()
        return k, sign, b / self.scale[k]

    def variable_name(self, i):
        return self.inner.variable_name(i)

    def constraint_name(self, i):
        return self.inner.constraint_name(i)

    def bound_multipliers_to_scaled(self, lam_bounds):
        """Bound multipliers (ordered as ``bound_rows``) of the NLP -> of the scaled NLP."""
        return np.asarray(lam_bounds, float) * self.scale[self.inner.bound_rows()[0]]

    def bound_multipliers_from_scaled(self, lam_bounds):
        """The inverse of :meth:`bound_multipliers_to_scaled`."""
        return np.asarray(lam_bounds, float) / self.scale[self.inner.bound_rows()[0]]
