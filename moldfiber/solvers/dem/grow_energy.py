"""The objective of the growth migration (:mod:`moldfiber.solvers.dem.grow`): overlaps, walls, A.

Per pair five overlap points (the closest points and each fiber end against the other
fiber), on scalars in one numba loop; the walls and the orientation penalty are those
of :func:`moldfiber.solvers.dem.sam.sam_objective`.
"""

import numpy as np

from moldfiber.jit import ijit, jit
from moldfiber.solvers.dem.geometry import closest_params_bcf
from moldfiber.solvers.dem.sam import sam_objective, unit_rows


@ijit
def _closest(x, p, i, j, sx, sy, sz, hl):
    """:func:`~moldfiber.solvers.dem.geometry.closest_params` of fiber i and the image ``x_j + sh`` of
    fiber j, on scalars (no array views in the pair loop)."""
    r0 = x[i, 0] - x[j, 0] - sx
    r1 = x[i, 1] - x[j, 1] - sy
    r2 = x[i, 2] - x[j, 2] - sz
    b = p[i, 0] * p[j, 0] + p[i, 1] * p[j, 1] + p[i, 2] * p[j, 2]
    c = p[i, 0] * r0 + p[i, 1] * r1 + p[i, 2] * r2
    f = p[j, 0] * r0 + p[j, 1] * r1 + p[j, 2] * r2
    return closest_params_bcf(b, c, f, hl)


@ijit
def _point(x, p, i, j, sx, sy, sz, s, t, sep, w, gx, gp):
    """Add ``w`` times the gradient of ``(sep - |x_i + s p_i - x_j - sh - t p_j|)_+^2`` at fixed
    s, t (optimal or an end, so their variation does not enter); returns (overlap^2, overlap)."""
    d0 = x[i, 0] + s * p[i, 0] - x[j, 0] - sx - t * p[j, 0]
    d1 = x[i, 1] + s * p[i, 1] - x[j, 1] - sy - t * p[j, 1]
    d2 = x[i, 2] + s * p[i, 2] - x[j, 2] - sz - t * p[j, 2]
    dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    ov = sep - dist
    if ov <= 0.0:
        return 0.0, ov
    if dist < 1e-9 * sep:  # coincident points: push along the common normal (any unit vector)
        d0 = p[i, 1] * p[j, 2] - p[i, 2] * p[j, 1]
        d1 = p[i, 2] * p[j, 0] - p[i, 0] * p[j, 2]
        d2 = p[i, 0] * p[j, 1] - p[i, 1] * p[j, 0]
        dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if dist < 1e-9:
            d0, d1, d2 = p[i, 1], -p[i, 0], (0.0 if abs(p[i, 2]) < 0.9 else 1.0)
            dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    c = -2.0 * w * ov / dist
    for k, dk in ((0, d0), (1, d1), (2, d2)):
        gx[i, k] += c * dk
        gx[j, k] -= c * dk
        gp[i, k] += s * c * dk
        gp[j, k] -= t * c * dk
    return ov * ov, ov


@jit
def grow_objective(x, q, pi, pj, ps, hl, a, sep, lo, size, periodic, A_target, lam, gx, gq, align=0.0):
    """The SAM objective of :func:`~moldfiber.solvers.dem.sam.sam_objective` (walls, orientation
    penalty) with five overlap points per pair: the closest points and each fiber end against
    the other fiber. Zero exactly when no axis distance is below ``sep`` (every term is a
    distance between points of the two axes, the closest pair among them); the end terms
    make the energy of nearly parallel pairs smooth (with the closest points alone, the
    overlap sits at one end or the other and its gradient flips as the pair turns).
    Each overlapping pair's energy is weighted by ``1 + align (1 - (p_i . p_j)^2)``: a torque
    that turns crossing, overlapping fibers towards each other (a pair crossing at both
    midpoints has no lever arm otherwise); it vanishes with the overlap, so the zero set is
    unchanged. Fills gx, gq (q need not be unit); returns (E, largest overlap or wall
    penetration)."""
    n = x.shape[0]
    e0 = np.empty(0, np.int64)
    E, worst = sam_objective(x, q, e0, e0, np.empty((0, 3)), hl, a, sep, lo, size, periodic, A_target, lam,
                             gx, gq)
    p, qn = unit_rows(q)
    gp = np.zeros_like(q)
    for m in range(pi.shape[0]):
        i = pi[m]
        j = pj[m]
        sx, sy, sz = ps[m, 0], ps[m, 1], ps[m, 2]
        s, t = _closest(x, p, i, j, sx, sy, sz, hl)
        d0 = x[i, 0] + s * p[i, 0] - x[j, 0] - sx - t * p[j, 0]
        d1 = x[i, 1] + s * p[i, 1] - x[j, 1] - sy - t * p[j, 1]
        d2 = x[i, 2] + s * p[i, 2] - x[j, 2] - sz - t * p[j, 2]
        if d0 * d0 + d1 * d1 + d2 * d2 >= sep * sep:
            continue  # the closest points do not overlap: no other pair of points does (most pairs: no call)
        b = p[i, 0] * p[j, 0] + p[i, 1] * p[j, 1] + p[i, 2] * p[j, 2]
        w = 1.0 + align * (1.0 - b * b)
        e, ov = _point(x, p, i, j, sx, sy, sz, s, t, sep, w, gx, gp)
        worst = max(worst, ov)
        for end in (-hl, hl):
            # end of i against j, and end of j against i
            c = ((x[i, 0] + end * p[i, 0] - x[j, 0] - sx) * p[j, 0] + (x[i, 1] + end * p[i, 1] - x[j, 1] - sy) * p[j, 1]
                 + (x[i, 2] + end * p[i, 2] - x[j, 2] - sz) * p[j, 2])
            e += _point(x, p, i, j, sx, sy, sz, end, min(max(c, -hl), hl), sep, w, gx, gp)[0]
            c = ((x[j, 0] + sx + end * p[j, 0] - x[i, 0]) * p[i, 0] + (x[j, 1] + sy + end * p[j, 1] - x[i, 1]) * p[i, 1]
                 + (x[j, 2] + sz + end * p[j, 2] - x[i, 2]) * p[i, 2])
            e += _point(x, p, i, j, sx, sy, sz, min(max(c, -hl), hl), end, sep, w, gx, gp)[0]
        E += w * e
        # d w / d p_i = -2 align b p_j (and i <-> j)
        c = -2.0 * align * b * e
        for k in range(3):
            gp[i, k] += c * p[j, k]
            gp[j, k] += c * p[i, k]
    for i in range(n):
        pg = p[i, 0] * gp[i, 0] + p[i, 1] * gp[i, 1] + p[i, 2] * gp[i, 2]
        for k in range(3):
            gq[i, k] += (gp[i, k] - pg * p[i, k]) / qn[i]
    return E, worst
