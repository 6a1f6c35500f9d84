"""Interaction law of seed eq. 36 on pair and wall-contact lists (numba kernels).

Each contact k acts between fiber ``ci[k]`` and either fiber ``cj[k]`` or a
wall (``cj[k] = -1``). It is described at the start of a step by the arms
``ri, rj`` (closest point minus centre, m), the unit normal ``n`` pointing from
j (or the wall) to i, the surface gap ``h`` (m), the background relative
velocity ``v0`` of the contact points (m/s, the velocities the fibers would
have without interactions), and the law's coefficients: normal resistance
``cn`` (N s/m, lubrication plus the implicit spring ``k_n dt``), tangential
stick resistance ``ct`` (N s/m), explicit normal spring force ``fs`` (N) and
friction weight ``wf`` (-). See :class:`~moldfiber.solvers.dem.params.InteractionParams`.
"""

import numpy as np

from moldfiber.jit import jit, pjit, prange
from moldfiber.solvers.dem.geometry import closest_params, min_image


@jit
def regime(h, sin_t, K, dlub, dsur, kn, dt, cstick, mu_f):
    """(cn, ct, fs, wf) of the three-regime law at gap h (m) for one contact."""
    if h >= dlub:
        return 0.0, 0.0, 0.0, 0.0
    heff = max(h, dsur)
    cn = K / sin_t * (1.0 / heff - 1.0 / dlub)
    fs = 0.0
    wf = 0.0
    if h < dsur:
        fs = kn * (dsur - h)
        cn += kn * dt
        wf = min(1.0, (dsur - h) / (2.0 * dsur))
    ct = wf * cstick if mu_f > 0.0 else 0.0
    return cn, ct, fs, wf


def regime_numpy(h, sin_t, K, dlub, dsur, kn, dt, cstick, mu_f):
    """Numpy twin of :func:`regime` on arrays of gaps; returns (cn, ct, fs, wf)."""
    h = np.asarray(h, float)
    on = h < dlub
    cn = np.where(on, K / np.asarray(sin_t) * (1.0 / np.maximum(h, dsur) - 1.0 / dlub), 0.0)
    touch = h < dsur
    fs = np.where(touch, kn * (dsur - h), 0.0)
    cn = cn + np.where(touch, kn * dt, 0.0)
    wf = np.where(touch, np.minimum(1.0, (dsur - h) / (2.0 * dsur)), 0.0)
    ct = wf * cstick if mu_f > 0.0 else np.zeros_like(h)
    return cn, ct, fs, wf


@jit
def _contact_params(xi, pi, cj, pj, hl, mode):
    """(s, t, on) of one contact entry of pair (i, j's image at cj): mode 0 (and 3) the
    closest points; 1 and 2 the lower and upper end of the overlap of j's projection on
    i's axis (without an overlap along the axis mode 1 is the closest point, mode 2 off)."""
    s, t = closest_params(xi, pi, cj, pj, hl)
    on = True
    if mode == 1 or mode == 2:
        c = pi[0] * (cj[0] - xi[0]) + pi[1] * (cj[1] - xi[1]) + pi[2] * (cj[2] - xi[2])
        s_lo = max(-hl, c - hl)
        s_hi = min(hl, c + hl)
        if s_lo < s_hi:
            s = s_lo if mode == 1 else s_hi
            t = 0.0
            for k in range(3):
                t += pj[k] * (xi[k] + s * pi[k] - cj[k])
            t = min(max(t, -hl), hl)
        elif mode == 2:
            on = False
    return s, t, on


@jit
def _axis_distance(xi, pi, cj, pj, s, t, dv):
    """|xi + s pi - cj - t pj|; dv (3,) receives the vector."""
    dist2 = 0.0
    for k in range(3):
        dv[k] = xi[k] + s * pi[k] - cj[k] - t * pj[k]
        dist2 += dv[k] * dv[k]
    return np.sqrt(dist2)


@jit
def _arms_and_background(q, i, j, s, t, p, U0, Om0, Lg, ps, ri, rj, v0):
    """Entry q's arms ``ri = s p_i``, ``rj = t p_j`` and the background relative velocity of the two
    points: u_inf at the centres (+ the image's L shift) and the Jeffery rotation."""
    for k in range(3):
        ri[q, k] = s * p[i, k]
        rj[q, k] = t * p[j, k]
    for k in range(3):
        ui = U0[i, k] + (Om0[i, (k + 1) % 3] * ri[q, (k + 2) % 3] - Om0[i, (k + 2) % 3] * ri[q, (k + 1) % 3])
        uj = U0[j, k] + (Om0[j, (k + 1) % 3] * rj[q, (k + 2) % 3] - Om0[j, (k + 2) % 3] * rj[q, (k + 1) % 3])
        for l in range(3):
            uj += Lg[k, l] * ps[q, l]
        v0[q, k] = ui - uj


