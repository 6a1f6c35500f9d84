"""The optimizer's coordinates and the local polish (L-BFGS-B with batched central differences)."""

import numpy as np
from scipy.optimize import minimize


class Space:
    """Map between physical parameters and the optimizer's scaled coordinates."""

    def __init__(self, names, bounds, log):
        self.names = names
        self.log = np.array([log[n] for n in names])
        lo = np.array([bounds[n][0] for n in names], dtype=float)
        hi = np.array([bounds[n][1] for n in names], dtype=float)
        self.lo, self.hi = self.to_u(lo), self.to_u(hi)

    def to_u(self, x):
        x = np.asarray(x, dtype=float)
        return np.where(self.log, np.log10(np.where(self.log, x, 1.0)), x)

    def to_x(self, u):
        u = np.asarray(u, dtype=float)
        return np.where(self.log, 10.0 ** u, u)

    def to_x_list(self, i, u):
        """Physical values of coordinate ``i`` at ``u``, as a list."""
        return (10.0 ** np.asarray(u)).tolist() if self.log[i] else np.asarray(u).tolist()


def value_grad(obj, space, u, free):
    """J and its central-difference gradient over the ``free`` coordinates, one batch."""
    free = np.flatnonzero(free)
    d = 1e-4 * (space.hi - space.lo)
    U = np.repeat(u[None], 1 + 2 * free.size, axis=0)
    for k, i in enumerate(free):
        U[1 + 2 * k, i] = min(u[i] + d[i], space.hi[i])
        U[2 + 2 * k, i] = max(u[i] - d[i], space.lo[i])
    J = obj(space.to_x(U))
    g = np.zeros(free.size)
    for k, i in enumerate(free):
        g[k] = (J[1 + 2 * k] - J[2 + 2 * k]) / (U[1 + 2 * k, i] - U[2 + 2 * k, i])
    return J[0], g


def polish(obj, space, u0, free, maxiter=60):
    free = np.asarray(free, dtype=bool)
    if not free.any():
        return u0, float(obj(space.to_x(u0[None]))[0])
    u = u0.copy()

    def fg(v):
        u[free] = v
        return value_grad(obj, space, u, free)

    res = minimize(fg, u0[free], jac=True, method="L-BFGS-B",
                   bounds=list(zip(space.lo[free], space.hi[free])), options={"maxiter": maxiter})
    u[free] = res.x
    return u, float(res.fun)
