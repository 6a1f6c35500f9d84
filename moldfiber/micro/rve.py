"""RVE generation at a prescribed fiber volume fraction and orientation tensor.

Orientations: an angular central Gaussian ``p = M z/|M z|`` (z standard normal)
whose matrix M is corrected by a fixed-point iteration until the sample's
``mean(p p)`` equals the target to round-off (not only in expectation).
Positions (and directions): sequential addition and migration after Schneider
(2017) with a compression, see :func:`generate_rve`: random placement in an
enlarged region at a dilute fraction, then stages that shrink the region by a
few percent and let centres and directions migrate down the objective
``sum (d + gap - dist)_+^2 + wall penetration^2 + lam |A - A_target|^2`` (numba
kernel, limited-memory BFGS, cell-list pair search between blocks). Seen here at
l/d = 25 and A = diag(0.45, 0.1, 0.45): 20 % and beyond in periodic boxes,
about 17 % with walls in y and z 300-500 um apart; it jams above that
(many small overlaps that no longer relax), see the RuntimeError.

References
----------
Schneider, Math. Mech. Solids 22 (2017) 1319, doi:10.1177/1081286516630045
(sequential addition and migration); Tyler, Ann. Stat. 15 (1987) 234 (ACG).
"""

import logging
from dataclasses import dataclass, field

import numpy as np

from .._numba import jit
from .geometry import closest_params
from .neighbours import find_pairs

log = logging.getLogger(__name__)


def _sqrtm_sym(A, inverse=False):
    lam, R = np.linalg.eigh(0.5 * (A + A.T))
    lam = np.maximum(lam, 1e-14)
    return (R * (lam ** (-0.5 if inverse else 0.5))) @ R.T


def sample_orientations(A, n, rng, *, tol=1e-12, max_iter=200):
    """n unit vectors (n, 3) whose ``mean(p p)`` equals the orientation tensor A (3, 3).

    A must be symmetric with unit trace and eigenvalues >= 0; eigenvalues 0
    give vectors with no component along that direction."""
    A = np.asarray(A, float)
    if A.shape != (3, 3) or not np.allclose(A, A.T, atol=1e-10) or abs(np.trace(A) - 1) > 1e-8:
        raise ValueError(f"target orientation tensor A must be symmetric 3x3 with trace 1, got {A.tolist()}")
    if np.linalg.eigvalsh(A).min() < -1e-12:
        raise ValueError(f"target orientation tensor A must be positive semi-definite, got {A.tolist()}")
    if n < 3:
        raise ValueError(f"need at least 3 fibers to match an orientation tensor, got n = {n}")
    z = rng.normal(size=(n, 3))
    M = _sqrtm_sym(A)
    At = _sqrtm_sym(A)
    for _ in range(max_iter):
        q = z @ M.T
        p = q / np.linalg.norm(q, axis=1, keepdims=True)
        B = p.T @ p / n
        if np.abs(B - A).max() < tol:
            break
        M = At @ _sqrtm_sym(B, inverse=True) @ M
    else:
        log.warning("orientation sampling stopped at |A - target| = %.2e", np.abs(B - A).max())
    return p


@jit
def _pair_gap(x, p, ps, q, i, j, hl, cj, dv):
    """Distance between the axes of fibers i and j (j shifted by its image ``ps[q]``); ``dv`` the vector."""
    for k in range(3):
        cj[k] = x[j, k] + ps[q, k]
    s, t = closest_params(x[i], p[i], cj, p[j], hl)
    for k in range(3):
        dv[k] = x[i, k] + s * p[i, k] - cj[k] - t * p[j, k]
    return np.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)


@jit
def _sam_objective(x, q, pi, pj, ps, hl, a, sep, lo, size, periodic, A_target, lam, gx, gq):
    """SAM migration objective of centres x (N, 3) and direction vectors q (N, 3) (p = q/|q|):

    ``E = sum_pairs (sep - dist)_+^2 + sum_ends (wall penetration)_+^2 + lam ||A(p) - A_target||_F^2``

    with the wall term in non-periodic directions (both ends plus the radius inside the
    region). Fills the gradients gx, gq and returns (E, largest overlap or wall penetration).
    The gradient of the segment distance is the unit normal n at the closest points
    ``x_i + s p_i``, ``x_j + t p_j`` (s, t are optimal, so their variation does not enter):
    d dist = n . (dx_i + s dp_i - dx_j - t dp_j)."""
    n = x.shape[0]
    p = np.empty_like(q)
    qn = np.empty(n)
    for i in range(n):
        qn[i] = np.sqrt(q[i, 0] ** 2 + q[i, 1] ** 2 + q[i, 2] ** 2)
        for k in range(3):
            p[i, k] = q[i, k] / qn[i]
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
        for k in range(3):
            dv[k] = x[i, k] + s * p[i, k] - cj[k] - t * p[j, k]
        dist = np.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
        ov = sep - dist
        if ov <= 0.0:
            continue
        E += ov * ov
        worst = max(worst, ov)
        if dist < 1e-9 * sep:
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


