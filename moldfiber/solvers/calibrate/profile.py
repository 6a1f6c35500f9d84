"""Profile uncertainty: the misfit over one parameter with the others re-optimized.

The interval is where the profile stays below ``J_min + sigma^2 / n_eff``
(see :mod:`moldfiber.solvers.calibrate.fit`). ``n_eff`` counts independent residuals
after their autocorrelation: ``n / tau``, ``tau = 1 + 2 sum_k rho_k`` summed up
to the first ``rho_k <= 0`` (a simple form of Geyer's initial-positive-sequence
window, Stat. Sci. 7 (1992) 473, doi:10.1214/ss/1177011137). The residuals are
not centred: a bias common to a whole curve counts as correlation.
"""

import numpy as np

from moldfiber.solvers.calibrate.local import polish


def n_eff(series, n, p):
    """Independent residuals ``n / tau``, ``tau = 1 + 2 sum rho_k`` summed to the first rho_k <= 0.

    ``rho_k`` is the autocorrelation at lag k pooled over the residual series
    (one per curve and component); the result is clipped to [p + 1, n].
    """
    c0 = sum(float(np.dot(s, s)) for s in series)
    if c0 <= 0:
        return float(n), 0.0
    tau, rho1 = 1.0, None
    for k in range(1, max(s.size for s in series)):
        rho = sum(float(np.dot(s[:-k], s[k:])) for s in series if s.size > k) / c0
        rho1 = rho if rho1 is None else rho1
        if rho <= 0:
            break
        tau += 2.0 * rho
    return float(np.clip(n / tau, p + 1, n)), float(rho1 or 0.0)


def profile(obj, space, u_best, J_best, i, dJ, n_grid):
    """Profile J over coordinate i (others re-optimized) and the interval where J <= J_best + dJ."""
    lo, hi = space.lo[i], space.hi[i]
    span = hi - lo
    e = np.zeros_like(u_best)
    e[i] = 1e-3 * span
    Jp, Jm = obj(space.to_x(np.stack([np.clip(u_best + e, space.lo, space.hi),
                                      np.clip(u_best - e, space.lo, space.hi)])))
    a = max((Jp + Jm - 2 * J_best) / (2 * e[i] ** 2), 1e-300)
    s = np.sqrt(dJ / a)  # local quadratic estimate of the half-width, to place grid points
    grid = np.concatenate([np.linspace(lo, hi, n_grid), u_best[i] + s * np.array([-4, -2, -1, -0.5, 0.5, 1, 2, 4])])
    grid = np.unique(np.clip(grid, lo, hi))
    free = np.ones(u_best.size, dtype=bool)
    free[i] = False
    J = np.empty(grid.size)
    if not free.any():
        U = np.repeat(u_best[None], grid.size, axis=0)
        U[:, i] = grid
        J[:] = obj(space.to_x(U))
    else:
        k0 = int(np.searchsorted(grid, u_best[i]))
        for order in (range(k0, grid.size), range(k0 - 1, -1, -1)):  # walk outward, warm starts
            u = u_best.copy()
            for k in order:
                u[i] = grid[k]
                u, J[k] = polish(obj, space, u, free, maxiter=30)
    gu = np.append(grid, u_best[i])
    gJ = np.append(J, J_best)
    order = np.argsort(gu)
    gu, gJ = gu[order], gJ[order]
    r = np.sqrt(np.maximum(gJ - J_best, 0.0))  # ~ linear in u near the minimum
    target = np.sqrt(dJ)
    kb = int(np.flatnonzero(gu == u_best[i])[0])

    def crossing(ks):
        prev = kb
        for k in ks:
            if r[k] >= target:
                f = (target - r[prev]) / (r[k] - r[prev]) if r[k] > r[prev] else 1.0
                return gu[prev] + f * (gu[k] - gu[prev]), False
            prev = k
        return gu[ks[-1]] if len(ks) else gu[kb], True

    ulo, at_lo = crossing(list(range(kb - 1, -1, -1)))
    uhi, at_hi = crossing(list(range(kb + 1, gu.size)))
    at_lo = at_lo and np.isclose(ulo, lo)
    at_hi = at_hi and np.isclose(uhi, hi)
    return (ulo, uhi, at_lo, at_hi), {"u": gu.tolist(), "value": space.to_x_list(i, gu), "J": gJ.tolist()}
