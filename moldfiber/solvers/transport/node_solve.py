"""The local solve of one node-layer of the coupled transport: ``A - h f(A) = B`` in Voigt form.

Node ``i`` of :mod:`.coupled` with its neighbours frozen is one
backward-Euler step of its own kinetics,

    A_i - h_i f(A_i) = B_i,   h_i = W_ii / (M_i/dt + C_ii) <= min(dt, ~h_e/|u|),

solved by :func:`backward_euler`: Newton's method on the trace-1 manifold with a
finite-difference Jacobian (kept between solves: chord iterations, renewed
when the contraction is poor), damped by backtracking. Backward Euler is
L-stable: a strain per step ``gamma_dot h_i`` far above 1 drives A to its
local steady state without sub-steps. Should Newton fail, :func:`fallback`
projects ``B_i`` onto the realizable set and :func:`flow_map` takes the exact
flow map of the kinetics over ``h_i`` from it with the one DOPRI5 kernel
(:func:`moldfiber.solvers.dopri.dopri_point`), then 64 backward-Euler
sub-steps should that fail too.

Vectors of six are in the kernel order :data:`moldfiber.physics.tensors.VOIGT`.
The counters ``ST_*`` index the per-layer statistics of the coupled solve.
"""

import numpy as np

from moldfiber.jit import jit
from moldfiber.physics.kernels import rate_point
from moldfiber.physics.tensors import VOIGT_I as _I6
from moldfiber.physics.tensors import VOIGT_J as _J6
from moldfiber.physics.realizability import realize_point
from moldfiber.solvers.dopri import dopri_point

# per-layer counters of coupled_gauss_seidel
ST_SWEEPS, ST_UPDATES, ST_SKIPS, ST_NEWTON, ST_RATES, ST_FALLBACK, ST_FAILED, ST_PROJ, ST_JAC, ST_FROZEN = range(10)
N_STATS = 10


@jit
def rate6(x, L, P, closure, flowdep, a, r, wk, lam, R, out6):
    """Rate of the Voigt vector ``x`` (6,) into ``out6`` (6,); ``a``, ``r`` (3, 3) scratch."""
    for c in range(6):
        a[_I6[c], _J6[c]] = x[c]
        a[_J6[c], _I6[c]] = x[c]
    rate_point(a, L, P, closure, flowdep, r, wk, lam, R)
    for c in range(6):
        out6[c] = r[_I6[c], _J6[c]]


@jit
def solve_dense(M, b, n):
    """Solve ``M[:n, :n] x = b[:n]`` in place (``b`` receives x), Gaussian elimination with pivoting.

    Returns False if ``M`` is singular.
    """
    for col in range(n):
        piv = col
        big = abs(M[col, col])
        for r in range(col + 1, n):
            if abs(M[r, col]) > big:
                big = abs(M[r, col])
                piv = r
        if big == 0.0 or not np.isfinite(big):
            return False
        if piv != col:
            for c in range(n):
                t = M[col, c]
                M[col, c] = M[piv, c]
                M[piv, c] = t
            t = b[col]
            b[col] = b[piv]
            b[piv] = t
        for r in range(col + 1, n):
            f = M[r, col] / M[col, col]
            if f != 0.0:
                for c in range(col, n):
                    M[r, c] -= f * M[col, c]
                b[r] -= f * b[col]
    for r in range(n - 1, -1, -1):
        s = b[r]
        for c in range(r + 1, n):
            s -= M[r, c] * b[c]
        b[r] = s / M[r, r]
    return True


# Newton works on the trace-1 manifold: unknowns A00, A11, A12, A02, A01 (Voigt 0, 1, 3, 4, 5),
# A22 = 1 - A00 - A11; the trace equation holds by itself (f is traceless on it)
_FREE = np.array([0, 1, 3, 4, 5])


@jit
def _residual(x, fx, B, h):
    """max |x - h f(x) - B| over the Voigt components."""
    rmax = 0.0
    for c in range(6):
        v = abs(x[c] - h * fx[c] - B[c])
        if not v <= rmax:  # NaN propagates
            rmax = v
    return rmax


