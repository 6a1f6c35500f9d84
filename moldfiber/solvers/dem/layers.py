"""Layered start for dense RVEs: bundles of parallel fibers, one direction per layer.

Random packings of l/d = 25 fibers jam near 15-17 % between walls (the migration of
:mod:`moldfiber.solvers.dem.sam` stalls there, and random close packing of such rods is
about 5.4 d/l = 22 % for isotropic orientations). Locally parallel fibers pack far
denser, and the orientation tensor only constrains the average. So the region is cut
into layers normal to y (the thickness direction of the planar elongation); layer k
holds ``n / n_layers`` parallel fibers of direction ``q_k``, with the ``q_k`` drawn
such that ``mean(q_k q_k) = A`` exactly (:func:`~moldfiber.solvers.dem.acg.sample_orientations`).
In its layer each fiber is a node of a hexagonal lattice of columns normal to ``q_k``
(column spacing s, the largest for which the layer still holds its fibers), with a
random shift of every column along ``q_k`` and an end gap of ``sep`` between fibers of
a column; a fiber is kept when its bounding box lies in its layer and inside the walls
(non-periodic edges), or its centre in the period (periodic edges; conflicts across the
periodic seam are removed). Fibers of different layers cannot touch (their bounding boxes
are ``>= sep - d`` apart in y), so the start is free of overlaps by construction. A
small random tilt and offset per fiber, within the slack ``s - sep``, breaks the exact
parallelism; :func:`~moldfiber.solvers.dem.rve.generate_rve` then polishes with one migration
(clears what the jitter made and puts A within ``a_tol``).

This is an ordered structure (a plywood of bundles), not a random packing: its second-order
tensor is the target, its fourth-order moments and the local alignment are not those of a
random packing at the same A.
"""

import numpy as np

from moldfiber.solvers.dem.acg import sample_orientations
from moldfiber.solvers.dem.neighbours import find_pairs


