"""Locally aligned random fiber directions with an exact orientation tensor.

The angular central Gaussian of :func:`moldfiber.solvers.dem.acg.sample_orientations`
applied to a smooth Gaussian random vector field instead of independent normal
vectors: neighbours point alike, the one-fiber distribution is unchanged.
The starting directions of :mod:`moldfiber.solvers.dem.grow`.

References
----------
Tyler, Ann. Stat. 15 (1987) 234 (ACG); Shinozuka, Deodatis, Appl. Mech. Rev. 44
(1991) 191 (random fields as sums of random Fourier modes).
"""

import numpy as np

from moldfiber.solvers.dem.acg import acg_match


def correlated_orientations(A, x, size, periodic, xi, beta, rng, n_modes=64, tol=1e-12, max_iter=200):
    """Unit directions (N, 3) at centres x (N, 3) with ``mean(p p) = A`` to round-off, locally
    aligned over the correlation length ``xi`` (m): the angular central Gaussian
    ``p = M z / |M z|`` of :func:`~moldfiber.solvers.dem.acg.sample_orientations` with
    ``z = sqrt(1 - beta^2) g(x) + beta e``, g a smooth Gaussian random vector field (a sum of
    ``n_modes`` random Fourier modes of the covariance ``exp(-r^2 / (2 xi^2))``, wave numbers
    rounded to the period in periodic directions) and e independent normal noise. Every z is
    standard normal, so the one-fiber distribution is the ACG of the uncorrelated sampler;
    neighbours within ``xi`` point alike (``beta`` sets the scatter between them)."""
    n = len(x)
    k = rng.normal(size=(3, n_modes, 3)) / xi
    for d in range(3):
        if periodic[d]:
            k[:, :, d] = np.round(k[:, :, d] * size[d] / (2.0 * np.pi)) * (2.0 * np.pi / size[d])
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(3, n_modes))
    g = np.stack([np.sqrt(2.0 / n_modes) * np.cos(x @ k[c].T + phase[c]).sum(axis=1) for c in range(3)], axis=1)
    z = np.sqrt(1.0 - beta**2) * g + beta * rng.normal(size=(n, 3))
    return acg_match(z, A, tol=tol, max_iter=max_iter, what="correlated orientations")