@dataclass
class RVE:
    """A generated fiber packing: centres x (N, 3) m, directions p (N, 3), box corner
    ``lo`` and edges ``size`` of the fiber region (m), periodic flags and the
    achieved volume fraction (-)."""

    x: np.ndarray
    p: np.ndarray
    lo: np.ndarray
    size: np.ndarray
    periodic: np.ndarray
    volume_fraction: float
    stats: dict = field(default_factory=dict)


def _wrap(x, lo, size, periodic):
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


def _migrate(x, p, lo, size, periodic, hl, a, sep, skin, A_target, lam, a_tol, ov_tol, max_blocks, stats):
    """SAM migration: minimise :func:`_sam_objective` over centres and directions by L-BFGS,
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
        x = _wrap(x, lo, size, periodic)
        i, j, s = find_pairs(x, p, hl, sep + skin, lo, size, periodic, 0.0)
        stats["pair_searches"] += 1
        _, worst = _sam_objective(x, p, i, j, s, hl, a, sep, lo, size, periodic, A_target, lam, gx, gq)
        dA = np.abs(p.T @ p / n - A_target).max()
        if (worst <= ov_tol and dA < a_tol) or _ == max_blocks:
            break

        # work in units of the separation; directions scaled so that a unit change moves an end by ~sep
        def fun(v):
            v = v.reshape(2, -1, 3)
            E, _ = _sam_objective(v[0] * sep, v[1] * (sep / hl), i, j, s, hl, a, target, lo_in, size_in,
                                  periodic, A_target, lam, gx, gq)
            return E / sep**2, np.concatenate([gx.ravel() / sep, gq.ravel() / (hl * sep)])

        v, _, its = _lbfgs(fun, np.concatenate([x.ravel() / sep, p.ravel() * (hl / sep)]), 200,
                           max_step=0.25, max_total=0.45 * skin / sep)
        stats["iterations"] += its
        v = v.reshape(2, -1, 3)
        x, p = v[0] * sep, v[1] * (sep / hl)
    return x, p, worst, dA


def generate_rve(*, fiber, size, volume_fraction, A, periodic=(True, True, True), seed=0,
                 min_gap=None, start_fraction=0.05, compression=0.97, a_tol=2e-3, max_blocks=30):
    """Overlap-free fibers at a volume fraction and orientation tensor, reproducible from ``seed``.

    Sequential addition and migration in the spirit of Schneider (2017): the fibers are
    placed at random (directions drawn with ``mean(p p) = A`` exactly) in a region enlarged
    so that they fill only ``start_fraction``; centres and directions then migrate to
    minimise :func:`_sam_objective` (squared overlaps of pairs and with the walls plus a
    penalty on ``A - A_target``). The region is then compressed towards its final size by
    the factor ``compression`` per edge and stage (centres scaled with it), each stage
    followed by a migration that removes the small overlaps the compression makes.
    With fixed directions the packings jam near 10 % at l/d = 25 (frustrated crossings);
    letting the directions migrate under the orientation penalty removes that limit.

    Parameters
    ----------
    fiber : FiberSpec; size : (3,) edges of the fiber region, m, centred at the
        origin in x and y and starting at z = 0 when not periodic in z (the
        layout of :class:`~moldfiber.micro.flows.PlanarElongation`), at 0 otherwise.
    volume_fraction : fiber volume over region volume, - (0 < vf < 0.5).
    A : (3, 3) target orientation tensor; the result matches it to ``a_tol`` (max norm).
    periodic : which directions are periodic (non-periodic ones keep fiber ends inside).
    min_gap : surface gap aimed at between fibers, m (default 0.02 d); every gap is at least
        half of it, and no fiber end is nearer a wall than ``a - min_gap/2`` from its axis.
    start_fraction, compression : the dilute start and the per-stage edge factor, -.
    max_blocks : cap on the migration blocks (200 L-BFGS iterations each) per stage.

    Returns
    -------
    RVE (``stats``: L-BFGS iterations, pair searches, stages, final |A - A_target|).

    Raises
    ------
    RuntimeError if overlaps remain after ``max_blocks`` blocks (the message names the overlap).
    """
    size = np.asarray(size, float)
    if size.shape != (3,) or np.any(~np.isfinite(size)) or np.any(size <= 0):
        raise ValueError(f"size must be three positive lengths in m, got {size!r}")
    if not 0.0 < volume_fraction < 0.5:
        raise ValueError(f"volume_fraction must lie in (0, 0.5), got {volume_fraction!r}")
    if not 0.0 < compression < 1.0:
        raise ValueError(f"compression must lie in (0, 1), got {compression!r}")
    periodic = np.asarray(periodic, bool)
    A = np.asarray(A, float)
    rng = np.random.default_rng(seed)
    n = int(round(volume_fraction * np.prod(size) / fiber.volume))
    if n < 3:
        raise ValueError(f"volume_fraction {volume_fraction} in a box of {size} m holds only {n} fibers")
    hl, a, d = 0.5 * fiber.length, 0.5 * fiber.diameter, fiber.diameter
    for k in range(3):
        if not periodic[k] and size[k] < fiber.length + d:
            log.info("fiber region thinner than a fiber in direction %d: fibers tilt to fit", k)
    gap = 0.02 * d if min_gap is None else float(min_gap)
    if gap < 0:
        raise ValueError(f"min_gap must be >= 0 (m), got {min_gap!r}")
    sep = d + gap
    p = sample_orientations(A, n, rng)
    # compression stages: edges scale from s0 to 1 geometrically; the region is centred at 0
    s0 = max((volume_fraction / start_fraction) ** (1.0 / 3.0), 1.0)
    nst = int(np.ceil(np.log(s0) / -np.log(compression))) if s0 > 1.0 else 0
    scales = s0 ** (1.0 - np.arange(nst + 1) / max(nst, 1))
    cur = size * scales[0]
    # random centres; in non-periodic directions such that both ends are inside (the
    # migration moves fibers by a fraction of d per block, not by half a fiber length)
    ext = np.where(periodic, 0.5 * cur, np.minimum(hl * np.abs(p) + a, 0.5 * cur))
    x = (rng.uniform(size=(n, 3)) - 0.5) * (cur - 2.0 * ext + np.where(periodic, cur, 0.0))
    lam = 10.0 * n * sep**2  # orientation penalty: |dA| = 0.01 costs about as much as 0.03 sep of overlap per fiber
    stats = dict(iterations=0, pair_searches=0, stages=len(scales))
    worst = dA = np.inf
    # stages; a stage that does not clear its overlaps is retried from the last clear packing
    # with half the compression step (down to 1/16 of it) before giving up
    x, p, worst, dA = _migrate(x, p, -0.5 * cur, cur, periodic, hl, a, sep, d, A, lam,
                               a_tol if nst == 0 else np.inf, 0.5 * gap, max_blocks, stats)
    sc, step, k = scales[0], -np.log(compression), 0
    sc_new = sc
    while worst <= 0.5 * gap and sc > 1.0 + 1e-12:
        sc_new = max(sc * np.exp(-step), 1.0)
        xn = x * (sc_new / sc)
        cur = size * sc_new
        last = sc_new <= 1.0 + 1e-12
        xn, pn, worst, dA = _migrate(xn, p.copy(), -0.5 * cur, cur, periodic, hl, a, sep, d, A, lam,
                                     a_tol if last else np.inf, 0.5 * gap, max_blocks, stats)
        if worst <= 0.5 * gap:
            x, p, sc = xn, pn, sc_new
            step = min(1.5 * step, -np.log(compression))
            k += 1
            log.info("RVE stage %d: volume fraction %.3f, %d L-BFGS iterations so far", k,
                     volume_fraction / sc**3, stats["iterations"])
        elif step > -np.log(compression) / 16.0:
            step *= 0.5
            stats["retries"] = stats.get("retries", 0) + 1
            worst = 0.0  # keep going from the last clear packing
            log.info("RVE: stage to %.3f jammed, retrying with step %.4f", volume_fraction / sc_new**3, step)
    if worst > 0.5 * gap:
        raise RuntimeError(f"RVE generation: overlaps of up to {worst / d:.3g} d remain at volume fraction "
                           f"{volume_fraction / sc_new**3:.3g} (reached {volume_fraction / sc**3:.3g}) after "
                           f"{max_blocks} migration blocks and {stats.get('retries', 0)} smaller steps; "
                           "lower volume_fraction or raise max_blocks")
    stats["stages"] = k + 1
    if dA >= a_tol:
        raise RuntimeError(f"RVE generation: |A - target| = {dA:.3g} >= a_tol = {a_tol} after the last stage; "
                           "raise max_blocks or a_tol")
    # the layout of the flows: periodic directions start at 0, walls centred in x, y, z from 0
    lo = np.array([-0.5 * size[0], -0.5 * size[1], 0.0])
    for k in range(3):
        if periodic[k] and (k == 2 or periodic[1]):
            lo[k] = 0.0
    x = _wrap(x - (-0.5 * size) + lo, lo, size, periodic)
    stats["orientation_error"] = float(dA)
    vf = n * fiber.volume / np.prod(size)
    return RVE(x=x, p=p, lo=lo, size=size, periodic=periodic, volume_fraction=vf, stats=stats)
