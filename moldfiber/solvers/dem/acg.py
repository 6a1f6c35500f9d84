"""Random fiber directions with an exact orientation tensor.

An angular central Gaussian ``p = M z/|M z|`` (z standard normal) whose matrix
M is corrected by a fixed-point iteration until the sample's ``mean(p p)``
equals the target to round-off (not only in expectation). Used by the RVE
generators of :mod:`moldfiber.solvers.dem.rve`, :mod:`~moldfiber.solvers.dem.layers`
and :mod:`~moldfiber.solvers.dem.correlated`.

References
----------
Tyler, Ann. Stat. 15 (1987) 234 (ACG).
"""

import logging

import numpy as np

log = logging.getLogger(__name__)


def _sqrtm_sym(A, inverse=False):
    lam, R = np.linalg.eigh(0.5 * (A + A.T))
    lam = np.maximum(lam, 1e-14)
    return (R * (lam ** (-0.5 if inverse else 0.5))) @ R.T


def sample_orientations(A, n, rng, *, tol=1e-12, max_iter=200):
    """n unit vectors (n, 3) whose ``mean(p p)`` equals the orientation tensor A (3, 3).

    A must be symmetric with unit trace and eigenvalues >= 0; eigenvalues 0
    give vectors with no component along that direction."""
    A = np.asarray(A, float)
    if A.shape != (3, 3) or not np.allclose(A, A.T, atol=1e-10) or abs(np.trace(A) - 1) > 1e-8:
        raise ValueError(f"target orientation tensor A must be symmetric 3x3 with trace 1, got {A.tolist()}")
    if np.linalg.eigvalsh(A).min() < -1e-12:
        raise ValueError(f"target orientation tensor A must be positive semi-definite, got {A.tolist()}")
    if n < 3:
        raise ValueError(f"need at least 3 fibers to match an orientation tensor, got n = {n}")
    return acg_match(rng.normal(size=(n, 3)), A, tol=tol, max_iter=max_iter, what="orientation sampling")


def acg_match(z, A, *, tol=1e-12, max_iter=200, what="orientation sampling"):
    """Unit vectors ``p = M z / |M z|`` (n, 3) of the normal vectors z (n, 3), with M iterated
    (``M <- A^1/2 B^-1/2 M``, B the current ``mean(p p)``) until ``mean(p p) = A`` to ``tol``."""
    n = z.shape[0]
    M = At = _sqrtm_sym(A)
    for _ in range(max_iter):
        q = z @ M.T
        p = q / np.linalg.norm(q, axis=1, keepdims=True)
        B = p.T @ p / n
        if np.abs(B - A).max() < tol:
            break
        M = At @ _sqrtm_sym(B, inverse=True) @ M
    else:
        log.warning("%s stopped at |A - target| = %.2e", what, np.abs(B - A).max())
    return p
