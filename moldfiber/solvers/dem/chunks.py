"""Fiber pair search for dense packings: a cell list of fiber chunks.

Long fibers in cells of one fiber length scan many far candidates; cutting each
fiber into chunks of about twice the cut-off and binning the chunk centres keeps
the candidates near. Used by the growth migration (:mod:`moldfiber.solvers.dem.grow`)
and the randomness checks of its packings; the same pairs as
:func:`moldfiber.solvers.dem.neighbours.find_pairs` (tested).
"""

import numpy as np

from moldfiber.jit import jit
from moldfiber.solvers.dem.geometry import closest_params
from moldfiber.solvers.dem.cells import cell_sort


@jit
def _chunk_pairs(x, p, hl, cut, lo, size, periodic, m, cap):
    """Fiber pairs (i < j, shift of j's image) with axis distance below ``cut``: each fiber is cut
    into m chunks of length lc = 2 hl/m, the chunk centres are binned in cells of width >= lc +
    cut (two chunks within cut of each other have centres closer than that), each fiber's chunks
    scan the 27 neighbouring cells, and every new candidate fiber is confirmed with the exact
    segment distance on the minimum image of the centres. Returns (i, j, shift, count); count >
    cap means the buffers were too small (nothing past cap is written)."""
    n = x.shape[0]
    lc = 2.0 * hl / m
    w = lc + cut
    nc = np.empty(3, np.int64)
    clo = np.empty(3)
    csz = np.empty(3)
    for k in range(3):
        if periodic[k]:
            clo[k] = lo[k]
            csz[k] = size[k]
        else:  # the chunk centres' extent (fibers may sit anywhere in a non-periodic direction)
            a0 = np.inf
            a1 = -np.inf
            for i in range(n):
                for e in (-1.0, 1.0):
                    v = x[i, k] + e * hl * p[i, k]
                    a0 = min(a0, v)
                    a1 = max(a1, v)
            clo[k] = a0
            csz[k] = a1 - a0 + 1e-9 * w
        nc[k] = max(1, min(int(csz[k] / w), 512))
    nch = n * m
    cid = np.empty(nch, np.int64)
    cc = np.empty((nch, 3))
    for i in range(n):
        for c in range(m):
            s = -hl + (c + 0.5) * lc
            cell = 0
            for k in range(3):
                v = x[i, k] + s * p[i, k]
                if periodic[k]:
                    v = clo[k] + ((v - clo[k]) % csz[k])
                cc[i * m + c, k] = v
                b = int((v - clo[k]) / csz[k] * nc[k])
                b = min(max(b, 0), nc[k] - 1)
                cell = cell * nc[k] + b
            cid[i * m + c] = cell
    ntot = nc[0] * nc[1] * nc[2]
    start, order = cell_sort(cid, ntot)
    mark = np.full(n, -1, np.int64)
    pi = np.empty(cap, np.int64)
    pj = np.empty(cap, np.int64)
    ps = np.empty((cap, 3))
    cells = np.empty(27, np.int64)
    dv = np.empty(3)
    cj = np.empty(3)
    cnt = 0
    w2 = w * w
    for i in range(n):
        mark[i] = i
        for c in range(m):
            q0 = i * m + c
            # the (de-duplicated) neighbour cells of this chunk
            b = np.empty(3, np.int64)
            rem = cid[q0]
            for k in range(2, -1, -1):
                b[k] = rem % nc[k]
                rem //= nc[k]
            ncell = 0
            for o0 in range(-1, 2):
                for o1 in range(-1, 2):
                    for o2 in range(-1, 2):
                        cell = 0
                        ok = True
                        for k, o in ((0, o0), (1, o1), (2, o2)):
                            bk = b[k] + o
                            if bk < 0 or bk >= nc[k]:
                                if periodic[k]:
                                    bk %= nc[k]
                                else:
                                    ok = False
                            cell = cell * nc[k] + bk
                        if ok:
                            dup = False
                            for r in range(ncell):
                                if cells[r] == cell:
                                    dup = True
                            if not dup:
                                cells[ncell] = cell
                                ncell += 1
            for r in range(ncell):
                for t in range(start[cells[r]], start[cells[r] + 1]):
                    q1 = order[t]
                    j = q1 // m
                    if j <= i or mark[j] == i:
                        continue
                    r2 = 0.0
                    for k in range(3):
                        dk = cc[q1, k] - cc[q0, k]
                        if periodic[k]:
                            dk -= size[k] * np.floor(dk / size[k] + 0.5)
                        r2 += dk * dk
                    if r2 >= w2:
                        continue
                    mark[j] = i
                    for k in range(3):
                        dk = x[j, k] - x[i, k]
                        sh = 0.0
                        if periodic[k]:
                            sh = -size[k] * np.floor(dk / size[k] + 0.5)
                        dv[k] = sh
                        cj[k] = x[j, k] + sh
                    s, u = closest_params(x[i], p[i], cj, p[j], hl)
                    r2 = 0.0
                    for k in range(3):
                        dk = x[i, k] + s * p[i, k] - cj[k] - u * p[j, k]
                        r2 += dk * dk
                    if r2 < cut * cut:
                        if cnt < cap:
                            pi[cnt] = i
                            pj[cnt] = j
                            for k in range(3):
                                ps[cnt, k] = dv[k]
                        cnt += 1
    return pi, pj, ps, cnt


def chunk_pairs(x, p, hl, cut, lo, size, periodic):
    """Pairs (i, j, shift) with axis distance below ``cut`` (see :func:`_chunk_pairs`); the chunk
    count per fiber is about l / (2 cut), the optimum of the candidate count."""
    per = np.asarray(periodic, np.int64)
    size = np.asarray(size, float)
    if np.any(per & (size <= 2.0 * (2.0 * hl + cut))):
        raise ValueError("periodic RVE edges must exceed 2 (l + cut) for a unique minimum image; "
                         f"got size {size} m, l + cut = {2 * hl + cut} m")
    m = max(1, int(round(hl / cut)))
    cap = 32 * len(x) + 64
    while True:
        i, j, s, cnt = _chunk_pairs(np.ascontiguousarray(x, float), np.ascontiguousarray(p, float), float(hl),
                                    float(cut), np.asarray(lo, float), size, per, m, cap)
        if cnt <= cap:
            return i[:cnt], j[:cnt], s[:cnt]
        cap = cnt + 64
