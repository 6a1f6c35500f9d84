"""Random dense RVEs: sequential addition, then migration while the fibers grow (FIRE).

Schneider's sequential addition and migration (2017) with the separation as the
compression variable: the fibers are placed at random in the final region
(centres uniform such that both ends are inside the walls, directions with
``mean(p p) = A`` exactly) and then migrate down the objective of
:func:`~moldfiber.solvers.dem.sam.sam_objective`,
``sum_pairs (s - dist)_+^2 + wall penetration^2 + lam |A(p) - A_target|^2``,
over centres and directions, while the separation ``s`` grows from a few percent
of ``d`` to ``d + gap``: by a factor ``1 + g`` per iteration while the mean
squared overlap per fiber stays below ``(0.01 s)^2``, then until no overlap
exceeds ``tol``. Growing the separation instead of shrinking the box keeps the
walls and the fiber length fixed, so fibers near a wall are never pushed through
it. The descent is FIRE (Bitzek et al. 2006), a damped inertial descent whose
step adapts; centres and directions move in one numba loop over a Verlet pair
list (cut-off ``s_final + skin``), rebuilt when any fiber point has moved by half
the skin. The directions are free on the sphere; only their tensor is held, so
fibers align locally as the packing densifies (a random, locally nematic
structure). Uncorrelated random directions jam (about 16 % at l/d = 25 between
walls): a random planar mat of rods has a contact-limited density of a few d/l.
So the directions start locally aligned, from a smooth random field with
correlation length ``xi`` (:func:`~moldfiber.solvers.dem.correlated.correlated_orientations`;
the fiber's own direction distribution is unchanged, and ``mean(p p) = A`` holds
to round-off). Where the field turns fast, fibers cross at 70-90 degrees and the
growth jams (seen at 25 %: hundreds of such pairs, overlaps of 0.05-0.09 d, in
the middle of both fibers, where overlaps exert no torque). Jam recovery
(:func:`turn_jammed`): when the separation stops growing (or, at its final
value, the largest overlap stops falling), the worse fiber of each deeply
overlapping pair turns into the principal direction of its partners and the
separation backs off a few percent; the orientation penalty then restores A.

References
----------
Schneider, Comput. Mech. 59 (2017) 247, doi:10.1007/s00466-016-1350-7 (SAM).
Bitzek, Koskinen, Gaehler, Moseler, Gumbsch, Phys. Rev. Lett. 97 (2006) 170201,
doi:10.1103/PhysRevLett.97.170201 (FIRE).
"""

import logging

import time

import numpy as np

from moldfiber.jit import jit
from moldfiber.solvers.dem.chunks import chunk_pairs
from moldfiber.solvers.dem.geometry import closest_params_numpy
from moldfiber.solvers.dem.grow_energy import grow_objective
from moldfiber.solvers.dem.sam import wrap

log = logging.getLogger(__name__)

# FIRE constants (Bitzek et al. 2006, their recommended values)
_N_MIN, _F_INC, _F_DEC, _ALPHA0, _F_ALPHA = 5, 1.1, 0.5, 0.1, 0.99


