"""Numba kernels: the orientation rate of one point and of whole fields.

The rate is evaluated in the principal frame of A (``A = R diag(lam) R^T``),
where A is diagonal, every closure reduces to six moduli, the RSC terms
``L4`` and ``M4`` touch only the diagonal and the pARD tensor C is diagonal:
``L`` is rotated in once and the rate rotated out once.

A model is one or two packed parameter rows ``P`` (see ``models``); with
``flowdep`` the rate is the flow-dependent blend of seed eq. 44,
``2 (Mz - 0.5) f(P[1]) + 2 (1 - Mz) f(P[0])`` with Mz clipped below at 0.5,
and a branch of zero weight is not evaluated.
"""

import numpy as np

from .._numba import jit, pjit, prange
from ..tensors import eigh_point
from ..tensors import matmul as _matmul
from .closures import apply_moduli, closure_moduli
from .flowtype import mz_point
from .models import B1, B2, B3, B4, B5, C_ARD, C_ISO, C_NONE, C_PRINCIPAL, CI, CKIND, D1, DIFF_ARD
from .models import DIFF_MRD, DIFF_NONE, DKIND, KAPPA, XI

NWORK = 12  # (NWORK, 3, 3) work array per thread


@jit
def _diffusion_tensor(P, lam, Dh, gd, C):
    """The rotary diffusion tensor C of a branch in the principal frame."""
    for i in range(3):
        for j in range(3):
            C[i, j] = 0.0
    ck = P[CKIND]
    if ck == C_ISO:
        for i in range(3):
            C[i, i] = P[CI]
    elif ck == C_PRINCIPAL:
        for i in range(3):
            C[i, i] = P[CI] * P[D1 + i]
    elif ck == C_ARD:
        g1 = 1.0 / gd if gd > 0.0 else 0.0
        for i in range(3):
            for j in range(3):
                dd = Dh[i, 0] * Dh[0, j] + Dh[i, 1] * Dh[1, j] + Dh[i, 2] * Dh[2, j]
                C[i, j] = P[B4] * Dh[i, j] * g1 + P[B5] * dd * g1 * g1
            C[i, i] += P[B1] + P[B2] * lam[i] + P[B3] * lam[i] * lam[i]


@jit
def _retarded(kappa, lam, X, A4X, out):
    """``T_kappa(X) = A4:X + (1 - kappa)(L4:X - M4:(A4:X))``: only the diagonal changes."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A4X[i, j]
        out[i, i] = kappa * A4X[i, i] + (1.0 - kappa) * lam[i] * X[i, i]


@jit
def _add_branch(P, wgt, Md, Mo, lam, Dh, gd, A4D, out, wk):
    """Add ``wgt`` times the parameter-dependent part of one branch to ``out``.

    The common part ``W A - A W + xi (D A + A D)`` is added by the caller.
    """
    xi = P[XI]
    kappa = P[KAPPA]
    T, C, A4C = wk[6], wk[7], wk[8]
    _retarded(kappa, lam, Dh, A4D, T)
    for i in range(3):
        for j in range(3):
            out[i, j] -= 2.0 * xi * wgt * T[i, j]
    ck = P[CKIND]
    dk = P[DKIND]
    if ck == C_NONE or dk == DIFF_NONE or gd == 0.0:
        return
    g = wgt * gd
    _diffusion_tensor(P, lam, Dh, gd, C)
    trC = C[0, 0] + C[1, 1] + C[2, 2]
    if dk == DIFF_MRD:
        for i in range(3):
            for j in range(3):
                out[i, j] += 2.0 * g * C[i, j]
            out[i, i] -= 2.0 * g * trC * lam[i]
        return
    # ARD-RSC (seed eq. 30); M4:C is the diagonal of C in this frame
    apply_moduli(Md, Mo, C, A4C)
    _retarded(kappa, lam, C, A4C, T)
    for i in range(3):
        for j in range(3):
            cc = C[i, j]
            if i == j:
                cc = kappa * cc - kappa * trC * lam[i]
            out[i, j] += g * (2.0 * cc - 5.0 * C[i, j] * (lam[i] + lam[j]) + 10.0 * T[i, j])


@jit
def rate_point(a, L, P, closure, flowdep, out, wk, lam, R):
    """dA/dt of one point. ``a`` (3, 3), ``L`` (3, 3) 1/s, ``P`` (2, NPAR), ``out`` (3, 3).

    ``wk`` is a (NWORK, 3, 3) work array, ``lam`` (3,) and ``R`` (3, 3) receive
    the eigen-pairs of ``a``.
    """
    Lh, tmp, Md, Mo, A4D, Rh = wk[0], wk[1], wk[2], wk[3], wk[4], wk[5]
    eigh_point(a, lam, R, tmp)
    _matmul(L, R, tmp)
    _matmul(R.T, tmp, Lh)
    dd = 0.0
    for i in range(3):
        for j in range(3):
            d = 0.5 * (Lh[i, j] + Lh[j, i])
            dd += d * d
    gd = np.sqrt(2.0 * dd)
    ws = 1.0
    we = 0.0
    if flowdep:
        mz = mz_point(Lh, True)
        ws = 2.0 * (1.0 - mz)
        we = 2.0 * (mz - 0.5)
    # Dh (symmetric part of Lh) is kept in tmp
    Dh = tmp
    for i in range(3):
        for j in range(3):
            Dh[i, j] = 0.5 * (Lh[i, j] + Lh[j, i])
    closure_moduli(closure, lam, Md, Mo)
    apply_moduli(Md, Mo, Dh, A4D)
    xi = P[0, XI]
    for i in range(3):
        for j in range(3):
            w = 0.5 * (Lh[i, j] - Lh[j, i])
            Rh[i, j] = w * (lam[j] - lam[i]) + xi * Dh[i, j] * (lam[i] + lam[j])
    if ws > 0.0:
        _add_branch(P[0], ws, Md, Mo, lam, Dh, gd, A4D, Rh, wk)
    if we > 0.0:
        _add_branch(P[1], we, Md, Mo, lam, Dh, gd, A4D, Rh, wk)
    # back to the lab frame, symmetric by construction
    _matmul(Rh, R.T, Lh)
    for i in range(3):
        for j in range(i, 3):
            s = R[i, 0] * Lh[0, j] + R[i, 1] * Lh[1, j] + R[i, 2] * Lh[2, j]
            out[i, j] = s
            out[j, i] = s


@pjit
def rate_field(A, L, P, closure, flowdep, out):
    """dA/dt for every point: ``A`` (N, 3, 3), ``L`` (N, 3, 3) or (1, 3, 3), ``out`` (N, 3, 3)."""
    n = A.shape[0]
    nl = L.shape[0]
    nchunk = min(n, 512)
    for c in prange(nchunk):
        wk = np.empty((NWORK, 3, 3))
        lam = np.zeros(3)
        R = np.zeros((3, 3))
        for m in range(c * n // nchunk, (c + 1) * n // nchunk):
            rate_point(A[m], L[m if nl > 1 else 0], P, closure, flowdep, out[m], wk, lam, R)
