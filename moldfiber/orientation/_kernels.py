"""Numba kernels: the orientation rate of one point and of whole fields.

A model is one or two packed parameter rows ``P`` (see ``models``); with
``flowdep`` the rate is the flow-dependent blend of seed eq. 44,
``2 (Mz - 0.5) f(P[1]) + 2 (1 - Mz) f(P[0])`` with Mz clipped below at 0.5,
and a branch of zero weight is not evaluated. The eigen-decomposition and
``A4:D`` are computed once per point and shared by both branches.
"""

import numpy as np

from .._numba import jit, pjit, prange
from ..tensors import eigh_point
from ..tensors import matmul as _matmul
from .closures import NEEDS_EIG, contract_point
from .flowtype import mz_point
from .models import B1, B2, B3, B4, B5, C_ARD, C_ISO, C_NONE, C_PRINCIPAL, CI, CKIND, D1, DIFF_ARD, DIFF_MRD
from .models import DIFF_NONE, DKIND, KAPPA, XI

NWORK = 17  # (NWORK, 3, 3) work array per thread; 0-5 are the closure's scratch
_NEEDS_EIG = np.array(sorted(NEEDS_EIG), dtype=np.int64)


@jit
def _rsc_correction(lam, R, X, A4X, out):
    """``out = L4:X - M4:(A4:X) = sum_k e_k e_k (lam_k X_kk - (A4:X)_kk)`` in the frame of A."""
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.0
    for k in range(3):
        xk = 0.0
        yk = 0.0
        for i in range(3):
            for j in range(3):
                xk += R[i, k] * X[i, j] * R[j, k]
                yk += R[i, k] * A4X[i, j] * R[j, k]
        s = lam[k] * xk - yk
        for i in range(3):
            for j in range(3):
                out[i, j] += s * R[i, k] * R[j, k]


@jit
def _branch_needs_eig(P):
    return P[KAPPA] != 1.0 or P[CKIND] == C_PRINCIPAL


@jit
def _diffusion_tensor(P, a, D, gd, lam, R, C, tmp):
    """The rotary diffusion tensor C of a branch (non-isotropic kinds)."""
    if P[CKIND] == C_PRINCIPAL:
        for i in range(3):
            for j in range(3):
                C[i, j] = P[CI] * (P[D1] * R[i, 0] * R[j, 0] + P[D1 + 1] * R[i, 1] * R[j, 1]
                                   + P[D1 + 2] * R[i, 2] * R[j, 2])
    else:  # C_ARD
        _matmul(a, a, tmp)
        g1 = 1.0 / gd if gd > 0.0 else 0.0
        for i in range(3):
            for j in range(3):
                dd = D[i, 0] * D[0, j] + D[i, 1] * D[1, j] + D[i, 2] * D[2, j]
                C[i, j] = (P[B2] * a[i, j] + P[B3] * tmp[i, j] + P[B4] * D[i, j] * g1
                           + P[B5] * dd * g1 * g1)
            C[i, i] += P[B1]


