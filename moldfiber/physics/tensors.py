"""Symmetric 3x3 helpers: robust eigen-decomposition, packing, validation, realizability.

Floor 1 of the design: numpy and numba only. Point kernels (``*_point``)
take preallocated arrays and allocate nothing, so that field loops over
millions of points stay allocation-free.
"""

import warnings

import numpy as np

from moldfiber.jit import jit, pjit, prange

#: Kernel order of the 6 packed components of a symmetric tensor (Voigt): 11, 22, 33, 23, 13, 12.
VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
#: Row and column indices of :data:`VOIGT` as integer arrays (for numba kernels).
VOIGT_I = np.array([i for i, _ in VOIGT])
VOIGT_J = np.array([j for _, j in VOIGT])
#: Order of the six components in every CSV file moldfiber writes or reads (profiles, references,
#: DEM orientation histories, calibration curves): 11, 22, 33, 12, 13, 23.
FILE_ORDER = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
#: Column names of :data:`FILE_ORDER` (the reference and profile CSVs use them in lower case).
FILE_NAMES = ("A11", "A22", "A33", "A12", "A13", "A23")
#: ParaView's order of a symmetric tensor array (XX, YY, ZZ, XY, YZ, XZ): the VTK ``A`` point data.
PARAVIEW_ORDER = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2))
#: Index pair of each component name of :data:`FILE_NAMES` (``"A12"`` -> ``(0, 1)``).
COMPONENT_INDEX = dict(zip(FILE_NAMES, FILE_ORDER))


def pack_sym(A, order=VOIGT):
    """Pack symmetric tensors (..., 3, 3) into (..., 6) in ``order`` (a tuple of index pairs)."""
    A = np.asarray(A, dtype=float)
    return np.stack([A[..., i, j] for i, j in order], axis=-1)


def unpack_sym(a6, order=VOIGT):
    """Unpack (..., 6) components in ``order`` into symmetric (..., 3, 3) tensors."""
    a6 = np.asarray(a6, dtype=float)
    A = np.empty(a6.shape[:-1] + (3, 3))
    for k, (i, j) in enumerate(order):
        A[..., i, j] = a6[..., k]
        A[..., j, i] = a6[..., k]
    return A


def pack6(A):
    """Pack symmetric tensors (..., 3, 3) into (..., 6) Voigt components: 11, 22, 33, 23, 13, 12."""
    return pack_sym(A, VOIGT)


def unpack6(a6):
    """Unpack (..., 6) Voigt components into symmetric (..., 3, 3) tensors."""
    return unpack_sym(a6, VOIGT)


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
def _rot(app, aqq, apq, arp, arq):
    """One Jacobi rotation zeroing apq; returns the new entries and (c, s)."""
    theta = (aqq - app) / (2.0 * apq)
    t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
    if theta < 0.0:
        t = -t
    c = 1.0 / np.sqrt(t * t + 1.0)
    s = t * c
    return app - t * apq, aqq + t * apq, c * arp - s * arq, s * arp + c * arq, c, s


@jit
def _rotcols(R, p, q, c, s):
    for k in range(3):
        rkp = R[k, p]
        rkq = R[k, q]
        R[k, p] = c * rkp - s * rkq
        R[k, q] = s * rkp + c * rkq


@jit
def _start_basis(a, R):
    """Eigenvector estimate from the trigonometric eigenvalues and cross products.

    Only a starting point for the Jacobi polish: where two eigenvalues are
    close it may be poor, never invalid (an orthonormal basis, else identity).
    """
    a00, a11, a22, a01, a02, a12 = a[0, 0], a[1, 1], a[2, 2], a[0, 1], a[0, 2], a[1, 2]
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)
    ok = False
    if p2 > 0.0:
        p = np.sqrt(p2 / 6.0)
        det = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
               + a02 * (a01 * a12 - b11 * a02))
        r = min(1.0, max(-1.0, det / (2.0 * p * p * p)))
        phi = np.arccos(r) / 3.0
        l1 = q + 2.0 * p * np.cos(phi)
        # eigenvector of l1: the longest cross product of two rows of (a - l1 I)
        r0 = (a00 - l1, a01, a02)
        r1 = (a01, a11 - l1, a12)
        r2 = (a02, a12, a22 - l1)
        best = 0.0
        v0 = v1 = v2 = 0.0
        for x, y in ((r0, r1), (r0, r2), (r1, r2)):
            c0 = x[1] * y[2] - x[2] * y[1]
            c1 = x[2] * y[0] - x[0] * y[2]
            c2 = x[0] * y[1] - x[1] * y[0]
            n = c0 * c0 + c1 * c1 + c2 * c2
            if n > best:
                best, v0, v1, v2 = n, c0, c1, c2
        if best > 1e-24 * p2 * p2:
            nrm = np.sqrt(best)
            v0, v1, v2 = v0 / nrm, v1 / nrm, v2 / nrm
            # any unit vector orthogonal to v, then the third by a cross product
            if abs(v0) < 0.9:
                u0, u1, u2 = 0.0, -v2, v1
            else:
                u0, u1, u2 = v2, 0.0, -v0
            nu = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            u0, u1, u2 = u0 / nu, u1 / nu, u2 / nu
            R[0, 0], R[1, 0], R[2, 0] = v0, v1, v2
            R[0, 1], R[1, 1], R[2, 1] = u0, u1, u2
            R[0, 2], R[1, 2], R[2, 2] = v1 * u2 - v2 * u1, v2 * u0 - v0 * u2, v0 * u1 - v1 * u0
            ok = True
    if not ok:
        for i in range(3):
            for j in range(3):
                R[i, j] = 1.0 if i == j else 0.0
    return ok


