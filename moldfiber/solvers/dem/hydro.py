"""Hydrodynamics of one rigid cylindrical fiber in a linear ambient flow (inertia-free).

Resistance form (no inertia): with ``U' = xdot - u_inf(x)`` and
``Omega' = omega - Omega_J`` the disturbance velocities,

    F_H = -(zeta_par p p + zeta_perp (I - p p)) U'
    T_H = -(zeta_rot (I - p p) + zeta_spin p p) Omega'

and ``Omega_J = p x pdot_J + (p . w/2) p`` is the angular velocity of Jeffery's
solution, ``pdot_J = W p + xi (D p - (p.D p) p)`` with the shape factor of the
effective aspect ratio. An isolated fiber therefore follows Jeffery exactly
(a chain of locally-dragged segments would give xi = 1 and never tumble);
interaction forces and torques drive ``U'`` and ``Omega'``.

Drag coefficients of a cylinder of length l and aspect ratio r = l/d
(Tirado & Garcia de la Torre 1979, 1980):
``zeta_par = 2 pi mu l/(ln r - 0.207)``, ``zeta_perp = 4 pi mu l/(ln r + 0.839)``,
``zeta_rot = pi mu l^3/(3 (ln r - 0.662))``; spin ``zeta_spin = pi mu d^2 l``.

References
----------
Jeffery, Proc. R. Soc. A 102 (1922) 161, doi:10.1098/rspa.1922.0078.
Tirado, Garcia de la Torre, J. Chem. Phys. 71 (1979) 2581, doi:10.1063/1.438613.
Tirado, Garcia de la Torre, J. Chem. Phys. 73 (1980) 1986, doi:10.1063/1.440288.
"""

import numpy as np
from scipy.linalg import expm


def drag_coefficients(fiber, viscosity):
    """(zeta_par, zeta_perp, zeta_rot, zeta_spin) of one fiber: N s/m, N s/m, N m s, N m s."""
    if not viscosity > 0:
        raise ValueError(f"viscosity must be > 0 (Pa s), got {viscosity!r}")
    mu, l, d = float(viscosity), fiber.length, fiber.diameter
    lr = np.log(l / d)
    # the end corrections make the fits blow up below r ~ 2; floor the log term
    zpar = 2.0 * np.pi * mu * l / max(lr - 0.207, 0.3)
    zperp = 4.0 * np.pi * mu * l / (lr + 0.839)
    zrot = np.pi * mu * l**3 / (3.0 * max(lr - 0.662, 0.3))
    zspin = np.pi * mu * d * d * l
    return zpar, zperp, zrot, zspin


def split_gradient(L):
    """(D, W, w) of a velocity gradient ``L[i, j] = du_i/dx_j``; w is the vorticity vector, 1/s."""
    L = np.asarray(L, dtype=float)
    if L.shape != (3, 3):
        raise ValueError(f"velocity gradient L must have shape (3, 3), got {L.shape}")
    D = 0.5 * (L + L.T)
    W = 0.5 * (L - L.T)
    w = np.array([L[2, 1] - L[1, 2], L[0, 2] - L[2, 0], L[1, 0] - L[0, 1]])
    return D, W, w


def jeffery_pdot(p, L, xi):
    """Jeffery's ``pdot = W p + xi (D p - (p.D p) p)`` for (N, 3) unit vectors p, 1/s."""
    D, W, _ = split_gradient(L)
    Dp = p @ D.T
    return p @ W.T + xi * (Dp - np.einsum("ni,ni->n", p, Dp)[:, None] * p)


def jeffery_omega(p, L, xi):
    """Angular velocity (N, 3) of Jeffery's solution incl. the spin about p, rad/s."""
    _, _, w = split_gradient(L)
    return np.cross(p, jeffery_pdot(p, L, xi)) + 0.5 * (p @ w)[:, None] * p


def propagator(L, xi, dt):
    """``(E_x, E_p)``: exact maps over dt of a fluid point (``expm(L dt)``) and of
    Jeffery's direction before normalisation (``expm((W + xi D) dt)``)."""
    D, W, _ = split_gradient(L)
    return expm(np.asarray(L, float) * dt), expm((W + xi * D) * dt)