@jit
def _jacobian(x, fx, h, L, P, closure, flowdep, work, Jf, stats):
    """Forward-difference ``df/dx`` (5x5) on the trace-1 manifold at ``x`` into ``Jf``."""
    a, r, wk, lam, R, xp, fp = work[0], work[1], work[2], work[3], work[4], work[5], work[6]
    eps = 1e-7
    for qc in range(5):
        c = _FREE[qc]
        for m in range(6):
            xp[m] = x[m]
        xp[c] += eps
        if c < 2:
            xp[2] -= eps
        rate6(xp, L, P, closure, flowdep, a, r, wk, lam, R, fp)
        for q in range(5):
            Jf[q, qc] = (fp[_FREE[q]] - fx[_FREE[q]]) / eps
    stats[ST_RATES] += 5
    stats[ST_JAC] += 1


@jit
def backward_euler(x, fx, B, h, L, P, closure, flowdep, tol, max_newton, work, Jf, jac_ok, stats):
    """Damped chord-Newton on ``x - h f(x) = B`` from ``x`` (6,), ``fx = f(x)``; both updated in place.

    ``Jf`` (5, 5) is ``df/dx`` on the trace-1 manifold, reused from an earlier
    solve when ``jac_ok`` and recomputed (forward differences) when the
    iteration contracts poorly. A step that does not reduce the residual is
    halved (down to 1/64). Returns (converged, jacobian valid).
    """
    a, r, wk, lam, R, xp, fp, res, J = work
    rmax = _residual(x, fx, B, h)
    fresh = False
    for it in range(max_newton):
        if rmax < tol:
            return True, jac_ok
        if not np.isfinite(rmax):
            return False, False
        if not jac_ok:
            _jacobian(x, fx, h, L, P, closure, flowdep, work, Jf, stats)
            jac_ok = True
            fresh = True
        for q in range(5):
            res[q] = -(x[_FREE[q]] - h * fx[_FREE[q]] - B[_FREE[q]])
            for qc in range(5):
                J[q, qc] = (1.0 if q == qc else 0.0) - h * Jf[q, qc]
        stats[ST_NEWTON] += 1
        if not solve_dense(J, res, 5):
            if fresh:
                return False, False
            jac_ok = False
            continue
        lam_step = 1.0
        rn = rmax
        for ls in range(7):
            for q in range(5):
                xp[_FREE[q]] = x[_FREE[q]] + lam_step * res[q]
            xp[2] = 1.0 - xp[0] - xp[1]
            rate6(xp, L, P, closure, flowdep, a, r, wk, lam, R, fp)
            stats[ST_RATES] += 1
            rn = _residual(xp, fp, B, h)
            if rn < (1.0 - 1e-4 * lam_step) * rmax or not fresh:
                break
            lam_step *= 0.5
        if not rn < rmax:       # no descent: a stale Jacobian is renewed, a fresh one has failed
            if fresh:
                return False, True
            jac_ok = False
            continue
        for m in range(6):
            x[m] = xp[m]
            fx[m] = fp[m]
        if rn > 0.25 * rmax and not fresh:   # slow contraction: renew the Jacobian next iteration
            jac_ok = False
        rmax = rn
    return rmax < tol, jac_ok