@jit
def eigh_point(a, lam, R, w):
    """Eigen-pairs of a symmetric 3x3 matrix: analytic start, Jacobi polish.

    The trigonometric eigenvalue and a cross product give the eigenvector of
    the largest eigenvalue; cyclic Jacobi rotations on ``R^T a R`` then
    converge to working precision. Jacobi makes it robust at repeated
    eigenvalues (``A = I/3`` gives the identity basis, a fully aligned ``A`` a
    valid orthonormal basis) and backward stable everywhere.

    Parameters
    ----------
    a : (3, 3) input, read only (only its upper triangle is used).
    lam : (3,) output eigenvalues, sorted descending.
    R : (3, 3) output, column ``R[:, k]`` is the eigenvector of ``lam[k]``.
    w : (3, 3) work array.
    """
    _start_basis(a, R)
    # w = R^T (a - q I) R, kept as its 6 unique entries. Shifting out the
    # isotropic part q = tr(a)/3 keeps the round-off of this product
    # proportional to the deviator, not to |a|: without it a nearly isotropic
    # A (eigen-gaps ~1e-7) got eigenvectors with noise ~eps|a|/gap, a rate
    # that is not smooth in A, and LSODA stalled from A = I/3 with pARD-RSC.
    q = (a[0, 0] + a[1, 1] + a[2, 2]) / 3.0
    s0 = a[0, 0] - q
    s1 = a[1, 1] - q
    s2 = a[2, 2] - q
    for j in range(3):
        w[0, j] = s0 * R[0, j] + a[0, 1] * R[1, j] + a[0, 2] * R[2, j]
        w[1, j] = a[0, 1] * R[0, j] + s1 * R[1, j] + a[1, 2] * R[2, j]
        w[2, j] = a[0, 2] * R[0, j] + a[1, 2] * R[1, j] + s2 * R[2, j]
    b00 = R[0, 0] * w[0, 0] + R[1, 0] * w[1, 0] + R[2, 0] * w[2, 0]
    b11 = R[0, 1] * w[0, 1] + R[1, 1] * w[1, 1] + R[2, 1] * w[2, 1]
    b22 = R[0, 2] * w[0, 2] + R[1, 2] * w[1, 2] + R[2, 2] * w[2, 2]
    b01 = R[0, 0] * w[0, 1] + R[1, 0] * w[1, 1] + R[2, 0] * w[2, 1]
    b02 = R[0, 0] * w[0, 2] + R[1, 0] * w[1, 2] + R[2, 0] * w[2, 2]
    b12 = R[0, 1] * w[0, 2] + R[1, 1] * w[1, 2] + R[2, 1] * w[2, 2]
    for _sweep in range(30):
        # converged when every off-diagonal entry is below a few ulp of the diagonal:
        # the backward error of the decomposition is then round-off
        tol = 1e-16 * (abs(b00) + abs(b11) + abs(b22))
        if abs(b01) <= tol and abs(b02) <= tol and abs(b12) <= tol:
            break
        if abs(b01) > tol:
            b00, b11, b02, b12, c, s = _rot(b00, b11, b01, b02, b12)
            _rotcols(R, 0, 1, c, s)
        b01 = 0.0
        if abs(b02) > tol:
            b00, b22, b01, b12, c, s = _rot(b00, b22, b02, b01, b12)
            _rotcols(R, 0, 2, c, s)
        b02 = 0.0
        if abs(b12) > tol:
            b11, b22, b01, b02, c, s = _rot(b11, b22, b12, b01, b02)
            _rotcols(R, 1, 2, c, s)
        b12 = 0.0
    lam[0] = b00 + q
    lam[1] = b11 + q
    lam[2] = b22 + q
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
                     "orientation tensor; project it with moldfiber.physics.tensors.project_realizable)")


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