@pjit
def pair_contacts(x, p, U0, Om0, Lg, pi, pj, ps, mode, size, periodic, le_offset, hl, a, min_sin, K, dlub, dsur,
                  kn, dt, cstick, mu_f, ri, rj, nn, h, v0, cn, ct, fs, wf, wt):
    """Fill the per-pair arrays (see module doc) for listed pairs (pi, pj).

    ``mode[q]`` picks the contact point of entry q: 0 the closest points of the two
    segments; 1 and 2 the lower and upper end of the overlap of j's projection on i's
    axis; 3 the closest points again, weighted. Nearly parallel pairs are listed three
    times, with modes 1, 2 and 3: one contact at their closest point lets them pivot
    about it and pass through each other at the other end, the two end contacts alone let
    a pair that crosses at a small angle pass through each other in the middle (their
    normals lie nearly in the plane of the axes). The weight ``wt`` of the mode-3 contact
    is ``clip((min(h_1, h_2) - h_0) / delta_sur, 0, 1)`` (h_0 the closest gap, h_1, h_2
    the end gaps, all >= h_0): 0 when the closest point is at an end of the overlap or
    the pair is parallel (the end contacts carry it), 1 once the middle is closer than
    the ends by the roughness, continuous in between; it scales cn, ct and fs. Every
    other entry has weight 1; a mode-3 entry of weight 0 keeps its true gap h (the caller
    drops it from the contacts). Pairs whose closest gap is at or beyond ``dlub`` get that
    gap, the normal, arms and background velocity of their closest points in every mode and
    zero coefficients (the step control keeps them from closing through the gap in one step).
    Without an overlap along the axis, mode 1 is the closest point and modes 2 and 3 are
    switched off (``h = inf``).

    The image shift ``ps`` of each pair is recomputed here (in place) from the
    current positions and Lees-Edwards offset: fibers are wrapped into the box
    every step, so shifts stored when the list was built go stale."""
    m = pi.shape[0]
    # chunks of entries share their work arrays (an allocation per entry cost more than the work)
    chunk = 1024
    for c in prange((m + chunk - 1) // chunk):
        cj = np.empty(3)
        dv = np.empty(3)
        dw = np.empty(3)
        sh = np.empty(3)
        for q in range(c * chunk, min(m, (c + 1) * chunk)):
            i = pi[q]
            j = pj[q]
            for k in range(3):
                dv[k] = x[j, k] - x[i, k]
            min_image(dv, size, periodic, le_offset, sh)
            for k in range(3):
                ps[q, k] = sh[k]
                cj[k] = x[j, k] + ps[q, k]
            # pairs beyond the lubrication cut-off at their closest points are off in every mode
            # (most listed pairs: the list holds the skin): skip the rest
            s, t = closest_params(x[i], p[i], cj, p[j], hl)
            dist = _axis_distance(x[i], p[i], cj, p[j], s, t, dv)
            if dist - 2.0 * a >= dlub:
                h[q] = dist - 2.0 * a
                wt[q] = 1.0
                cn[q] = 0.0
                ct[q] = 0.0
                fs[q] = 0.0
                wf[q] = 0.0
                # the closest points' geometry and background velocity still, for the step control
                for k in range(3):
                    nn[q, k] = dv[k] / max(dist, 1e-300)
                _arms_and_background(q, i, j, s, t, p, U0, Om0, Lg, ps, ri, rj, v0)
                continue
            on = True
            if mode[q] == 1 or mode[q] == 2:
                s, t, on = _contact_params(x[i], p[i], cj, p[j], hl, mode[q])
                dist = _axis_distance(x[i], p[i], cj, p[j], s, t, dv)
            w = 1.0
            if mode[q] == 3:
                s1, t1, on1 = _contact_params(x[i], p[i], cj, p[j], hl, 1)
                s2, t2, on2 = _contact_params(x[i], p[i], cj, p[j], hl, 2)
                if on2:
                    h_end = min(_axis_distance(x[i], p[i], cj, p[j], s1, t1, dw),
                                _axis_distance(x[i], p[i], cj, p[j], s2, t2, dw))
                    w = min(max((h_end - dist) / dsur, 0.0), 1.0)
                else:
                    w = 0.0
                on = on2
            wt[q] = w
            if dist > 1e-300:
                for k in range(3):
                    nn[q, k] = dv[k] / dist
            else:
                # axes intersect: any normal to both directions
                c0 = p[i, 1] * p[j, 2] - p[i, 2] * p[j, 1]
                c1 = p[i, 2] * p[j, 0] - p[i, 0] * p[j, 2]
                c2 = p[i, 0] * p[j, 1] - p[i, 1] * p[j, 0]
                cc = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2) + 1e-300
                nn[q, 0] = c0 / cc
                nn[q, 1] = c1 / cc
                nn[q, 2] = c2 / cc
            h[q] = dist - 2.0 * a if on else np.inf
            c0 = p[i, 1] * p[j, 2] - p[i, 2] * p[j, 1]
            c1 = p[i, 2] * p[j, 0] - p[i, 0] * p[j, 2]
            c2 = p[i, 0] * p[j, 1] - p[i, 1] * p[j, 0]
            sin_t = max(np.sqrt(c0 * c0 + c1 * c1 + c2 * c2), min_sin)
            _arms_and_background(q, i, j, s, t, p, U0, Om0, Lg, ps, ri, rj, v0)
            c_n, c_t, f_s, w_f = regime(h[q], sin_t, K, dlub, dsur, kn, dt, cstick, mu_f)
            cn[q] = w * c_n
            ct[q] = w * c_t
            fs[q] = w * f_s
            wf[q] = w_f


