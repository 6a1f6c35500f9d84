"""Migration of a fiber packing (the kernel of :func:`moldfiber.solvers.dem.rve.generate_rve`).

The objective of Schneider's sequential addition and migration, extended by the
directions: squared overlaps of pairs and with the walls plus a penalty on the
orientation tensor (numba), minimised by a limited-memory BFGS in blocks between
cell-list pair searches.

References
----------
Schneider, Comput. Mech. 59 (2017) 247, doi:10.1007/s00466-016-1350-7 (SAM).
Nocedal, Wright, Numerical Optimization, 2nd ed. (2006), alg. 7.4 (L-BFGS).
"""

import time

import numpy as np

from moldfiber.jit import jit
from moldfiber.solvers.dem.geometry import closest_params
from moldfiber.solvers.dem.neighbours import find_pairs


@jit
def unit_rows(q):
    """Unit directions p = q / |q| of the rows of q (N, 3), and the norms |q|."""
    n = q.shape[0]
    p = np.empty_like(q)
    qn = np.empty(n)
    for i in range(n):
        qn[i] = np.sqrt(q[i, 0] ** 2 + q[i, 1] ** 2 + q[i, 2] ** 2)
        for k in range(3):
            p[i, k] = q[i, k] / qn[i]
    return p, qn


@jit
def add_overlap_point(x, p, i, j, sh, s, t, sep, gx, gp, dv):
    """Add the overlap ``(sep - |x_i + s p_i - x_j - sh - t p_j|)_+^2`` and its gradient (at fixed
    s, t: they are optimal or an end, so their variation does not enter); returns (E, overlap)."""
    for k in range(3):
        dv[k] = x[i, k] + s * p[i, k] - x[j, k] - sh[k] - t * p[j, k]
    dist = np.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
    ov = sep - dist
    if ov <= 0.0:
        return 0.0, ov
    if dist < 1e-9 * sep:  # coincident points: push along the common normal (any unit vector)
        dv[0] = p[i, 1] * p[j, 2] - p[i, 2] * p[j, 1]
        dv[1] = p[i, 2] * p[j, 0] - p[i, 0] * p[j, 2]
        dv[2] = p[i, 0] * p[j, 1] - p[i, 1] * p[j, 0]
        dist = np.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
        if dist < 1e-9:
            dv[0] = p[i, 1]
            dv[1] = -p[i, 0]
            dv[2] = 0.0 if abs(p[i, 2]) < 0.9 else 1.0
            dist = np.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
    for k in range(3):
        gk = -2.0 * ov * dv[k] / dist
        gx[i, k] += gk
        gx[j, k] -= gk
        gp[i, k] += s * gk
        gp[j, k] -= t * gk
    return ov * ov, ov


@jit
def sam_objective(x, q, pi, pj, ps, hl, a, sep, lo, size, periodic, A_target, lam, gx, gq):
    """SAM migration objective of centres x (N, 3) and direction vectors q (N, 3) (p = q/|q|):

    ``E = sum_pairs (sep - dist)_+^2 + sum_ends (wall penetration)_+^2 + lam ||A(p) - A_target||_F^2``

    with the wall term in non-periodic directions (both ends plus the radius inside the
    region). Fills the gradients gx, gq and returns (E, largest overlap or wall penetration).
    The gradient of the segment distance is the unit normal n at the closest points
    ``x_i + s p_i``, ``x_j + t p_j`` (s, t are optimal, so their variation does not enter):
    d dist = n . (dx_i + s dp_i - dx_j - t dp_j)."""
    n = x.shape[0]
    p, qn = unit_rows(q)
    gx[:] = 0.0
    gp = np.zeros_like(q)
    E = 0.0
    worst = 0.0
    cj = np.empty(3)
    dv = np.empty(3)
    for m in range(pi.shape[0]):
        i = pi[m]
        j = pj[m]
        for k in range(3):
            cj[k] = x[j, k] + ps[m, k]
        s, t = closest_params(x[i], p[i], cj, p[j], hl)
        e, ov = add_overlap_point(x, p, i, j, ps[m], s, t, sep, gx, gp, dv)
        E += e
        worst = max(worst, ov)
    for i in range(n):
        for k in range(3):
            if periodic[k]:
                continue
            ext = hl * abs(p[i, k]) + a
            sg = 1.0 if p[i, k] >= 0.0 else -1.0
            v = lo[k] - (x[i, k] - ext)  # below the lower wall
            if v > 0.0:
                E += v * v
                worst = max(worst, v)
                gx[i, k] -= 2.0 * v
                gp[i, k] += 2.0 * v * hl * sg
            v = (x[i, k] + ext) - (lo[k] + size[k])  # beyond the upper wall
            if v > 0.0:
                E += v * v
                worst = max(worst, v)
                gx[i, k] += 2.0 * v
                gp[i, k] += 2.0 * v * hl * sg
    # orientation tensor term
    dA = np.zeros((3, 3))
    for i in range(n):
        for k in range(3):
            for l in range(3):
                dA[k, l] += p[i, k] * p[i, l] / n
    for k in range(3):
        for l in range(3):
            dA[k, l] -= A_target[k, l]
            E += lam * dA[k, l] ** 2
    c = 4.0 * lam / n
    for i in range(n):
        for k in range(3):
            gp[i, k] += c * (dA[k, 0] * p[i, 0] + dA[k, 1] * p[i, 1] + dA[k, 2] * p[i, 2])
    # chain rule through p = q/|q|
    for i in range(n):
        pg = p[i, 0] * gp[i, 0] + p[i, 1] * gp[i, 1] + p[i, 2] * gp[i, 2]
        for k in range(3):
            gq[i, k] = (gp[i, k] - pg * p[i, k]) / qn[i]
    return E, worst


