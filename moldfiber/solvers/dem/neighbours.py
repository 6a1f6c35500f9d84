"""Neighbour search: cell lists (numba) giving candidate segment pairs within a cut-off.

Without a Lees-Edwards offset each fiber is cut into chunks of about ``2 cut`` and the
chunk centres are binned in cells of width chunk + cut
(:func:`moldfiber.solvers.dem.chunks.chunk_pairs`): thin cells whatever the fibers' directions.
Across a Lees-Edwards boundary whole fibers are binned, in cells at least
``2 hl max|p_k| + cut`` wide in direction k (a bound on the centre offset of two segments
closer than ``cut``; at most ``l + cut``); each fiber scans its 27 neighbour cells, and
across the boundary the row is shifted by the offset. Every candidate is confirmed with
the exact segment-segment distance on its minimum image, so a pair is listed once
(i < j) with the shift of j's image. Very small systems (< 32 fibers) use all pairs.
"""

import numpy as np

from moldfiber.jit import jit, pjit, prange
from moldfiber.solvers.dem.cells import cell_sort
from moldfiber.solvers.dem.chunks import chunk_pairs
from moldfiber.solvers.dem.geometry import closest_params, min_image


@jit
def _cell_of(x, lo, size, ncell, periodic, out):
    for k in range(3):
        u = (x[k] - lo[k]) / size[k]
        if periodic[k]:
            u = u - np.floor(u)
        c = int(u * ncell[k])
        out[k] = min(max(c, 0), ncell[k] - 1)


@jit
def _bin(x, lo, size, ncell, periodic):
    n = x.shape[0]
    ntot = ncell[0] * ncell[1] * ncell[2]
    cid = np.empty(n, np.int64)
    c3 = np.empty(3, np.int64)
    for i in range(n):
        _cell_of(x[i], lo, size, ncell, periodic, c3)
        cid[i] = (c3[0] * ncell[1] + c3[1]) * ncell[2] + c3[2]
    return cell_sort(cid, ntot)


@jit
def _pair_gap(x, p, i, j, hl, size, periodic, le_offset, d, sh, cj):
    """Axis distance of i and the nearest image of j, given d = xj - xi already min-imaged."""
    for k in range(3):
        cj[k] = x[i, k] + d[k]
    s, t = closest_params(x[i], p[i], cj, p[j], hl)
    r2 = 0.0
    for k in range(3):
        dk = x[i, k] + s * p[i, k] - cj[k] - t * p[j, k]
        r2 += dk * dk
    return np.sqrt(r2)


@jit
def _scan(x, p, i, hl, cut, lo, size, ncell, periodic, le_offset, start, order, out_j, out_s, write):
    """Candidates j > i of fiber i; returns their count, writes them if ``write``.

    The neighbour cells are collected first and de-duplicated, so boxes with
    one or two cells along a direction (where -1 and +1 wrap onto the same
    cell) are handled without listing a pair twice."""
    cnt = 0
    d = np.empty(3)
    sh = np.empty(3)
    c3 = np.empty(3, np.int64)
    c0 = np.empty(3, np.int64)
    cells = np.empty(27, np.int64)
    cjw = np.empty(3)
    nc = 0
    rc = 2.0 * hl + cut
    xi = x[i].copy()
    xs = np.empty(3)
    _cell_of(xi, lo, size, ncell, periodic, c3)
    for oy in range(-1, 2):
        cy = c3[1] + oy
        w = 0
        if cy < 0 or cy >= ncell[1]:
            if not periodic[1]:
                continue
            w = -1 if cy < 0 else 1
            cy -= w * ncell[1]
        # the row across a Lees-Edwards boundary: look up around x_i - w * offset
        for k in range(3):
            xs[k] = xi[k]
        xs[0] -= w * le_offset
        _cell_of(xs, lo, size, ncell, periodic, c0)
        for ox in range(-1, 2):
            cx = c0[0] + ox
            if cx < 0 or cx >= ncell[0]:
                if not periodic[0]:
                    continue
                cx = cx % ncell[0]
            for oz in range(-1, 2):
                cz = c3[2] + oz
                if cz < 0 or cz >= ncell[2]:
                    if not periodic[2]:
                        continue
                    cz = cz % ncell[2]
                c = (cx * ncell[1] + cy) * ncell[2] + cz
                seen = False
                for e in range(nc):
                    if cells[e] == c:
                        seen = True
                        break
                if not seen:
                    cells[nc] = c
                    nc += 1
    for e in range(nc):
        c = cells[e]
        for q in range(start[c], start[c + 1]):
            j = order[q]
            if j <= i:
                continue
            for k in range(3):
                d[k] = x[j, k] - xi[k]
            min_image(d, size, periodic, le_offset, sh)
            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > rc * rc:
                continue
            # bounding boxes of the two segments grown by cut: most candidates fail here,
            # before the closest-point computation (planar packings: thin boxes in y)
            far = False
            for k in range(3):
                if abs(d[k]) > hl * (abs(p[i, k]) + abs(p[j, k])) + cut:
                    far = True
                    break
            if far:
                continue
            if _pair_gap(x, p, i, j, hl, size, periodic, le_offset, d, sh, cjw) < cut:
                if write:
                    out_j[cnt] = j
                    out_s[cnt, 0] = sh[0]
                    out_s[cnt, 1] = sh[1]
                    out_s[cnt, 2] = sh[2]
                cnt += 1
    return cnt