def wall_contacts(x, p, U0, Om0, walls, hl, a, K, dlub, dsur, kn, dt, cstick, mu_w):
    """Contacts of fiber ends with plane walls (numpy, O(N) per wall).

    ``walls`` is a list of (normal (3,), point (3,), velocity (3,)): the normal
    points into the fluid. A fiber end is treated as a hemisphere of radius a
    (sphere-plane lubrication ``6 pi mu a^2 / h``). Returns the contact arrays
    (ci, ri, nn, h, v0, cn, ct, fs, wf)."""
    out = [[] for _ in range(9)]
    for nrm, pt, vel in walls:
        nrm = np.asarray(nrm, float)
        for sgn in (-1.0, 1.0):
            r = sgn * hl * p
            gap = (x + r - pt) @ nrm - a
            idx = np.nonzero(gap < dlub)[0]
            if idx.size == 0:
                continue
            rr = r[idx]
            v = U0[idx] + np.cross(Om0[idx], rr) - vel
            co = np.stack(regime_numpy(gap[idx], 1.0, K, dlub, dsur, kn, dt, cstick, mu_w), axis=1)
            for lst, val in zip(out, (idx, rr, np.broadcast_to(nrm, rr.shape), gap[idx], v,
                                      co[:, 0], co[:, 1], co[:, 2], co[:, 3])):
                lst.append(val)
    if not out[0]:
        return (np.empty(0, np.int64), *(np.empty((0, 3)) for _ in range(2)), np.empty(0),
                np.empty((0, 3)), *(np.empty(0) for _ in range(4)))
    res = [np.concatenate(v) for v in out]
    return tuple(np.ascontiguousarray(r) for r in res)


def film_linearization(film, h, kl, kn_w, vn, dt, dlub, dsur, cn, fs, passive=False):
    """Normal resistance and force of the films at the end-of-step gap, linearised at ``vn``.

    A film (``film``: lubrication regime at the start of the step, gap ``h >= dsur``, prefactor
    ``kl = K / sin(theta)`` times its weight) that approaches at ``vn < 0`` (m/s) carries the
    normal force ``-c(h_1) v`` of the gap at the end of the step, ``h_1 = h + v dt``, with
    ``c(h) = kl (1/max(h, dsur) - 1/dlub)`` (backward Euler in the gap: a loaded film closes
    to ``h / (1 + dt / tau)`` instead of overshooting, ``tau = kl / F``). Newton's tangent at
    ``vn``: while ``h_1 >= dsur``, ``c_t = kl (h / h_1^2 - 1/dlub)`` and the explicit force
    ``-kl dt vn^2 / h_1^2``; once ``h_1 < dsur`` the resistance is frozen at ``c(dsur)`` and
    the spring ``k_n (dsur - h_1)`` of the contact regime acts (``kn_w``: k_n times the weight).
    The tangent's explicit part pulls the fibers together where the solve's approach falls short
    of ``vn`` (Newton not converged), so the last solve of a step that has no converged
    linearisation takes ``passive``: the resistance ``c(h_1)`` alone (``c(dsur) + k_n dt`` where the
    film would touch), which only resists motion. Every other entry keeps ``cn``, ``fs``.
    Returns (cn, fs) as new arrays."""
    app = film & (vn < 0.0)
    cn = cn.copy()
    fs = fs.copy()
    if not app.any():
        return cn, fs
    hq, kq, vq = h[app], kl[app], vn[app]
    h1 = hq + vq * dt
    touch = h1 < dsur
    h1 = np.maximum(h1, dsur)
    if passive:
        cn[app] = np.where(touch, kq * (1.0 / dsur - 1.0 / dlub) + kn_w[app] * dt, kq * (1.0 / h1 - 1.0 / dlub))
        return cn, fs
    cn[app] = np.where(touch, kq * (1.0 / dsur - 1.0 / dlub) + kn_w[app] * dt, kq * (hq / (h1 * h1) - 1.0 / dlub))
    fs[app] = np.where(touch, kn_w[app] * (dsur - hq), -kq * dt * vq * vq / (h1 * h1))
    return cn, fs
