"""Symmetric 3x3 helpers: the six-component orders, packing, robust eigen-decomposition.

Validation and realizability: :mod:`moldfiber.physics.realizability`.

Floor 1 of the design: numpy and numba only. Point kernels (``*_point``)
take preallocated arrays and allocate nothing, so that field loops over
millions of points stay allocation-free.
"""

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