@jit
def flow_map(x, fx, h, L, P, closure, flowdep, work, kst, stats):
    """Integrate ``dx/dt = f(x)`` over ``h`` (s) from ``x`` (6,); ``x``, ``fx`` updated in place.

    The one DOPRI5 kernel (rtol 1e-6, atol 1e-8, no projection) on the symmetric
    tensor of ``x``; ``kst`` (7, 3, 3) receives its stages. Returns whether it reached ``h``.
    """
    a, r, wk, lam, R = work[0], work[1], work[2], work[3], work[4]
    for c in range(6):
        a[_I6[c], _J6[c]] = x[c]
        a[_J6[c], _I6[c]] = x[c]
        kst[0, _I6[c], _J6[c]] = fx[c]
        kst[0, _J6[c], _I6[c]] = fx[c]
    lmax = 0.0
    for i in range(3):
        for j in range(3):
            lmax = max(lmax, abs(L[i, j]))
    # a smooth rate needs about strain / 0.05 steps; far more means the step size chatters at a jump
    # of the rate (the pARD diffusion at repeated eigenvalues): give up, the caller sub-steps
    n_max = min(100000, 20000 + int(1000.0 * lmax * h))
    counts = np.zeros(3, dtype=np.int64)
    t = dopri_point(a, kst, L, P, closure, flowdep, h, 1e-6, 1e-8, False, 0.0, n_max,
                    np.empty(0), np.empty((0, 3, 3)), r, wk, lam, R, counts)
    stats[ST_RATES] += 6 * (counts[0] + counts[1])
    for c in range(6):
        x[c] = a[_I6[c], _J6[c]]
        fx[c] = kst[0, _I6[c], _J6[c]]
    return t >= h


@jit
def realize6(x, fx, L, P, closure, flowdep, tol_real, work, stats):
    """Trace renormalisation and realizability projection of the Voigt vector ``x``; updates ``fx``."""
    a, r, wk, lam, R = work[0], work[1], work[2], work[3], work[4]
    for c in range(6):
        a[_I6[c], _J6[c]] = x[c]
        a[_J6[c], _I6[c]] = x[c]
    proj = realize_point(a, tol_real, lam, R, wk[0])
    for c in range(6):
        x[c] = a[_I6[c], _J6[c]]
    if proj:
        stats[ST_PROJ] += 1
        rate6(x, L, P, closure, flowdep, a, r, wk, lam, R, fx)
        stats[ST_RATES] += 1


@jit
def fallback(x, fx, B, h, L, P, closure, flowdep, tol, max_newton, tol_real, work, kst, x0, Jf, stats):
    """The local solve where Newton failed: ``x`` (6,) receives A after ``h`` (s) from ``B`` (6,), ``fx`` its rate.

    ``B`` is first made realizable (:func:`realize6`, in place): it extrapolates
    the neighbours with SUPG weights of either sign and can have a negative
    eigenvalue at a large step, where the closures and the pARD principal frame
    are undefined and the flow map and the sub-steps can diverge. Then the exact
    flow map of the kinetics over ``h`` (:func:`flow_map`); should it fail, 64
    backward-Euler sub-steps of ``h / 64`` (fresh Jacobians into ``Jf`` (5, 5));
    should one of those fail, ``x`` keeps the realizable ``B`` and ``stats[ST_FAILED]``
    counts it. ``kst`` (7, 3, 3) and ``x0`` (6,) are scratch. Returns whether it succeeded.
    """
    for c in range(6):
        x[c] = B[c]
    rate6(x, L, P, closure, flowdep, work[0], work[1], work[2], work[3], work[4], fx)
    stats[ST_RATES] += 1
    realize6(x, fx, L, P, closure, flowdep, tol_real, work, stats)
    for c in range(6):
        B[c] = x[c]
    if flow_map(x, fx, h, L, P, closure, flowdep, work, kst, stats):
        return True
    for c in range(6):
        x[c] = B[c]
    rate6(x, L, P, closure, flowdep, work[0], work[1], work[2], work[3], work[4], fx)
    stats[ST_RATES] += 1
    ok = True
    for sub in range(64):
        for c in range(6):
            x0[c] = x[c]
        good, _ = backward_euler(x, fx, x0, h / 64.0, L, P, closure, flowdep, tol, max_newton, work, Jf, False,
                                 stats)
        ok = ok and good
    if ok:
        return True
    stats[ST_FAILED] += 1
    for c in range(6):
        x[c] = B[c]
    rate6(x, L, P, closure, flowdep, work[0], work[1], work[2], work[3], work[4], fx)
    stats[ST_RATES] += 1
    return False
