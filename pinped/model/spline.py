"""OpenSim's ``SimmSpline`` in numpy: the cubic interpolating spline of Forsythe, Malcolm & Moler
(end conditions: the third derivatives at the ends equal those of the cubics through the first and
the last four knots), extrapolated linearly with the end slopes outside the knots, as OpenSim
evaluates it. Used to evaluate the spline functions of the OpenSim models the bicycle-rider is
generated from (knee translation, moving path points)."""
from __future__ import annotations

import numpy as np


def simm_spline(x, y):
    """The function q -> spline value (numpy arrays) through knots ``x`` (strictly increasing) and
    ``y``."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = len(x)
    if n < 2 or len(y) != n or np.any(np.diff(x) <= 0):
        raise ValueError("simm_spline: need at least two knots with strictly increasing x")
    b, c, d = np.zeros(n), np.zeros(n), np.zeros(n)
    if n == 2:
        b[:] = (y[1] - y[0]) / (x[1] - x[0])
    else:
        nm1, nm2 = n - 1, n - 2
        d[0] = x[1] - x[0]
        c[1] = (y[1] - y[0]) / d[0]
        for i in range(1, nm1):
            d[i] = x[i + 1] - x[i]
            b[i] = 2.0 * (d[i - 1] + d[i])
            c[i + 1] = (y[i + 1] - y[i]) / d[i]
            c[i] = c[i + 1] - c[i]
        b[0], b[nm1], c[0], c[nm1] = -d[0], -d[nm2], 0.0, 0.0
        if n > 3:
            c0 = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0])
            cn = c[nm2] / (x[nm1] - x[n - 3]) - c[n - 3] / (x[nm2] - x[n - 4])
            c[0] = c0 * d[0] ** 2 / (x[3] - x[0])
            c[nm1] = -cn * d[nm2] ** 2 / (x[nm1] - x[n - 4])
        for i in range(1, n):  # forward elimination
            t = d[i - 1] / b[i - 1]
            b[i] -= t * d[i - 1]
            c[i] -= t * c[i - 1]
        c[nm1] /= b[nm1]  # back substitution
        for i in range(nm2, -1, -1):
            c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
        b[nm1] = (y[nm1] - y[nm2]) / d[nm2] + d[nm2] * (c[nm2] + 2.0 * c[nm1])
        for i in range(nm1):
            b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
            d[i] = (c[i + 1] - c[i]) / d[i]
            c[i] *= 3.0
        c[nm1] *= 3.0
        d[nm1] = d[nm2]

    def f(q):
        q = np.asarray(q, float)
        i = np.clip(np.searchsorted(x, q, side="right") - 1, 0, n - 1)
        dx = q - x[i]
        inside = y[i] + dx * (b[i] + dx * (c[i] + dx * d[i]))
        return np.where(q < x[0], y[0] + (q - x[0]) * b[0],
                        np.where(q > x[-1], y[-1] + (q - x[-1]) * b[-1], inside))

    return f
