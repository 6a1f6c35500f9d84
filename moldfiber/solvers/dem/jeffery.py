"""Closed-form Jeffery solutions and their exact averages over an isotropic start.

Independent references for the tests (no time stepping): the shear orbit in
angles (Jeffery 1922), with ``phi = atan2(p_y, p_x)``, ``theta`` from z,

    tan phi = tan(kappa - G t r_e/(r_e^2 + 1)) / r_e,
    tan theta = C r_e / sqrt(r_e^2 sin^2 phi + cos^2 phi),

period ``T = 2 pi (r_e + 1/r_e)/G``; planar elongation ``u = (e x, -e y, 0)``:
``p ~ (p_x e^{xi e t}, p_y e^{-xi e t}, p_z)``, so ``tan phi = tan phi_0 e^{-2 xi e t}``.
Ensemble averages use a Gauss-Legendre (cos theta) x trapezoid (phi) product rule.

References
----------
Jeffery, Proc. R. Soc. A 102 (1922) 161, doi:10.1098/rspa.1922.0078.
"""

import numpy as np


def jeffery_period(rate, re):
    """Jeffery period ``2 pi (r_e + 1/r_e)/G`` in s for shear rate G (1/s)."""
    return 2.0 * np.pi * (re + 1.0 / re) / rate


def shear_orbit(p0, rate, re, t):
    """p(t) (len(t), N, 3) of fibers starting at p0 (N, 3) in shear ``u = (G y, 0, 0)``."""
    p0 = np.atleast_2d(np.asarray(p0, float))
    sgn = np.where(p0[:, 2] < 0, -1.0, 1.0)[:, None]
    q = p0 * sgn
    th0 = np.arccos(np.clip(q[:, 2], -1.0, 1.0))
    ph0 = np.arctan2(q[:, 1], q[:, 0])
    kappa = np.arctan2(re * np.sin(ph0), np.cos(ph0))
    C = np.tan(th0) * np.sqrt(re**2 * np.sin(ph0) ** 2 + np.cos(ph0) ** 2) / re
    t = np.atleast_1d(np.asarray(t, float))[:, None]
    psi = kappa[None, :] - rate * t * re / (re**2 + 1.0)
    ph = np.arctan2(np.sin(psi) / re, np.cos(psi))
    th = np.arctan2(C * re, np.sqrt(re**2 * np.sin(ph) ** 2 + np.cos(ph) ** 2))
    # fibers exactly along z (C = inf) stay there
    th = np.where(np.isfinite(C)[None, :], th, 0.0)
    out = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1)
    return out * sgn[None]


def elongation_orbit(p0, rate, xi, t):
    """p(t) (len(t), N, 3) in planar elongation ``u = (e x, -e y, 0)`` with shape factor xi."""
    p0 = np.atleast_2d(np.asarray(p0, float))
    t = np.atleast_1d(np.asarray(t, float))[:, None, None]
    g = np.exp(xi * rate * t)
    q = p0[None] * np.concatenate([g, 1.0 / g, np.ones_like(g)], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def sphere_quadrature(n_theta=48, n_phi=96):
    """Nodes (M, 3) and weights (M,) summing to 1 for averages over the unit sphere."""
    x, w = np.polynomial.legendre.leggauss(n_theta)
    ph = (np.arange(n_phi) + 0.5) * 2.0 * np.pi / n_phi
    ct = np.repeat(x, n_phi)
    st = np.sqrt(1.0 - ct**2)
    P = np.repeat(ph[None, :], n_theta, 0).ravel()
    nodes = np.stack([st * np.cos(P), st * np.sin(P), ct], axis=1)
    weights = np.repeat(w, n_phi) / (2.0 * n_phi)
    return nodes, weights


def isotropic_average(flow, rate, re, t, n_theta=48, n_phi=96):
    """Exact A(t) (len(t), 3, 3) of Jeffery fibers from an isotropic start.

    flow : "shear" (``u = (G y, 0, 0)``) or "elongation" (``u = (e x, -e y, 0)``)."""
    nodes, w = sphere_quadrature(n_theta, n_phi)
    xi = (re**2 - 1.0) / (re**2 + 1.0)
    if flow == "shear":
        P = shear_orbit(nodes, rate, re, t)
    elif flow == "elongation":
        P = elongation_orbit(nodes, rate, xi, t)
    else:
        raise ValueError(f"flow must be 'shear' or 'elongation', got {flow!r}")
    return np.einsum("m,tmi,tmj->tij", w, P, P)
