"""Batched DOPRI5 with dense output and one parameter set per point (the optimizer's kernel).

``moldfiber.solvers.ode`` shares one parameter set over a field and
returns A at one end time; a fit needs A at every data time and a different
parameter set for every member of the optimizer's population. This kernel
takes both: ``P`` holds packed rows per point and the solution is sampled at
``times`` by cubic Hermite interpolation inside each accepted step (the
step size is set by the error control, not by the data spacing). The rate is
the same ``rate_point`` as everywhere else, and the adaptive loop is the one
DOPRI5 kernel of moldfiber (:func:`~moldfiber.solvers.dopri.dopri_point`).
"""

import numpy as np

from moldfiber.jit import pjit, prange
from moldfiber.physics.kernels import rate_point
from moldfiber.solvers.dopri import dopri_point, dopri_work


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
        K, y, yt, wk, lam, R, counts = dopri_work()
        y[:] = A0[m]
        rate_point(y, L[m], P[m], closure, flowdep, K[0], wk, lam, R)
        t = dopri_point(y, K, L[m], P[m], closure, flowdep, t_end, rtol, atol, True, tol_real, max_steps,
                        times, out[m], yt, wk, lam, R, counts)
        stats[m, 0] = counts[0]
        stats[m, 1] = counts[1]
        stats[m, 2] = counts[2]
        stats[m, 3] = 1 if t < t_end else 0