@pjit
def _pairs_cells(x, p, hl, cut, lo, size, ncell, periodic, le_offset):
    n = x.shape[0]
    start, order = _bin(x, lo, size, ncell, periodic)
    counts = np.zeros(n + 1, np.int64)
    dummy_j = np.empty(0, np.int64)
    dummy_s = np.empty((0, 3))
    for i in prange(n):
        counts[i + 1] = _scan(x, p, i, hl, cut, lo, size, ncell, periodic, le_offset,
                              start, order, dummy_j, dummy_s, False)
    for i in range(n):
        counts[i + 1] += counts[i]
    m = counts[n]
    pi = np.empty(m, np.int64)
    pj = np.empty(m, np.int64)
    ps = np.empty((m, 3))
    for i in prange(n):
        a = counts[i]
        b = counts[i + 1]
        if b > a:
            _scan(x, p, i, hl, cut, lo, size, ncell, periodic, le_offset,
                  start, order, pj[a:b], ps[a:b], True)
            for q in range(a, b):
                pi[q] = i
    return pi, pj, ps


@pjit
def _pairs_all(x, p, hl, cut, size, periodic, le_offset):
    n = x.shape[0]
    flag = np.zeros((n, n), np.bool_)
    for i in prange(n):
        d = np.empty(3)
        sh = np.empty(3)
        cjw = np.empty(3)
        for j in range(i + 1, n):
            for k in range(3):
                d[k] = x[j, k] - x[i, k]
            min_image(d, size, periodic, le_offset, sh)
            if _pair_gap(x, p, i, j, hl, size, periodic, le_offset, d, sh, cjw) < cut:
                flag[i, j] = True
    m = 0
    for i in range(n):
        for j in range(i + 1, n):
            if flag[i, j]:
                m += 1
    pi = np.empty(m, np.int64)
    pj = np.empty(m, np.int64)
    ps = np.empty((m, 3))
    q = 0
    d = np.empty(3)
    sh = np.empty(3)
    for i in range(n):
        for j in range(i + 1, n):
            if flag[i, j]:
                for k in range(3):
                    d[k] = x[j, k] - x[i, k]
                min_image(d, size, periodic, le_offset, sh)
                pi[q] = i
                pj[q] = j
                ps[q, 0] = sh[0]
                ps[q, 1] = sh[1]
                ps[q, 2] = sh[2]
                q += 1
    return pi, pj, ps


def find_pairs(x, p, half_length, cut, lo, size, periodic, le_offset=0.0):
    """Pairs (i, j, shift) of segments whose surface-axis distance is below ``cut``.

    Parameters
    ----------
    x, p : (N, 3) centres (m) and unit directions.
    half_length : l/2, m.
    cut : axis-to-axis distance threshold, m (``d + delta_lub + skin``).
    lo, size : (3,) box corner and edge lengths, m; periodic : (3,) bools.
    le_offset : Lees-Edwards x-shift of the image one box up in y, m.

    Returns
    -------
    i, j : (M,) int arrays with i < j; shift : (M, 3) image displacement of j, m.
    """
    x = np.ascontiguousarray(x, float)
    p = np.ascontiguousarray(p, float)
    size = np.asarray(size, float)
    per = np.asarray(periodic, np.int64)
    if np.any(per & (size <= 2.0 * (2 * half_length + cut))):
        raise ValueError("periodic box edge must exceed 2 (l + cut) for a unique minimum image; "
                         f"got size {size}, l + cut = {2 * half_length + cut}")
    if x.shape[0] < 2:
        return np.empty(0, np.int64), np.empty(0, np.int64), np.empty((0, 3))
    if x.shape[0] >= 32 and le_offset == 0.0:
        # fiber chunks in cells: faster where fibers point every way (the same pairs)
        return chunk_pairs(x, p, float(half_length), float(cut), lo, size, per)
    lo = np.array(lo, float)
    size = size.copy()
    for k in range(3):
        if not per[k]:  # the cells span the fibers, not a (possibly unbounded) box
            lo[k] = x[:, k].min()
            size[k] = x[:, k].max() - lo[k] + 1e-12 * (1.0 + abs(lo[k]))
    # a pair closer than cut is at most hl (|p_ik| + |p_jk|) + cut apart in direction k, so cells
    # of width 2 hl max|p_k| + cut suffice for the 27-cell stencil (aligned fibers: thin cells)
    width = 2.0 * half_length * np.abs(p).max(axis=0) + cut
    ncell = np.maximum(np.minimum(size // width, 1 << 20).astype(np.int64), 1)
    if np.prod(ncell) > 8 * x.shape[0] + 64:  # sparse systems: cap the number of cells
        ncell = np.maximum((ncell * (8 * x.shape[0] / np.prod(ncell)) ** (1 / 3)).astype(np.int64), 1)
    if x.shape[0] < 32:
        return _pairs_all(x, p, float(half_length), float(cut), size, per, float(le_offset))
    return _pairs_cells(x, p, float(half_length), float(cut), lo, size,
                        ncell, per, float(le_offset))
