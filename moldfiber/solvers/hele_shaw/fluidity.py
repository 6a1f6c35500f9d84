"""Generalized Hele-Shaw flow: gap integrals of the viscosity law, fluidity, pressure.

Across the gap the shear stress is linear, ``tau(z) = |z| G`` with
``G = |grad p|`` (Pa/m), so every gap-wise quantity follows from the law's
inverse ``gamma_dot(tau)`` and two stress integrals

    I1(t) = int_0^t gamma_dot(s) ds,    I2(t) = int_0^t s gamma_dot(s) ds,

(Pa/s and Pa^2/s): fluidity ``S = 2 I2(b G) / G^3`` (m^3/(Pa s)), velocity
``|u(z)| = (I1(b G) - I1(|z| G)) / G`` (m/s). The integrals are tabulated once
per material on a log grid of stress and interpolated log-log, which is exact
for Newtonian and power-law fluids (straight lines there) and accurate to
~1e-6 for Cross-WLF.

References
----------
Hieber, Shen, "A finite-element/finite-difference simulation of the
injection-molding filling process", J. Non-Newton. Fluid Mech. 7 (1980) 1-32,
doi:10.1016/0377-0257(80)85012-9.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["StressIntegrals", "stress_integrals", "fluidity", "fluidity_exponent",
           "element_matrices", "PatternAssembler"]

_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)


def _loglog(x, xg, yg, slope_lo, slope_hi):
    """Interpolate log y against log x on a grid; extrapolate with the end slopes."""
    lx = np.log(np.maximum(x, 1e-300))
    out = np.interp(lx, xg, yg)
    lo, hi = lx < xg[0], lx > xg[-1]
    out = np.where(lo, yg[0] + slope_lo * (lx - xg[0]), out)
    out = np.where(hi, yg[-1] + slope_hi * (lx - xg[-1]), out)
    return np.where(x > 0, np.exp(out), 0.0)


@dataclass(frozen=True, kw_only=True)
class StressIntegrals:
    """Tabulated ``gamma_dot(tau)``, ``I1(tau)``, ``I2(tau)`` of one viscosity law (log-log grid)."""

    log_tau: np.ndarray
    log_gamma: np.ndarray
    log_i1: np.ndarray
    log_i2: np.ndarray
    log_i3: np.ndarray
    slopes: tuple  # ((lo, hi) of gamma, I1, I2, I3)

    def gamma(self, tau):
        """Shear rate, 1/s, at shear stress ``tau`` (Pa)."""
        return _loglog(tau, self.log_tau, self.log_gamma, *self.slopes[0])

    def i1(self, tau):
        """``int_0^tau gamma_dot ds``, Pa/s."""
        return _loglog(tau, self.log_tau, self.log_i1, *self.slopes[1])

    def i2(self, tau):
        """``int_0^tau s gamma_dot ds``, Pa^2/s."""
        return _loglog(tau, self.log_tau, self.log_i2, *self.slopes[2])

    def i3(self, tau):
        """``int_0^tau s^2 gamma_dot ds``, Pa^3/s (the tube's integral)."""
        return _loglog(tau, self.log_tau, self.log_i3, *self.slopes[3])


def stress_integrals(shear_rate, *, tau_min=1e-3, tau_max=1e10, per_decade=100) -> StressIntegrals:
    """Tabulate the stress integrals of a law given by its inverse ``shear_rate(tau)``.

    Parameters
    ----------
    shear_rate : callable
        ``tau (Pa) -> gamma_dot (1/s)``, vectorized, e.g. ``Viscosity.shear_rate``.
    tau_min, tau_max : float
        Stress range of the table, Pa (log-log extrapolation outside).
    per_decade : int
        Grid points per decade of stress.
    """
    n = int(round(per_decade * np.log10(tau_max / tau_min))) + 1
    tau = np.geomspace(tau_min, tau_max, n)
    g = shear_rate(tau)
    if np.any(~np.isfinite(g)) or np.any(g <= 0):
        raise ValueError("viscosity law gives a non-positive or non-finite shear rate in the stress table")
    a0 = np.log(g[1] / g[0]) / np.log(tau[1] / tau[0])  # local power at the low end
    i1_0 = g[0] * tau[0] / (a0 + 1.0)
    i2_0 = g[0] * tau[0] ** 2 / (a0 + 2.0)
    i3_0 = g[0] * tau[0] ** 3 / (a0 + 3.0)
    lo, hi = tau[:-1], tau[1:]
    s = 0.5 * (hi - lo)[:, None] * _GL_X[None, :] + 0.5 * (hi + lo)[:, None]
    gs = shear_rate(s.ravel()).reshape(s.shape)
    w = 0.5 * (hi - lo)[:, None] * _GL_W[None, :]
    i1 = np.concatenate([[i1_0], i1_0 + np.cumsum(np.sum(w * gs, 1))])
    i2 = np.concatenate([[i2_0], i2_0 + np.cumsum(np.sum(w * s * gs, 1))])
    i3 = np.concatenate([[i3_0], i3_0 + np.cumsum(np.sum(w * s * s * gs, 1))])
    lt = np.log(tau)
    logs = [np.log(g), np.log(i1), np.log(i2), np.log(i3)]
    slopes = tuple(((y[1] - y[0]) / (lt[1] - lt[0]), (y[-1] - y[-2]) / (lt[-1] - lt[-2])) for y in logs)
    return StressIntegrals(log_tau=lt, log_gamma=logs[0], log_i1=logs[1], log_i2=logs[2], log_i3=logs[3],
                           slopes=slopes)


def fluidity(G, b, tab: StressIntegrals):
    """Gap fluidity ``S = int_{-b}^{b} z^2/eta dz = 2 I2(b G) / G^3`` (m^3/(Pa s)).

    Parameters
    ----------
    G : array_like
        Pressure-gradient magnitude, Pa/m (``> 0``; floor it before calling).
    b : array_like
        Half gap, m.
    """
    G = np.asarray(G, dtype=float)
    return 2.0 * tab.i2(b * G) / G**3


def fluidity_exponent(G, b, tab: StressIntegrals):
    """``d ln S / d ln G = (b G)^2 gamma_dot(b G) / I2(b G) - 3`` (0 Newtonian, 1/n - 1 power law).

    The Picard update ``S <- S^(1-w) S(G)^w`` with ``w = 1 / (1 + beta)``
    removes the first-order error of the fixed point (exact in one step for a
    power law under a prescribed flow rate).
    """
    tau = b * np.asarray(G, dtype=float)
    return tau**2 * tab.gamma(tau) / tab.i2(tau) - 3.0


def element_matrices(geom):
    """Unit-fluidity P1 stiffness per triangle and the basis gradients, in each triangle's plane.

    Parameters
    ----------
    geom : moldfiber.solvers.surface.SurfaceGeometry

    Returns
    -------
    K0 : ndarray, shape (n_elements, 3, 3)
        ``int_e grad phi_i . grad phi_j dA`` (dimensionless).
    grads : ndarray, shape (n_elements, 3, 3)
        Gradient of each local basis function (tangent to the triangle, global frame), 1/m.
    """
    grads = geom.grad
    K0 = np.einsum("eia,eja->eij", grads, grads) * geom.area[:, None, None]
    return K0, grads


class PatternAssembler:
    """Global matrix ``sum_e s_e K0_e`` without re-assembly: fixed CSR pattern, data by bincount.

    Parameters
    ----------
    t : ndarray of int, shape (3, n_elements)
        Triangle connectivity.
    K0 : ndarray, shape (n_elements, 3, 3)
        Element matrices scaled per call.
    n : int, optional
        Number of nodes (default: the largest node index + 1).
    """

    def __init__(self, t, K0, n=None):
        n = int(t.max()) + 1 if n is None else int(n)
        rows = np.repeat(t.T, 3, axis=1).ravel()
        cols = np.tile(t.T, (1, 3)).ravel()
        key = rows.astype(np.int64) * n + cols
        ukey, self._inv = np.unique(key, return_inverse=True)
        r, c = ukey // n, ukey % n
        self._k0 = K0.reshape(-1, 9)
        indptr = np.concatenate([[0], np.cumsum(np.bincount(r, minlength=n))])
        self._pattern = (c.astype(np.int32), indptr.astype(np.int32), (n, n))
        self.nnz = ukey.size

    def matrix(self, s_e) -> sp.csr_matrix:
        """CSR matrix ``sum_e s_e K0_e`` (units of ``s_e``)."""
        data = np.bincount(self._inv, weights=(self._k0 * s_e[:, None]).ravel(), minlength=self.nnz)
        idx, ptr, shape = self._pattern
        return sp.csr_matrix((data, idx, ptr), shape=shape)
