"""Krylov solvers of the Taylor-Hood saddle point ``[[A, -B^T], [-B, 0]]`` with AMG block preconditioners.

``gmres``: the block upper-triangular preconditioner ``[[A, -B^T], [0, -S]]^-1`` with one
smoothed-aggregation V-cycle on ``A`` (near null space: the rigid motions) and one on
``S = B diag(A)^-1 B^T``; ``minres``: the SPD block diagonal ``diag(AMG(A), AMG(S) + (M_p/eta)^-1)``.
The pressure mass alone is a poor Schur approximation in thin cavities, where the smooth pressure
modes see ``B A^-1 B^T ~ (H^2 / 12 eta) Laplacian`` (Hele-Shaw); ``B diag(A)^-1 B^T`` follows it.

References
----------
Elman, Silvester, Wathen, "Finite Elements and Fast Iterative Solvers", 2nd ed., OUP 2014, ch. 4 and 9
(block preconditioners, SIMPLE-type Schur approximations), doi:10.1093/acprof:oso/9780199678792.001.0001.
Vanek, Mandel, Brezina, Computing 56 (1996) 179, doi:10.1007/BF02238511.
"""

import logging

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from moldfiber.solvers.amg import smoothed_aggregation

logger = logging.getLogger(__name__)

__all__ = ["hierarchies", "krylov_solve", "rigid_modes"]


def hierarchies(A_II, B_I, X, comp):
    """V-cycle preconditioners of the viscous block (rigid-motion near null space at dof positions
    ``X`` (d, n), components ``comp`` (n,)) and of ``B diag(A)^-1 B^T`` (None without pressure rows)."""
    # coarse level by sparse LU: pyamg's default pseudo-inverse (an SVD of a coarse level of some
    # thousand rows with six rigid modes) was half of a 3D fill's solve time
    ml = smoothed_aggregation(A_II.tocsr(), B=rigid_modes(X, comp), symmetry="symmetric",
                              max_coarse=500, coarse_solver="splu")
    if B_I.shape[0] == 0:
        return ml.aspreconditioner(cycle="V"), None
    Sp = (B_I @ sp.diags(1.0 / A_II.diagonal()) @ B_I.T).tocsr()
    mls = smoothed_aggregation(Sp, symmetry="symmetric", max_coarse=500, coarse_solver="splu")
    return ml.aspreconditioner(cycle="V"), mls.aspreconditioner(cycle="V")


def krylov_solve(method, K, b, A_II, B_I, minv, amg, amg_s, tol, y0, info):
    """Solve ``K x = b`` (velocity rows first) by ``"gmres"`` or ``"minres"``; ``minv`` (Np_kept,) the
    inverse lumped viscosity-weighted pressure mass; returns ``(x, iterations)`` and puts the true
    relative residual of the diagonally scaled system in ``info["residual"]``."""
    n_u, n = A_II.shape[0], K.shape[0]
    n_p = n - n_u
    # symmetric diagonal scaling: the iterative solvers stop on a norm of the residual, which
    # a penalty or a viscosity contrast would make meaningless unscaled; the true one is reported
    sc = np.concatenate([1.0 / np.sqrt(A_II.diagonal()), np.sqrt(minv)])
    Ks = sp.diags(sc) @ K @ sp.diags(sc)
    bs = sc * b
    Bt = B_I.T.tocsr()

    if method == "gmres":
        def prec(r):  # S^-1 [[A, -B^T], [0, -S]]^-1 S^-1 on the scaled system
            r = r / sc
            if not n_p:
                return amg.matvec(r) / sc
            zp = -amg_s.matvec(r[n_u:])
            return np.concatenate([amg.matvec(r[:n_u] + Bt @ zp), zp]) / sc
    else:
        def prec(r):  # SPD block diagonal
            r = r / sc
            if not n_p:
                return amg.matvec(r) / sc
            rp = r[n_u:]
            return np.concatenate([amg.matvec(r[:n_u]), amg_s.matvec(rp) + minv * rp]) / sc

    P = spla.LinearOperator((n, n), matvec=prec, dtype=float)
    count = [0]

    def cb(_):
        count[0] += 1

    y = None if y0 is None else y0 / sc
    if method == "gmres":
        y, flag = spla.gmres(Ks, bs, M=P, rtol=tol, x0=y, restart=200, maxiter=10, callback=cb,
                             callback_type="pr_norm")
    else:
        y, flag = spla.minres(Ks, bs, M=P, rtol=tol, x0=y, maxiter=2000, callback=cb)
    res = np.linalg.norm(bs - Ks @ y) / max(np.linalg.norm(bs), 1e-300)
    if flag != 0:
        logger.debug("%s: no convergence in %d iterations (residual %.1e)", method, count[0], res)
    info["residual"] = res
    return sc * y, count[0]


def rigid_modes(X, comp):
    """Rigid motions (translations, rotations) at vector dofs: positions X (d, n), components comp (n,)."""
    d, n = X.shape
    Xc = X - X.mean(axis=1, keepdims=True)
    rot = [(0, 1)] if d == 2 else [(0, 1), (1, 2), (2, 0)]
    Bn = np.zeros((n, d + len(rot)))
    Bn[np.arange(n), comp] = 1.0
    for k, (a, c) in enumerate(rot):  # rotation in the a-c plane: u_a = -x_c, u_c = x_a
        Bn[comp == a, d + k] = -Xc[c, comp == a]
        Bn[comp == c, d + k] = Xc[a, comp == c]
    return Bn