def wrap(x, lo, size, periodic):
    """Map periodic coordinates of x (N, 3) into [lo, lo + size) in place; returns x."""
    for k in range(3):
        if periodic[k]:
            x[:, k] = lo[k] + np.mod(x[:, k] - lo[k], size[k])
    return x


def _lbfgs(fun, v, maxiter, *, max_step, max_total, m=8):
    """Minimise ``fun(v) -> (f, g)`` by limited-memory BFGS with Armijo backtracking.

    The textbook method (Nocedal & Wright, Numerical Optimization, alg. 7.4; scipy's
    L-BFGS-B spent most of its time in bound handling that the migration does not need),
    with a trust cap: no component moves by more than ``max_step`` per iteration, and
    the run stops once any component has moved by ``max_total`` (the pair list is only
    valid within the skin). Returns (v, f, iterations)."""
    v0 = v.copy()
    f, g = fun(v)
    S, Y, rho = [], [], []
    it = 0
    for it in range(1, maxiter + 1):
        q = g.copy()
        alpha = []
        for s, y, r in zip(reversed(S), reversed(Y), reversed(rho)):
            al = r * (s @ q)
            alpha.append(al)
            q -= al * y
        if S:
            q *= (S[-1] @ Y[-1]) / (Y[-1] @ Y[-1])
        for (s, y, r), al in zip(zip(S, Y, rho), reversed(alpha)):
            q += s * (al - r * (y @ q))
        d = -q
        gd = g @ d
        if not gd < 0.0:
            S, Y, rho = [], [], []
            d = -g
            gd = -(g @ g)
        if gd == 0.0:
            break
        step = min(1.0, max_step / max(np.abs(d).max(), 1e-300))
        for _ in range(30):
            fn, gn = fun(v + step * d)
            if fn <= f + 1e-4 * step * gd:
                break
            step *= 0.5
        else:
            break
        s = step * d
        y = gn - g
        v = v + s
        f, g = fn, gn
        sy = s @ y
        if sy > 1e-12 * np.sqrt((s @ s) * (y @ y)):
            S.append(s)
            Y.append(y)
            rho.append(1.0 / sy)
            if len(S) > m:
                S.pop(0)
                Y.pop(0)
                rho.pop(0)
        if f == 0.0 or np.abs(v - v0).max() > max_total:
            break
    return v, f, it


def migrate(x, p, lo, size, periodic, hl, a, sep, skin, A_target, lam, a_tol, ov_tol, max_blocks, stats):
    """SAM migration: minimise :func:`sam_objective` over centres and directions by L-BFGS,
    in blocks of 200 iterations between which the pair list is rebuilt, periodic
    coordinates are wrapped and the directions renormalised. Ends when no pair overlaps
    by more than ``ov_tol`` (nor pierces a wall) and ``|A - A_target| < a_tol``;
    returns (x, p, worst, dA)."""
    # aim a little beyond (pairs 1 % further apart, walls 1 % of sep further in), so that
    # the residuals the orientation penalty leaves at the minimum are not overlaps
    target = 1.01 * sep
    margin = np.where(periodic, 0.0, 0.01 * sep)
    lo_in, size_in = lo + margin, size - 2.0 * margin
    gx = np.zeros_like(x)
    gq = np.zeros_like(p)
    n = len(x)
    worst, dA = np.inf, np.inf
    for _ in range(max_blocks + 1):
        p = p / np.linalg.norm(p, axis=1, keepdims=True)
        x = wrap(x, lo, size, periodic)
        i, j, s = find_pairs(x, p, hl, sep + skin, lo, size, periodic, 0.0)
        stats["pair_searches"] += 1
        _, worst = sam_objective(x, p, i, j, s, hl, a, sep, lo, size, periodic, A_target, lam, gx, gq)
        dA = np.abs(p.T @ p / n - A_target).max()
        if (worst <= ov_tol and dA < a_tol) or _ == max_blocks:
            break
        if time.monotonic() > stats.get("deadline", np.inf):  # the caller's time budget ran out
            break

        # work in units of the separation; directions scaled so that a unit change moves an end by ~sep
        def fun(v):
            v = v.reshape(2, -1, 3)
            E, _ = sam_objective(v[0] * sep, v[1] * (sep / hl), i, j, s, hl, a, target, lo_in, size_in,
                                  periodic, A_target, lam, gx, gq)
            return E / sep**2, np.concatenate([gx.ravel() / sep, gq.ravel() / (hl * sep)])

        v, _, its = _lbfgs(fun, np.concatenate([x.ravel() / sep, p.ravel() * (hl / sep)]), 200,
                           max_step=0.25, max_total=0.45 * skin / sep)
        stats["iterations"] += its
        v = v.reshape(2, -1, 3)
        x, p = v[0] * sep, v[1] * (sep / hl)
    return x, p, worst, dA