@jit
def _fire(x, q, vx, vq, pi, pj, ps, hl, a, d, sep, sep_final, lo, size, periodic, A_target, lam, state,
          max_iter, cut, tol, grow_rms, x_ref, q_ref, gx, gq, align):
    """FIRE iterations on centres x and unit directions q (N, 3), in place, with growth of the
    separation ``sep``; ``state`` = [dt, alpha, n_pos, g, iterations since growth] (float64, in
    place). Variables are scaled to u = x/d, w = q hl/d (a unit change of w moves an end by d).

    Returns (status, iterations, sep, worst, E): status 0 = done (sep_final reached and no
    overlap beyond tol), 1 = the pair list must be rebuilt, 2 = max_iter reached."""
    n = x.shape[0]
    dt, alpha, npos, g, since = state[0], state[1], int(state[2]), state[3], state[4]
    dt_max = 0.3
    worst = 0.0
    E = 0.0
    for it in range(max_iter):
        E, worst = grow_objective(x, q, pi, pj, ps, hl, a, sep, lo, size, periodic, A_target, lam, gx, gq, align)
        if sep >= sep_final and worst <= tol:
            state[0], state[1], state[2], state[3], state[4] = dt, alpha, npos, g, since
            return 0, it, sep, worst, E
        if sep < sep_final and E <= n * (grow_rms * sep) ** 2:
            # grow while the mean squared overlap per fiber is small (the largest may lag)
            sep = min(sep * (1.0 + g), sep_final)
            since = 0.0
        since += 1.0
        # forces in the scaled variables (E in units of d^2): -dE/du = -gx/d, -dE/dw = -gq/(hl d)
        P = 0.0
        f2 = 0.0
        v2 = 0.0
        for i in range(n):
            for k in range(3):
                fx = -gx[i, k] / d
                fq = -gq[i, k] / (hl * d)
                P += fx * vx[i, k] + fq * vq[i, k]
                f2 += fx * fx + fq * fq
                v2 += vx[i, k] ** 2 + vq[i, k] ** 2
        if P > 0.0:
            mix = alpha * np.sqrt(v2 / max(f2, 1e-300))
            for i in range(n):
                for k in range(3):
                    vx[i, k] = (1.0 - alpha) * vx[i, k] - mix * gx[i, k] / d
                    vq[i, k] = (1.0 - alpha) * vq[i, k] - mix * gq[i, k] / (hl * d)
            if npos > _N_MIN:
                dt = min(dt * _F_INC, dt_max)
                alpha *= _F_ALPHA
            npos += 1
        else:
            vx[:] = 0.0
            vq[:] = 0.0
            dt = max(dt * _F_DEC, 0.02 * dt_max)
            alpha = _ALPHA0
            npos = 0
        # semi-implicit Euler, steps capped at 0.1 d per component
        moved = 0.0
        for i in range(n):
            for k in range(3):
                vx[i, k] -= dt * gx[i, k] / d
                vq[i, k] -= dt * gq[i, k] / (hl * d)
            for k in range(3):
                x[i, k] += d * min(max(dt * vx[i, k], -0.1), 0.1)
                q[i, k] += (d / hl) * min(max(dt * vq[i, k], -0.1), 0.1)
            # back onto the sphere; drop the radial velocity
            qn = np.sqrt(q[i, 0] ** 2 + q[i, 1] ** 2 + q[i, 2] ** 2)
            vr = 0.0
            for k in range(3):
                q[i, k] /= qn
                vr += vq[i, k] * q[i, k]
            mx = 0.0
            mq = 0.0
            for k in range(3):
                vq[i, k] -= vr * q[i, k]
                mx += (x[i, k] - x_ref[i, k]) ** 2
                mq += (q[i, k] - q_ref[i, k]) ** 2
            moved = max(moved, np.sqrt(mx) + hl * np.sqrt(mq))
        if 2.0 * moved > cut - sep:
            state[0], state[1], state[2], state[3], state[4] = dt, alpha, npos, g, since
            return 1, it + 1, sep, worst, E
    state[0], state[1], state[2], state[3], state[4] = dt, alpha, npos, g, since
    return 2, max_iter, sep, worst, E


