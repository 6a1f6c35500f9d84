"""The one adaptive Dormand-Prince 5(4) kernel of moldfiber, with its tableau and step control.

Every orientation integration with error control runs through
:func:`dopri_point`: the field integrator of :mod:`moldfiber.solvers.ode`
(one point per call, inside its parallel loop), the calibration kernel
(:mod:`moldfiber.solvers.calibrate.kernel`, dense output at the data
times) and the flow-map fallback of the coupled transport
(:mod:`moldfiber.solvers.transport.coupled`). The numpy integrator for a
time-dependent L (:mod:`moldfiber.solvers.ode`) uses the same tableau.

References
----------
Dormand, J. R. and Prince, P. J. (1980). A family of embedded Runge-Kutta
formulae. J. Comput. Appl. Math. 6, 19-26. doi:10.1016/0771-050X(80)90013-3
"""

import numpy as np

from moldfiber.jit import jit
from moldfiber.physics.kernels import NWORK, rate_point
from moldfiber.physics.realizability import realize_point

__all__ = ["DP_C", "DP_A", "DP_E", "dopri_trial", "projected_error", "dopri_factor", "dopri_point", "dopri_work"]

#: Nodes ``c_s`` of the Dormand-Prince 5(4) tableau (7 stages, first same as last).
DP_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
#: Stage coefficients ``a_sq`` (7, 6); the last row is the 5th-order solution.
DP_A = np.array([
    [0, 0, 0, 0, 0, 0],
    [1 / 5, 0, 0, 0, 0, 0],
    [3 / 40, 9 / 40, 0, 0, 0, 0],
    [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0],
    [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
])
#: Error weights (7,): 5th- minus 4th-order weights, the error estimate is ``h sum_q e_q K_q``.
DP_E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


@jit
def dopri_trial(y, h, Lm, P, closure, flowdep, rtol, atol, K, yt, wk, lam, R):
    """One DOPRI5 trial step of size ``h`` (s) from ``y`` (3, 3) with ``K[0] = f(y)`` given.

    Fills the stages ``K[1:7]`` and the 5th-order solution ``yt``; returns the scaled
    error (max over the upper triangle of ``|h e| / (atol + rtol max(|y|, |yt|))``,
    1e10 if it is not finite).
    """
    for s in range(1, 7):
        for i in range(3):
            for j in range(3):
                v = y[i, j]
                for q in range(s):
                    v += h * DP_A[s, q] * K[q, i, j]
                yt[i, j] = v
        rate_point(yt, Lm, P, closure, flowdep, K[s], wk, lam, R)
    err = 0.0
    for i in range(3):
        for j in range(i, 3):
            e = 0.0
            for q in range(7):
                e += DP_E[q] * K[q, i, j]
            v = abs(h * e) / (atol + rtol * max(abs(y[i, j]), abs(yt[i, j])))
            if not v <= err:  # also catches NaN, which max() would drop
                err = v
    return err if np.isfinite(err) else 1e10


@jit
def projected_error(y, yt, K, h, rtol, atol, tol_real, err, wk, lam, R):
    """Scaled error of a trial whose solution leaves the realizable set, measured after projection.

    A closure that is not realizable at strong alignment (ORF near a unidirectional
    A) pushes an eigenvalue below zero at every step, and its rate jumps where two
    small eigenvalues swap order, so the raw error estimate stays large however
    small the step. What the integrator keeps is the projected solution: if the
    5th- or the embedded 4th-order solution is projected, the error is the
    difference of the two projected solutions (else ``err`` is returned).
    ``wk`` (3, 3, 3) is scratch (its contents are overwritten).
    """
    y5 = wk[1]
    y4 = wk[2]
    for i in range(3):
        for j in range(3):
            e = 0.0
            for q in range(7):
                e += DP_E[q] * K[q, i, j]
            y5[i, j] = yt[i, j]
            y4[i, j] = yt[i, j] - h * e
    p5 = realize_point(y5, tol_real, lam, R, wk[0])
    p4 = realize_point(y4, tol_real, lam, R, wk[0])
    if not (p5 or p4):
        return err
    out = 0.0
    for i in range(3):
        for j in range(i, 3):
            v = abs(y5[i, j] - y4[i, j]) / (atol + rtol * max(abs(y[i, j]), abs(y5[i, j])))
            if not v <= out:
                out = v
    return out if np.isfinite(out) else 1e10


@jit
def dopri_factor(err):
    """Step-size factor after a DOPRI5 trial of scaled error ``err`` (accepted if <= 1)."""
    if err <= 1.0:
        return 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
    return max(0.1, 0.9 * err ** -0.2)


@jit
def dopri_work():
    """Scratch of one thread's :func:`dopri_point` calls: ``(K, y, yt, wk, lam, R, counts)``.

    ``K`` (7, 3, 3), ``y`` and ``yt`` (3, 3), ``wk`` (NWORK, 3, 3), ``lam`` (3,), ``R`` (3, 3),
    ``counts`` (3,) int.
    """
    return (np.empty((7, 3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((NWORK, 3, 3)), np.zeros(3),
            np.zeros((3, 3)), np.zeros(3, dtype=np.int64))


@jit
def dopri_point(y, K, Lm, P, closure, flowdep, t_end, rtol, atol, realize, tol_real, max_steps,
                times, out, yt, wk, lam, R, counts):
    """Adaptive DOPRI5 of one orientation tensor over ``[0, t_end]`` (s) for a constant L.

    Parameters
    ----------
    y : (3, 3) in: A at t = 0, out: A at the last accepted step.
    K : (7, 3, 3) stages; ``K[0] = f(y)`` on entry and on exit.
    Lm : (3, 3) velocity gradient, 1/s.  P, closure, flowdep : as for ``rate_point``.
    rtol, atol : error tolerances (relative, absolute).
    realize : bool, renormalise the trace and project to realizable (eigenvalues below
        ``-tol_real``) after every accepted step; a rejected trial that leaves the realizable
        set is judged again on its projected solutions (:func:`projected_error`).
    max_steps : budget of trial steps (accepted + rejected).
    times : (nt,) increasing output times in [0, t_end], s (may be empty); ``out`` (nt, 3, 3)
        receives A there (cubic Hermite inside each accepted step; NaN where not reached).
    yt, wk, lam, R : scratch, (3, 3), (NWORK, 3, 3), (3,), (3, 3).
    counts : (3,) int, receives (accepted, rejected, projections).

    Returns
    -------
    t : float, the time reached (``t_end`` unless the budget ran out), s.
    """
    nt = times.shape[0]
    k = 0
    while k < nt and times[k] <= 0.0:
        out[k] = y
        k += 1
    lmax = 0.0
    for i in range(3):
        for j in range(3):
            lmax = max(lmax, abs(Lm[i, j]))
    t = 0.0
    h = min(t_end, 0.05 / lmax) if lmax > 0.0 else t_end
    acc = 0
    rej = 0
    proj = 0
    while t < t_end and acc + rej < max_steps:
        if t + h >= t_end:
            h = t_end - t
        err = dopri_trial(y, h, Lm, P, closure, flowdep, rtol, atol, K, yt, wk, lam, R)
        if err > 1.0 and realize:
            err = projected_error(y, yt, K, h, rtol, atol, tol_real, err, wk, lam, R)
        if err <= 1.0:
            tn = t_end if h >= t_end - t else t + h
            # cubic Hermite between (t, y, K0) and (tn, yt, K6) for the output times inside
            while k < nt and times[k] <= tn:
                th = (times[k] - t) / h
                h00 = (1.0 + 2.0 * th) * (1.0 - th) ** 2
                h10 = th * (1.0 - th) ** 2
                h01 = th * th * (3.0 - 2.0 * th)
                h11 = th * th * (th - 1.0)
                for i in range(3):
                    for j in range(3):
                        out[k, i, j] = (h00 * y[i, j] + h01 * yt[i, j]
                                        + h * (h10 * K[0, i, j] + h11 * K[6, i, j]))
                k += 1
            t = tn
            y[:] = yt
            if realize and realize_point(y, tol_real, lam, R, wk[0]):
                proj += 1
                rate_point(y, Lm, P, closure, flowdep, K[0], wk, lam, R)
            else:
                K[0] = K[6]
            acc += 1
        else:
            rej += 1
        h *= dopri_factor(err)
    while k < nt:  # step budget exhausted: the rest is NaN
        for i in range(3):
            for j in range(3):
                out[k, i, j] = np.nan
        k += 1
    counts[0] = acc
    counts[1] = rej
    counts[2] = proj
    return t
