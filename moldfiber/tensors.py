"""Symmetric 3x3 helpers: robust eigen-decomposition, packing, validation, realizability.

Floor 1 of the design: numpy and numba only. Point kernels (``*_point``)
take preallocated arrays and allocate nothing, so that field loops over
millions of points stay allocation-free.
"""

import warnings

import numpy as np

from ._numba import jit, pjit, prange

#: Voigt order of the 6 packed components of a symmetric tensor.
VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))


def pack6(A):
    """Pack symmetric tensors (..., 3, 3) into (..., 6): 11, 22, 33, 23, 13, 12."""
    A = np.asarray(A, dtype=float)
    return np.stack([A[..., i, j] for i, j in VOIGT], axis=-1)


def unpack6(a6):
    """Unpack (..., 6) Voigt components into symmetric (..., 3, 3) tensors."""
    a6 = np.asarray(a6, dtype=float)
    A = np.empty(a6.shape[:-1] + (3, 3))
    for k, (i, j) in enumerate(VOIGT):
        A[..., i, j] = a6[..., k]
        A[..., j, i] = a6[..., k]
    return A


@jit
def invariants(a):
    """Second and third principal invariants (II, III) of a 3x3 matrix."""
    II = (a[0, 0] * a[1, 1] + a[1, 1] * a[2, 2] + a[0, 0] * a[2, 2]
          - a[0, 1] * a[1, 0] - a[1, 2] * a[2, 1] - a[0, 2] * a[2, 0])
    III = (a[0, 0] * (a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1])
           - a[0, 1] * (a[1, 0] * a[2, 2] - a[1, 2] * a[2, 0])
           + a[0, 2] * (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]))
    return II, III


@jit
def matmul(x, y, out):
    """out = x @ y for 3x3 arrays, no allocation."""
    for i in range(3):
        for j in range(3):
            out[i, j] = x[i, 0] * y[0, j] + x[i, 1] * y[1, j] + x[i, 2] * y[2, j]


@jit
def ddot(x, y):
    """x : y for 3x3 arrays."""
    s = 0.0
    for i in range(3):
        for j in range(3):
            s += x[i, j] * y[i, j]
    return s


@jit
def eigh_point(a, lam, R, w):
    """Eigen-pairs of a symmetric 3x3 matrix by cyclic Jacobi rotations.

    Robust at repeated eigenvalues (``A = I/3`` gives the identity basis, a
    fully aligned ``A`` a valid orthonormal basis) and accurate to a few ulp.

    Parameters
    ----------
    a : (3, 3) input, read only (only its upper triangle is used).
    lam : (3,) output eigenvalues, sorted descending.
    R : (3, 3) output, column ``R[:, k]`` is the eigenvector of ``lam[k]``.
    w : (3, 3) work array.
    """
    for i in range(3):
        for j in range(3):
            w[i, j] = a[min(i, j), max(i, j)]
            R[i, j] = 1.0 if i == j else 0.0
    for _sweep in range(20):
        off = w[0, 1] * w[0, 1] + w[0, 2] * w[0, 2] + w[1, 2] * w[1, 2]
        diag = w[0, 0] * w[0, 0] + w[1, 1] * w[1, 1] + w[2, 2] * w[2, 2]
        if off <= 1e-36 * diag or off == 0.0:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = w[p, q]
            if apq == 0.0:
                continue
            theta = (w[q, q] - w[p, p]) / (2.0 * apq)
            t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
            if theta < 0.0:
                t = -t
            c = 1.0 / np.sqrt(t * t + 1.0)
            s = t * c
            for k in range(3):
                wkp = w[k, p]
                wkq = w[k, q]
                w[k, p] = c * wkp - s * wkq
                w[k, q] = s * wkp + c * wkq
            for k in range(3):
                wpk = w[p, k]
                wqk = w[q, k]
                w[p, k] = c * wpk - s * wqk
                w[q, k] = s * wpk + c * wqk
            for k in range(3):
                rkp = R[k, p]
                rkq = R[k, q]
                R[k, p] = c * rkp - s * rkq
                R[k, q] = s * rkp + c * rkq
    for i in range(3):
        lam[i] = w[i, i]
    # insertion sort, descending, carrying the columns of R
    for i in range(1, 3):
        j = i
        while j > 0 and lam[j] > lam[j - 1]:
            tmp = lam[j]
            lam[j] = lam[j - 1]
            lam[j - 1] = tmp
            for k in range(3):
                tmp = R[k, j]
                R[k, j] = R[k, j - 1]
                R[k, j - 1] = tmp
            j -= 1


@pjit
def _eigh_field(A, lam, R):
    n = A.shape[0]
    nchunk = min(n, 256)
    for c in prange(nchunk):
        w = np.empty((3, 3))
        for m in range(c * n // nchunk, (c + 1) * n // nchunk):
            eigh_point(A[m], lam[m], R[m], w)


def eigh_sym(A):
    """Eigenvalues (descending) and eigenvectors (columns) of symmetric (..., 3, 3) tensors."""
    A = np.asarray(A, dtype=float)
    flat = np.ascontiguousarray(A.reshape(-1, 3, 3))
    lam = np.empty((flat.shape[0], 3))
    R = np.empty((flat.shape[0], 3, 3))
    if flat.shape[0]:
        _eigh_field(flat, lam, R)
    return lam.reshape(A.shape[:-1]), R.reshape(A.shape)


def check_orientation_tensor(A, *, name="A", tol=1e-8):
    """Validate second-order orientation tensors, return them as a float array.

    Raises ``ValueError`` naming ``name`` for a wrong shape, NaN, a
    non-symmetric tensor or a trace that is not 1 (absolute ``tol``).
    """
    A = np.asarray(A, dtype=float)
    if A.ndim < 2 or A.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name} contains NaN or inf")
    asym = np.max(np.abs(A - np.swapaxes(A, -1, -2)), initial=0.0)
    if asym > tol:
        raise ValueError(f"{name} is not symmetric: max |A_ij - A_ji| = {asym:.3e} > {tol:g}")
    tr = np.trace(A, axis1=-2, axis2=-1)
    bad = np.max(np.abs(tr - 1.0), initial=0.0)
    if bad > tol:
        raise ValueError(f"trace of {name} is not 1: max |tr A - 1| = {bad:.3e} > {tol:g}")
    return A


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
        lam[k] /= s
    for i in range(3):
        for j in range(3):
            a[i, j] = lam[0] * R[i, 0] * R[j, 0] + lam[1] * R[i, 1] * R[j, 1] + lam[2] * R[i, 2] * R[j, 2]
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


@pjit
def _project_field(A, lo, changed):
    n = A.shape[0]
    nchunk = min(n, 256)
    for c in prange(nchunk):
        lam = np.empty(3)
        R = np.empty((3, 3))
        w = np.empty((3, 3))
        for m in range(c * n // nchunk, (c + 1) * n // nchunk):
            changed[m] = project_point(A[m], lo, lam, R, w)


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
    changed = np.zeros(flat.shape[0], dtype=np.bool_)
    if flat.shape[0]:
        _project_field(flat, -tol, changed)
    n = int(changed.sum())
    if n and warn:
        warnings.warn(
            f"{n} orientation tensor(s) had an eigenvalue below -{tol:g} and were projected "
            "back to realizable (negative eigenvalues set to 0, trace renormalised)",
            RuntimeWarning,
            stacklevel=2,
        )
    return flat.reshape(A.shape), n