def grow_packing(x, p, *, lo, size, periodic, hl, a, sep_final, A_target, lam, tol, grow_rms=0.02, sep_start=0.03,
                 skin=None, max_iter=200_000, g=2e-3, stall=4000, stats=None, align=0.0, window=2000, progress=2e-3,
                 backoff=0.03, max_recoveries=0, check=500, turn_share=0.0):
    """Migrate centres x and directions p (N, 3) (region ``[lo, lo + size]``) while the pair
    separation grows from ``sep_start * sep_final`` to ``sep_final``; see the module doc.

    tol : largest overlap (and wall penetration) accepted at the end, m.
    grow_rms : the separation grows (by ``1 + g`` per iteration) while the mean squared overlap
        per fiber is below ``(grow_rms sep)^2``, -.
    skin : Verlet skin, m (default d); stall : iterations without growth (or, at the final
        separation, without clearing) after which the packing counts as jammed.
    align : the alignment weight of overlapping pairs in
        :func:`~moldfiber.solvers.dem.grow_energy.grow_objective`, -.
    window, progress : jammed also when the separation grew by less than the factor
        ``1 + progress`` (at the final separation: the largest overlap fell by less than the
        share ``progress * 50``) over the last ``window`` iterations.
    backoff, max_recoveries : on a jam, up to ``max_recoveries`` times, the fiber of each
        overlapping pair with the larger total overlap is turned to the principal direction
        of its overlapping partners (:func:`turn_jammed`) and the separation backs off by the
        share ``backoff``; then the growth resumes. turn_share : only pairs overlapping by more
        than this share of the largest overlap turn, -. check : iterations between jam checks.

    Returns (x, p, worst, sep): ``worst`` the largest remaining overlap or wall penetration
    relative to the separation reached, ``sep`` the separation reached (< sep_final when
    ``max_iter`` ran out: the packing jammed); ``stats`` gets iterations, pair searches,
    recoveries and the fibers turned."""
    x = np.ascontiguousarray(x, float).copy()
    q = np.ascontiguousarray(p, float).copy()
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    d = 2.0 * a
    skin = d if skin is None else float(skin)
    vx, vq = np.zeros_like(x), np.zeros_like(q)
    gx, gq = np.zeros_like(x), np.zeros_like(q)
    per = np.asarray(periodic, bool)
    state = np.array([0.05, _ALPHA0, 0.0, g, 0.0])
    sep = sep_start * sep_final
    total = 0
    stats = {} if stats is None else stats
    for k in ("iterations", "pair_searches", "recoveries", "turned"):
        stats.setdefault(k, 0)
    worst = np.inf
    history = []  # (iterations, separation, largest overlap) after each chunk
    rebuild = True
    deadline = stats.get("deadline", np.inf)  # the caller's time budget (time.monotonic), if any
    while total < max_iter:
        if time.monotonic() > deadline:
            break
        if rebuild:
            x = wrap(x, lo, size, per)
            cut = min(sep, sep_final) + skin
            i, j, s = chunk_pairs(x, q, hl, cut, lo, size, per)
            x_ref, q_ref = x.copy(), q.copy()
            stats["pair_searches"] += 1
        status, its, sep, worst, E = _fire(x, q, vx, vq, i, j, s, hl, a, d, sep, sep_final, lo, size,
                                           per.astype(np.int64), A_target, lam, state, min(max_iter - total, check),
                                           cut, tol, grow_rms, x_ref, q_ref, gx, gq, float(align))
        rebuild = status == 1
        total += its
        stats["iterations"] += its
        if status == 0:
            break
        history.append((total, sep, worst))
        old = [h for h in history if h[0] <= total - window]
        jammed = state[4] > stall
        if old:
            t0, s0, w0 = old[-1]
            if sep < sep_final:
                jammed |= sep < s0 * (1.0 + progress)
            else:
                jammed |= s0 >= sep_final and worst > (1.0 - 50.0 * progress) * w0
        if total // check % 10 == 0 or jammed:
            log.info("grow: separation %.4f d, %d iterations, %d pairs, largest overlap %.3g d, E %.3g d^2%s",
                     sep / d, total, len(i), worst / d, E / d**2, ", jammed" if jammed else "")
        if jammed:
            if stats["recoveries"] >= max_recoveries:
                break
            x = wrap(x, lo, size, per)
            stats["turned"] += turn_jammed(x, q, hl, sep, lo, size, per, tol, turn_share)
            stats["recoveries"] += 1
            sep *= 1.0 - backoff
            vx[:] = 0.0
            vq[:] = 0.0
            state[:] = [0.05, _ALPHA0, 0.0, g, 0.0]
            history = []
            rebuild = True
    return wrap(x, lo, size, per), q, worst, sep


def turn_jammed(x, q, hl, sep, lo, size, periodic, tol, share=0.0):
    """Turn, in place, the fiber of each pair overlapping by more than ``tol`` and the share
    ``share`` of the largest overlap (axis distance below ``sep - tol``) with the larger total
    overlap to the principal direction of its overlapping partners (eigenvector of
    ``sum_partners ov p p``, the sign of its own direction kept): a fiber crossing a bundle
    turns into it. Centres stay; the orientation penalty of the migration restores A.
    Returns the number of fibers turned."""
    i, j, s = chunk_pairs(x, q, hl, sep - tol, lo, size, periodic)
    if len(i) == 0:
        return 0
    cj = x[j] + s
    u, v = closest_params_numpy(x[i], q[i], cj, q[j], hl)
    ov = sep - np.linalg.norm(x[i] + u[:, None] * q[i] - cj - v[:, None] * q[j], axis=1)
    keep = ov > max(tol, share * ov.max())
    i, j, ov = i[keep], j[keep], ov[keep]
    if len(i) == 0:
        return 0
    load = np.bincount(i, ov, len(x)) + np.bincount(j, ov, len(x))
    first = load[i] >= load[j]
    turn, other = np.where(first, i, j), np.where(first, j, i)
    Q = np.zeros((len(x), 3, 3))
    np.add.at(Q, turn, ov[:, None, None] * q[other][:, :, None] * q[other][:, None, :])
    ids = np.unique(turn)
    director = np.linalg.eigh(Q[ids])[1][:, :, -1]
    director *= np.where(np.einsum("ij,ij->i", director, q[ids]) < 0.0, -1.0, 1.0)[:, None]
    q[ids] = director
    return len(ids)
