"""Batched DOPRI5 with dense output and one parameter set per point (the optimizer's kernel).

``moldfiber.solvers.ode`` shares one parameter set over a field and
returns A at one end time; a fit needs A at every data time and a different
parameter set for every member of the optimizer's population. This kernel
takes both: ``P`` holds packed rows per point and the solution is sampled at
``times`` by cubic Hermite interpolation inside each accepted step (the
step size is set by the error control, not by the data spacing). The rate is
the same ``rate_point`` as everywhere else, and the trial step and step-size
control are ``integrate``'s (:func:`~moldfiber.solvers.ode.dopri_trial`).
"""

import numpy as np

from moldfiber.jit import pjit, prange
from moldfiber.physics.kernels import NWORK, rate_point
from moldfiber.solvers.ode import dopri_factor, dopri_trial
from moldfiber.physics.tensors import realize_point


@pjit
def dopri_dense(A0, L, P, closure, flowdep, times, rtol, atol, tol_real, max_steps, out, stats):
    """A at ``times`` for every point; each point its own L, parameters and adaptive steps.

    Parameters
    ----------
    A0 : (n, 3, 3) initial tensors.  L : (n, 3, 3) velocity gradients, 1/s.
    P : (n, 2, NPAR) packed parameter rows per point.
    times : (nt,) increasing output times >= 0, s.
    out : (n, nt, 3, 3) receives A.  stats : (n, 4) int, (accepted, rejected, projections, failed).
    """
    n = A0.shape[0]
    nt = times.shape[0]
    t_end = times[nt - 1] if nt > 0 else 0.0
    for m in prange(n):
        wk = np.empty((NWORK, 3, 3))
        lam = np.zeros(3)
        R = np.zeros((3, 3))
        K = np.empty((7, 3, 3))
        y = np.empty((3, 3))
        yt = np.empty((3, 3))
        Lm = L[m]
        Pm = P[m]
        y[:] = A0[m]
        lmax = 0.0
        for i in range(3):
            for j in range(3):
                lmax = max(lmax, abs(Lm[i, j]))
        k = 0
        while k < nt and times[k] <= 0.0:
            out[m, k] = y
            k += 1
        rate_point(y, Lm, Pm, closure, flowdep, K[0], wk, lam, R)
        t = 0.0
        h = min(t_end, 0.05 / lmax) if lmax > 0.0 else t_end
        acc = 0
        rej = 0
        proj = 0
        while k < nt and acc + rej < max_steps:
            if t + h >= t_end:
                h = t_end - t
            err = dopri_trial(y, h, Lm, Pm, closure, flowdep, rtol, atol, K, yt, wk, lam, R)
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
                            out[m, k, i, j] = (h00 * y[i, j] + h01 * yt[i, j]
                                               + h * (h10 * K[0, i, j] + h11 * K[6, i, j]))
                    k += 1
                t = tn
                y[:] = yt
                if realize_point(y, tol_real, lam, R, wk[0]):
                    proj += 1
                    rate_point(y, Lm, Pm, closure, flowdep, K[0], wk, lam, R)
                else:
                    K[0] = K[6]
                acc += 1
            else:
                rej += 1
            h *= dopri_factor(err)
        stats[m, 3] = 1 if k < nt else 0
        while k < nt:  # step budget exhausted: the rest is NaN
            for i in range(3):
                for j in range(3):
                    out[m, k, i, j] = np.nan
            k += 1
        stats[m, 0] = acc
        stats[m, 1] = rej
        stats[m, 2] = proj
