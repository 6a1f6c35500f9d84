"""Validation and realizability of orientation tensors: the checks of every public entry point
and the projection onto the realizable set (eigenvalues in [0, 1], trace 1).

Floor 1: numpy and numba only; point kernels allocate nothing.
"""

import warnings

import numpy as np

from moldfiber.jit import jit, pjit, prange
from moldfiber.physics.tensors import eigh_point, invariants

__all__ = ["dtype_tol", "check_orientation_tensor", "project_point", "realize_point", "realize_field",
           "project_realizable"]


def dtype_tol(A, tol):
    """``tol`` widened to the round-off of ``A``'s floating dtype: ``max(tol, 8 eps(dtype))``.

    A float32 tensor of trace 1 is off by about ``eps(float32) = 1.2e-7`` after its
    conversion to float64; integer and float64 input keep ``tol``.
    """
    dt = np.asarray(A).dtype
    if np.issubdtype(dt, np.floating):
        return max(float(tol), 8.0 * float(np.finfo(dt).eps))
    return float(tol)


def check_orientation_tensor(A, *, name="A", tol=1e-8, realizable=False):
    """Validate second-order orientation tensors, return them as a float64 array.

    Raises ``ValueError`` naming ``name`` for a wrong shape, NaN, a
    non-symmetric tensor or a trace that is not 1 (absolute ``tol``, widened to
    the precision of a lower-precision float input by :func:`dtype_tol`), and,
    with ``realizable``, for an eigenvalue below ``-tol`` (no fiber distribution
    has such a tensor).

    All checks run in one compiled pass (cheap beside any rate); the
    realizability check is a closed form: the eigenvalues of the symmetric
    ``B = A + tol I`` are all >= 0 exactly when its three principal invariants
    are (the characteristic polynomial has real roots only). The numpy twin
    (:func:`_check_eigenvalues`) runs only to word an error.
    """
    tol = dtype_tol(A, tol)
    A = np.asarray(A, dtype=float)
    if A.ndim < 2 or A.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got {A.shape}")
    flat = np.ascontiguousarray(A.reshape(-1, 3, 3))
    if flat.shape[0]:
        d = _defects(flat, tol)  # one compiled pass; the numpy checks below only word an error
        if d[0] <= tol and d[1] <= tol and d[2] == 0.0 and (not realizable or d[3] == 0.0):
            return A
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name} contains NaN or inf")
    asym = np.max(np.abs(A - np.swapaxes(A, -1, -2)), initial=0.0)
    if asym > tol:
        raise ValueError(f"{name} is not symmetric: max |A_ij - A_ji| = {asym:.3e} > {tol:g}")
    tr = np.trace(A, axis1=-2, axis2=-1)
    bad = np.max(np.abs(tr - 1.0), initial=0.0)
    if bad > tol:
        raise ValueError(f"trace of {name} is not 1: max |tr A - 1| = {bad:.3e} > {tol:g}")
    if realizable and A.size:
        _check_eigenvalues(A, name, tol)
    return A


@jit
def _defects(A, tol):
    """(max |A_ij - A_ji|, max |tr A - 1|, non-finite count, count with an invariant of A + tol I < 0)."""
    out = np.zeros(4)
    for m in range(A.shape[0]):
        a = A[m]
        fin = True
        for i in range(3):
            for j in range(3):
                if not np.isfinite(a[i, j]):
                    fin = False
        if not fin:
            out[2] += 1.0
            continue
        out[0] = max(out[0], abs(a[0, 1] - a[1, 0]), abs(a[0, 2] - a[2, 0]), abs(a[1, 2] - a[2, 1]))
        out[1] = max(out[1], abs(a[0, 0] + a[1, 1] + a[2, 2] - 1.0))
        b00, b11, b22 = a[0, 0] + tol, a[1, 1] + tol, a[2, 2] + tol
        b01, b02, b12 = a[0, 1], a[0, 2], a[1, 2]
        i2 = b00 * b11 + b00 * b22 + b11 * b22 - b01 * b01 - b02 * b02 - b12 * b12
        i3 = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
        if b00 + b11 + b22 < 0.0 or i2 < 0.0 or i3 < 0.0:
            out[3] += 1.0
    return out