def _frame(q):
    """Unit vectors u, w completing the unit q to an orthonormal frame."""
    ref = np.array([0.0, 1.0, 0.0]) if abs(q[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(q, ref)
    u /= np.linalg.norm(u)
    return u, np.cross(q, u)


def layer_lattice(q, s, period_p, lo, hi, periodic, hl, a, margin, rng):
    """Centres (M, 3) of parallel fibers of direction q on a hexagonal column lattice of
    spacing s (m), columns shifted at random along q, ``period_p`` (m) between centres of
    a column, kept when inside ``[lo, hi]`` (bounding box plus ``margin`` in non-periodic
    directions, centre in the period in periodic ones). Seam conflicts are not removed here."""
    u, w = _frame(q)
    c0 = 0.5 * (lo + hi) + (rng.uniform(size=3) - 0.5) * s
    R = 0.5 * np.linalg.norm(hi - lo) + hl + 2.0 * s
    nj = int(R / (s * np.sqrt(0.75))) + 2
    ni = int(R / s) + nj // 2 + 2
    I, J = np.meshgrid(np.arange(-ni, ni + 1), np.arange(-nj, nj + 1), indexing="ij")
    cu, cw = s * (I + 0.5 * J).ravel(), s * np.sqrt(0.75) * J.ravel()
    near = cu**2 + cw**2 <= R * R
    cols = c0 + cu[near, None] * u + cw[near, None] * w
    shift = rng.uniform(0.0, period_p, len(cols))
    na = int(R / period_p) + 2
    k = np.arange(-na, na + 1)
    x = (cols[:, None, :] + (k[None, :, None] * period_p + shift[:, None, None]) * q).reshape(-1, 3)
    ext = hl * np.abs(q) + a + margin
    inside = np.ones(len(x), bool)
    for d in range(3):
        if periodic[d]:
            inside &= (x[:, d] >= lo[d]) & (x[:, d] < hi[d])
        else:
            inside &= (x[:, d] >= lo[d] + ext[d]) & (x[:, d] <= hi[d] - ext[d])
    return x[inside]


def _drop_seam_conflicts(x, q, hl, sep, lo, size, periodic):
    """Remove fibers (parallel, direction q) closer than sep to another across a periodic seam."""
    if not np.any(periodic) or len(x) < 2:
        return x
    p = np.broadcast_to(q, x.shape)
    i, j, _ = find_pairs(x, p, hl, sep, lo, size, periodic, 0.0)
    if len(i) == 0:
        return x
    gone = np.zeros(len(x), bool)
    for a, b in zip(i, j):  # the few pairs across the seam; generation only
        if not gone[a] and not gone[b]:
            gone[b] = True
    return x[~gone]


def _layer(q, count, lo, hi, periodic, hl, a, sep, margin, seed):
    """``count`` centres of fibers of direction q in the layer [lo, hi], on the widest
    lattice that holds them (bisection on the spacing); None if even the densest does not."""
    size = hi - lo
    s_min = 1.011 * sep
    best = None
    s_lo, s_hi = s_min, 4.0 * sep
    for it in range(14):
        s = s_min if it == 0 else 0.5 * (s_lo + s_hi)
        rng = np.random.default_rng(seed)
        x = layer_lattice(q, s, 2.0 * hl + 1.011 * sep, lo, hi, periodic, hl, a, margin, rng)
        x = _drop_seam_conflicts(x, q, hl, 1.01 * sep, lo, size, periodic)
        if len(x) >= count:
            best = (s, x, rng)
            s_lo = s
        elif it == 0:
            return None
        else:
            s_hi = s
    s, x, rng = best
    return s, x[rng.choice(len(x), count, replace=False)]


def layered_start(*, n, A, size, periodic, hl, a, sep, rng, n_layers=None, jitter=0.5, tries=30):
    """x, p (n, 3) of the layered start in the region ``[-size/2, size/2]`` (see module doc).

    n_layers : layers in y (default: a multiple of 4, layers about 0.6 l + 2 d thick; then half
        as many, then 4, until every layer holds its fibers).
    jitter : fraction of the lattice slack ``s - sep`` used for random tilts and offsets, -.
    tries : direction draws per layer count; the one with the smallest widest extent relative to
        its room is tried, then (layer counts of multiples of 4) sets of 4 directions
        ``R (+-sqrt(lam_1), +-sqrt(lam_2), +-sqrt(lam_3))`` (A = R diag(lam) R^T, an even number
        of minus signs), which give ``mean(q q) = A`` exactly, each set turned at random about
        degenerate eigenvectors (for A = diag(0.45, 0.1, 0.45): about y, so the in-plane angles vary).

    Raises RuntimeError when no layer count lets every layer hold its fibers."""

    size = np.asarray(size, float)
    lo0 = -0.5 * size
    periodic = np.asarray(periodic, bool)
    per_layer = periodic.copy()
    per_layer[1] = False
    margin = 0.5 * (1.011 * sep - 2.0 * a)
    first = n_layers if n_layers is not None else max(4, 4 * int(size[1] // (4 * (1.2 * hl + 4.0 * a))))
    counts_tried = [first] if n_layers is not None else sorted({first, max(4, first // 2), 4}, reverse=True)
    lam, R = np.linalg.eigh(A)
    signs = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    eigen_set = signs * np.sqrt(np.maximum(lam, 0.0))  # in the eigenframe: mean(q q) = diag(lam)
    why = ""
    for nl in counts_tried:
        if n < nl:
            continue
        room = np.where(periodic, np.inf, size)
        room[1] = size[1] / nl
        # directions: the draw with mean(q q) = A whose widest fiber extent relative to its room
        # (layer thickness in y, the edges between walls) is smallest; else (nl a multiple of 4)
        # the eigen-sign sets, each turned at random within degenerate eigenspaces
        draws = [sample_orientations(A, nl, rng, tol=1e-10) for _ in range(tries)]
        cands = [min(draws, key=lambda v: ((2 * hl * np.abs(v) + 2 * a) / room).max())]
        if nl % 4 == 0:
            cands.append(np.concatenate([_turn_degenerate(eigen_set, lam, rng) @ R.T for _ in range(nl // 4)]))
        for q in cands:
            got = _fill_layers(q[rng.permutation(nl)], n, size, lo0, per_layer, hl, a, sep, margin, jitter, rng)
            if isinstance(got, str):
                why = got
                continue
            return (*got, nl)
    raise RuntimeError(f"layered RVE start: {why}; make the region thicker in y or lower volume_fraction")


def _turn_degenerate(q, lam, rng, tol=1e-9):
    """q (m, 3) in the eigenframe, rotated at random within the planes of equal eigenvalues."""
    q = q.copy()
    if abs(lam[0] - lam[2]) < tol:  # isotropic: any rotation
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        return q @ Q.T
    for i, j in ((0, 1), (1, 2)):
        if abs(lam[i] - lam[j]) < tol:
            c, s = np.cos(th := rng.uniform(0, 2 * np.pi)), np.sin(th)
            qi, qj = q[:, i].copy(), q[:, j].copy()
            q[:, i], q[:, j] = c * qi - s * qj, s * qi + c * qj
    return q


def _fill_layers(q, n, size, lo0, per_layer, hl, a, sep, margin, jitter, rng):
    """The layers' fibers (x, p) for layer directions q (nl, 3), or a message naming the layer that is full."""
    nl = len(q)
    counts = np.full(nl, n // nl)
    counts[rng.choice(nl, n % nl, replace=False)] += 1
    t = size[1] / nl
    xs, ps = [], []
    for k in range(nl):
        lo = lo0.copy()
        lo[1] += k * t
        hi = lo.copy() + size
        hi[1] = lo[1] + t
        got = _layer(q[k], counts[k], lo, hi, per_layer, hl, a, sep, margin, int(rng.integers(2**31)))
        if got is None:
            return f"layer {k} of {nl} (direction {np.round(q[k], 3).tolist()}) cannot hold {counts[k]} fibers"
        s, xk = got
        slack = jitter * (s - 1.011 * sep)
        # ends tilt and centres move by at most slack / 4 each: a pair keeps its spacing >= sep
        c = slack / (4.0 * np.sqrt(3.0))
        pk = q[k] + rng.uniform(-1.0, 1.0, size=xk.shape) * (c / hl)
        pk /= np.linalg.norm(pk, axis=1, keepdims=True)
        xk = xk + rng.uniform(-1.0, 1.0, size=xk.shape) * c
        xs.append(xk)
        ps.append(pk)
    return np.concatenate(xs), np.concatenate(ps)
