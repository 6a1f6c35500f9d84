"""Segment geometry: closest points of two finite segments, periodic minimum images.

A segment is ``c + s p`` with ``s`` in ``[-hl, hl]`` (centre c, unit p, half
length hl). The numba kernels take only scalars and arrays; each has a numpy
twin used by the tests.

Box convention: ``lo`` (3,) lower corner, ``size`` (3,) edge lengths, ``periodic``
(3,) int flags, ``le_offset`` the Lees-Edwards x-shift of the image one box up
in y (``G L_y t`` modulo ``L_x``). The image of a point ``x`` across ``n_y``
boxes in y sits at ``x + (n_y le_offset, n_y L_y, 0)``.

References
----------
Ericson, Real-Time Collision Detection (2005), sec. 5.1.9 (closest points of two segments).
Lees, Edwards, J. Phys. C 5 (1972) 1921, doi:10.1088/0022-3719/5/15/006.
"""

import numpy as np

from moldfiber.jit import ijit, jit


@ijit
def closest_params_bcf(b, c, f, hl):
    """(s, t) of :func:`closest_params` from ``b = pi . pj``, ``c = pi . r``, ``f = pj . r``
    (``r = ci - cj``); inlined into the callers' pair loops."""
    den = 1.0 - b * b
    if den > 1e-10:
        s = min(max((b * f - c) / den, -hl), hl)
    else:  # parallel: the middle of the overlap of the two projections
        s = min(max(0.5 * (max(-hl, -c - hl) + min(hl, -c + hl)), -hl), hl)
    t = b * s + f
    if t < -hl:
        t = -hl
        s = min(max(b * t - c, -hl), hl)
    elif t > hl:
        t = hl
        s = min(max(b * t - c, -hl), hl)
    return s, t


@jit
def closest_params(ci, pi, cj, pj, hl):
    """Parameters (s, t) of the closest points ``ci + s pi`` and ``cj + t pj``, |s|, |t| <= hl."""
    r0 = ci[0] - cj[0]
    r1 = ci[1] - cj[1]
    r2 = ci[2] - cj[2]
    b = pi[0] * pj[0] + pi[1] * pj[1] + pi[2] * pj[2]
    c = pi[0] * r0 + pi[1] * r1 + pi[2] * r2
    f = pj[0] * r0 + pj[1] * r1 + pj[2] * r2
    return closest_params_bcf(b, c, f, hl)


def closest_params_numpy(ci, pi, cj, pj, hl):
    """Numpy twin of :func:`closest_params` on (N, 3) arrays; returns (s, t) of shape (N,)."""
    r = ci - cj
    b = np.einsum("ni,ni->n", pi, pj)
    c = np.einsum("ni,ni->n", pi, r)
    f = np.einsum("ni,ni->n", pj, r)
    den = 1.0 - b * b
    par = den <= 1e-10
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(par, 0.0, (b * f - c) / np.where(par, 1.0, den))
    s0 = -c
    s = np.where(par, 0.5 * (np.maximum(-hl, s0 - hl) + np.minimum(hl, s0 + hl)), s)
    s = np.clip(s, -hl, hl)
    t = b * s + f
    lo, hi = t < -hl, t > hl
    t = np.clip(t, -hl, hl)
    s = np.where(lo | hi, np.clip(b * t - c, -hl, hl), s)
    return s, t


def segment_distance_brute(ci, pi, cj, pj, hl, n=2001):
    """Reference distance of two segments by dense sampling (tests only)."""
    s = np.linspace(-hl, hl, n)
    P = ci + s[:, None] * pi
    Q = cj + s[:, None] * pj
    d2 = ((P[:, None, :] - Q[None, :, :]) ** 2).sum(-1)
    return np.sqrt(d2.min())


@jit
def min_image(d, size, periodic, le_offset, shift):
    """Replace the separation d = xj - xi (3,) by its minimum image in place; ``shift``
    (3,) receives the displacement added to xj (image = xj + shift)."""
    shift[0] = 0.0
    shift[1] = 0.0
    shift[2] = 0.0
    if periodic[1]:
        ny = np.floor(d[1] / size[1] + 0.5)
        d[1] -= ny * size[1]
        shift[1] -= ny * size[1]
        d[0] -= ny * le_offset
        shift[0] -= ny * le_offset
    if periodic[0]:
        nx = np.floor(d[0] / size[0] + 0.5)
        d[0] -= nx * size[0]
        shift[0] -= nx * size[0]
    if periodic[2]:
        nz = np.floor(d[2] / size[2] + 0.5)
        d[2] -= nz * size[2]
        shift[2] -= nz * size[2]


def smallest_axis_distance(x, p, hl, size, periodic, chunk=256):
    """Smallest axis-to-axis distance over all pairs of segments on their nearest periodic
    images, m: brute force in numpy (rows of ``chunk`` segments against all), independent of
    the cell lists; for checks of packings and runs (a few thousand segments)."""
    x, p = np.asarray(x, float), np.asarray(p, float)
    size, per = np.asarray(size, float), np.asarray(periodic, bool)
    n, dmin = len(x), np.inf
    for i0 in range(0, n, chunk):
        i, j = np.nonzero(np.arange(i0, min(i0 + chunk, n))[:, None] < np.arange(n)[None, :])
        i += i0
        dv = x[j] - x[i]
        dv -= np.where(per, np.round(dv / size) * size, 0.0)
        s, t = closest_params_numpy(x[i], p[i], x[i] + dv, p[j], hl)
        dmin = min(dmin, np.linalg.norm(s[:, None] * p[i] - dv - t[:, None] * p[j], axis=1).min(initial=np.inf))
    return dmin