def _check_eigenvalues(A, name, tol):
    a00, a11, a22 = A[..., 0, 0] + tol, A[..., 1, 1] + tol, A[..., 2, 2] + tol
    a01, a02, a12 = A[..., 0, 1], A[..., 0, 2], A[..., 1, 2]
    i1 = a00 + a11 + a22
    i2 = a00 * a11 + a00 * a22 + a11 * a22 - a01 * a01 - a02 * a02 - a12 * a12
    i3 = (a00 * (a11 * a22 - a12 * a12) - a01 * (a01 * a22 - a12 * a02)
          + a02 * (a01 * a12 - a11 * a02))
    bad = (i1 < 0.0) | (i2 < 0.0) | (i3 < 0.0)
    if not np.any(bad):
        return
    Ab = A[bad]
    lam = np.linalg.eigvalsh(0.5 * (Ab + np.swapaxes(Ab, -1, -2)))[:, 0]
    k = int(np.argmin(lam))
    if lam[k] >= -tol:  # the invariants were negative by round-off only
        return
    where = np.argwhere(bad)[k] if A.ndim > 2 else ()
    at = f" at index {tuple(int(i) for i in where)}" if A.ndim > 2 else ""
    raise ValueError(f"{name} is not realizable: {int(np.sum(lam < -tol))} tensor(s) with an eigenvalue "
                     f"below -{tol:g}, smallest {lam[k]:.4g}{at} (no fiber distribution has this "
                     "orientation tensor; project it with moldfiber.physics.realizability.project_realizable)")


@jit
def project_point(a, lo, lam, R, w):
    """Project one symmetric tensor onto {eigenvalues >= lo, trace 1}, in place.

    Returns True if it changed ``a`` (beyond a trace renormalisation).
    """
    eigh_point(a, lam, R, w)
    if lam[2] >= lo:
        return False
    s = 0.0
    for k in range(3):
        if lam[k] < 0.0:
            lam[k] = 0.0
        s += lam[k]
    for k in range(3):
        lam[k] = lam[k] / s if s > 0.0 else 1.0 / 3.0
    for i in range(3):
        for j in range(i, 3):
            v = lam[0] * R[i, 0] * R[j, 0] + lam[1] * R[i, 1] * R[j, 1] + lam[2] * R[i, 2] * R[j, 2]
            a[i, j] = v
            a[j, i] = v
    return True


@jit
def realize_point(a, tol, lam, R, w):
    """Renormalise the trace of ``a`` to 1 and project it if an eigenvalue is below ``-tol``.

    The eigen-decomposition runs only when the invariants II or III are
    negative (for a symmetric matrix of trace 1, both >= 0 means realizable).
    Returns True if ``a`` was projected.
    """
    d = (1.0 - a[0, 0] - a[1, 1] - a[2, 2]) / 3.0
    for i in range(3):
        a[i, i] += d
    II, III = invariants(a)
    if II < 0.0 or III < 0.0:
        return project_point(a, -tol, lam, R, w)
    return False


@pjit
def realize_field(A, tol, counts):
    """:func:`realize_point` over a field ``A`` (N, 3, 3); adds 1 to ``counts[m]`` per projection."""
    n = A.shape[0]
    nchunk = min(n, 256)
    for c in prange(nchunk):
        lam = np.empty(3)
        R = np.empty((3, 3))
        w = np.empty((3, 3))
        for m in range(c * n // nchunk, (c + 1) * n // nchunk):
            if realize_point(A[m], tol, lam, R, w):
                counts[m] += 1


def project_realizable(A, *, tol=1e-10, warn=True):
    """Make orientation tensors realizable: symmetric, trace 1, eigenvalues in [0, 1].

    Tensors whose smallest eigenvalue is below ``-tol`` have their negative
    eigenvalues set to zero and are rescaled to trace 1; all are symmetrised
    and their trace renormalised (a round-off level change).

    Parameters
    ----------
    A : (..., 3, 3) array, modified copy returned.
    tol : float
        Eigenvalue tolerance below zero accepted without correction.
    warn : bool
        Warn (``RuntimeWarning``) with the count of corrected tensors.

    Returns
    -------
    A : ndarray (..., 3, 3)
    n_corrected : int
    """
    A = np.array(A, dtype=float)
    A = 0.5 * (A + np.swapaxes(A, -1, -2))
    tr = np.trace(A, axis1=-2, axis2=-1)
    A += ((1.0 - tr) / 3.0)[..., None, None] * np.eye(3)
    flat = np.ascontiguousarray(A.reshape(-1, 3, 3))
    counts = np.zeros(flat.shape[0], dtype=np.int64)
    if flat.shape[0]:
        realize_field(flat, tol, counts)
    n = int(counts.sum())
    if n and warn:
        warnings.warn(
            f"{n} orientation tensor(s) had an eigenvalue below -{tol:g} and were projected "
            "back to realizable (negative eigenvalues set to 0, trace renormalised)",
            RuntimeWarning,
            stacklevel=2,
        )
    return flat.reshape(A.shape), n