@jit
def _add_branch(P, wgt, closure, a, D, gd, lam, R, A4D, Q, have_q, out, wk):
    """Add ``wgt`` times the kappa-dependent part of one branch to ``out``.

    The common part ``W A - A W + xi (D A + A D)`` is added by the caller.
    ``Q`` holds ``L4:D - M4:(A4:D)`` once ``have_q`` is True; returns ``have_q``.
    """
    xi = P[XI]
    kappa = P[KAPPA]
    if kappa != 1.0 and not have_q:
        _rsc_correction(lam, R, D, A4D, Q)
        have_q = True
    for i in range(3):
        for j in range(3):
            t = A4D[i, j]
            if kappa != 1.0:
                t += (1.0 - kappa) * Q[i, j]
            out[i, j] -= 2.0 * xi * wgt * t
    ck = P[CKIND]
    dk = P[DKIND]
    if ck == C_NONE or dk == DIFF_NONE or gd == 0.0:
        return have_q
    g = wgt * gd
    if ck == C_ISO:
        f = 2.0 * P[CI] * g * (kappa if dk == DIFF_ARD else 1.0)
        for i in range(3):
            for j in range(3):
                out[i, j] -= 3.0 * f * a[i, j]
            out[i, i] += f
        return have_q
    C, A4C, QC, MC, CA = wk[11], wk[12], wk[13], wk[14], wk[15]
    _diffusion_tensor(P, a, D, gd, lam, R, C, wk[16])
    trC = C[0, 0] + C[1, 1] + C[2, 2]
    if dk == DIFF_MRD:
        for i in range(3):
            for j in range(3):
                out[i, j] += 2.0 * g * (C[i, j] - trC * a[i, j])
        return have_q
    contract_point(closure, a, C, lam, R, A4C, wk)
    if kappa != 1.0:
        _rsc_correction(lam, R, C, A4C, QC)
        # M4:C = sum_k e_k e_k C_kk
        for i in range(3):
            for j in range(3):
                MC[i, j] = 0.0
        for k in range(3):
            ck_ = 0.0
            for i in range(3):
                for j in range(3):
                    ck_ += R[i, k] * C[i, j] * R[j, k]
            for i in range(3):
                for j in range(3):
                    MC[i, j] += ck_ * R[i, k] * R[j, k]
    _matmul(C, a, CA)
    for i in range(3):
        for j in range(3):
            t4 = A4C[i, j]
            cc = C[i, j]
            if kappa != 1.0:
                t4 += (1.0 - kappa) * QC[i, j]
                cc -= (1.0 - kappa) * MC[i, j]
            out[i, j] += g * (2.0 * cc - 2.0 * kappa * trC * a[i, j] - 5.0 * (CA[i, j] + CA[j, i])
                              + 10.0 * t4)
    return have_q


@jit
def rate_point(a, L, P, closure, flowdep, out, wk, lam, R):
    """dA/dt of one point. ``a`` (3, 3), ``L`` (3, 3) 1/s, ``P`` (2, NPAR), ``out`` (3, 3)."""
    D, W, A4D, Q, DA = wk[6], wk[7], wk[8], wk[9], wk[10]
    dd = 0.0
    for i in range(3):
        for j in range(3):
            D[i, j] = 0.5 * (L[i, j] + L[j, i])
            W[i, j] = 0.5 * (L[i, j] - L[j, i])
            dd += D[i, j] * D[i, j]
    gd = np.sqrt(2.0 * dd)
    ws = 1.0
    we = 0.0
    if flowdep:
        mz = mz_point(L, True)
        ws = 2.0 * (1.0 - mz)
        we = 2.0 * (mz - 0.5)
    need = False
    for c in _NEEDS_EIG:
        if closure == c:
            need = True
    if ws > 0.0 and _branch_needs_eig(P[0]):
        need = True
    if we > 0.0 and _branch_needs_eig(P[1]):
        need = True
    if need:
        eigh_point(a, lam, R, wk[0])
    contract_point(closure, a, D, lam, R, A4D, wk)
    xi = P[0, XI]
    _matmul(D, a, DA)
    for i in range(3):
        for j in range(3):
            wa = W[i, 0] * a[0, j] + W[i, 1] * a[1, j] + W[i, 2] * a[2, j]
            aw = a[i, 0] * W[0, j] + a[i, 1] * W[1, j] + a[i, 2] * W[2, j]
            out[i, j] = wa - aw + xi * (DA[i, j] + DA[j, i])
    have_q = False
    if ws > 0.0:
        have_q = _add_branch(P[0], ws, closure, a, D, gd, lam, R, A4D, Q, have_q, out, wk)
    if we > 0.0:
        have_q = _add_branch(P[1], we, closure, a, D, gd, lam, R, A4D, Q, have_q, out, wk)
    for i in range(3):
        for j in range(i + 1, 3):
            s = 0.5 * (out[i, j] + out[j, i])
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
