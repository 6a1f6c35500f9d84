"""Closed-form pressure-driven flows: the references of the Stokes tests.

All in SI units. A slot is the gap between two parallel walls ``z = +-b``
(unbounded in width); a duct is a rectangle ``W x H`` with no-slip on all four
walls. ``G = -dp/dx > 0`` is the pressure gradient driving the flow.

References
----------
Bird, Armstrong, Hassager, "Dynamics of Polymeric Liquids" vol. 1, 2nd ed., Wiley 1987,
ch. 4 (power-law slit flow).
White, "Viscous Fluid Flow", 3rd ed., McGraw-Hill 2006, eq. 3-48 (rectangular duct series).
"""

import numpy as np

__all__ = ["slot_velocity", "slot_flow_per_width", "slot_pressure_gradient", "duct_flow_rate",
           "duct_pressure_drop"]


def slot_velocity(z, *, G, b, m, n=1.0):
    """Velocity (m/s) at ``z`` (m) of a power-law melt (``eta = m gamma^(n-1)``; n = 1: mu = m) in a slot.

    ``u(z) = n/(n+1) (G/m)^(1/n) (b^(1+1/n) - |z|^(1+1/n))``.
    """
    s = 1.0 + 1.0 / n
    return n / (n + 1.0) * (G / m) ** (1.0 / n) * (b ** s - np.abs(np.asarray(z, dtype=float)) ** s)


def slot_flow_per_width(*, G, b, m, n=1.0):
    """Flow per unit width (m^2/s) through the full gap ``2 b``: ``2n/(2n+1) (G/m)^(1/n) b^(2+1/n)``."""
    return 2.0 * n / (2.0 * n + 1.0) * (G / m) ** (1.0 / n) * b ** (2.0 + 1.0 / n)


def slot_pressure_gradient(q, *, b, m, n=1.0):
    """Pressure gradient (Pa/m) that drives the flow per width ``q`` (m^2/s); inverse of the above."""
    return m * (q * (2.0 * n + 1.0) / (2.0 * n * b ** (2.0 + 1.0 / n))) ** n


def duct_flow_rate(*, G, W, H, mu, terms=200):
    """Flow rate (m^3/s) of a Newtonian melt through a ``W x H`` rectangular duct (H the smaller side).

    ``Q = G W H^3 / (12 mu) [1 - 192 H / (pi^5 W) sum_{k odd} tanh(k pi W / (2 H)) / k^5]``.
    """
    k = np.arange(1, 2 * terms, 2, dtype=float)
    s = np.sum(np.tanh(k * np.pi * W / (2.0 * H)) / k ** 5)
    return G * W * H ** 3 / (12.0 * mu) * (1.0 - 192.0 * H / (np.pi ** 5 * W) * s)


def duct_pressure_drop(Q, *, length, W, H, mu, side_walls=True):
    """Pressure drop (Pa) over ``length`` (m) at flow rate ``Q`` (m^3/s).

    Without side walls (slip there) the duct is a slot of width ``W``: ``12 mu Q L / (W H^3)``.
    """
    if side_walls:
        return Q / duct_flow_rate(G=1.0, W=W, H=H, mu=mu) * length
    return 12.0 * mu * Q * length / (W * H ** 3)
