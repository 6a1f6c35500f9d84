"""Imposed flows and their boundaries: unbounded, Lees-Edwards shear, elongation between walls.

A flow object gives the constant velocity gradient ``L`` (1/s), the box at time
t (``lo``, ``size``, periodic flags, Lees-Edwards offset), the walls at time t
and a ``wrap`` that maps fibers back into the periodic box. Lengths in m.
"""

from dataclasses import dataclass, field

import numpy as np


def _check3(name, v):
    v = np.asarray(v, float)
    if v.shape != (3,) or np.any(~np.isfinite(v)) or np.any(v <= 0):
        raise ValueError(f"{name} must be three positive lengths in m, got {v!r}")
    return v


@dataclass(frozen=True, kw_only=True)
class Unbounded:
    """Any constant velocity gradient ``L`` (3, 3), 1/s, no boundaries (single-fiber tests)."""

    L: np.ndarray
    rate: float = field(init=False)

    def __post_init__(self):
        L = np.asarray(self.L, float)
        if L.shape != (3, 3):
            raise ValueError(f"Unbounded.L must be a (3, 3) velocity gradient, got shape {L.shape}")
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "rate", float(np.sqrt(2.0 * np.sum((0.5 * (L + L.T)) ** 2))))

    def box(self, t):
        return np.full(3, -1e30), np.full(3, 2e30), np.zeros(3, bool), 0.0

    def walls(self, t):
        return []

    def wrap(self, x, t):
        return x


@dataclass(frozen=True, kw_only=True)
class SimpleShear:
    """Simple shear ``u = (G y, 0, 0)`` in a periodic box with Lees-Edwards images in y.

    Attributes
    ----------
    rate : shear rate G, 1/s.
    size : (3,) box edges (Lx, Ly, Lz), m; the box is ``[0, L)`` in each direction.
    """

    rate: float
    size: tuple

    def __post_init__(self):
        if not self.rate > 0:
            raise ValueError(f"SimpleShear.rate must be > 0 (1/s), got {self.rate!r}")
        object.__setattr__(self, "size", tuple(_check3("SimpleShear.size", self.size)))

    @property
    def L(self):
        L = np.zeros((3, 3))
        L[0, 1] = self.rate
        return L

    def offset(self, t):
        """Lees-Edwards x-shift of the upper image, m."""
        Lx, Ly, _ = self.size
        return (self.rate * Ly * t) % Lx

    def box(self, t):
        return np.zeros(3), np.array(self.size), np.ones(3, bool), self.offset(t)

    def walls(self, t):
        return []

    def wrap(self, x, t):
        Lx, Ly, Lz = self.size
        x = x.copy()
        ny = np.floor(x[:, 1] / Ly)
        x[:, 1] -= ny * Ly
        x[:, 0] -= ny * self.offset(t)
        x[:, 0] -= np.floor(x[:, 0] / Lx) * Lx
        x[:, 2] -= np.floor(x[:, 2] / Lz) * Lz
        return x


@dataclass(frozen=True, kw_only=True)
class PlanarElongation:
    """Planar elongation ``u = (e x, -e y, 0)`` (seed eq. 38) between approaching walls.

    The box is centred at the origin in x and y: periodic in x with a length
    that stretches with the flow, ``Lx(t) = Lx0 exp(e t)`` (an image one box
    over moves at ``e Lx``, consistent with the flow); walls at
    ``y = +-h(t)/2`` move towards each other at ``|v_w| = max(e h/2, v_min)``
    (seed eq. 39 with its lower limit on the wall speed), walls at ``z = 0``
    and ``z = Lz`` (xy-planes) stay.

    Attributes
    ----------
    rate : elongation rate e, 1/s.
    size : (3,) initial (Lx0, h0, Lz), m; h0 includes the clearance to the walls.
    v_wall_min : lower limit of the wall speed, m/s; None: ``0.5 e h0 exp(-3)``,
        i.e. it takes over after a Hencky strain of 3 (beyond the seed's studies).
    """

    rate: float
    size: tuple
    v_wall_min: float | None = None

    def __post_init__(self):
        if not self.rate > 0:
            raise ValueError(f"PlanarElongation.rate must be > 0 (1/s), got {self.rate!r}")
        object.__setattr__(self, "size", tuple(_check3("PlanarElongation.size", self.size)))
        if self.v_wall_min is not None and not self.v_wall_min > 0:
            raise ValueError(f"PlanarElongation.v_wall_min must be > 0 (m/s) or None, got {self.v_wall_min!r}")

    @property
    def L(self):
        return np.diag([self.rate, -self.rate, 0.0])

    @property
    def vmin(self):
        return self.v_wall_min if self.v_wall_min is not None else 0.5 * self.rate * self.size[1] * np.exp(-3.0)

    def gap(self, t):
        """Wall distance h(t), m: exponential until the speed limit, then linear."""
        e, h0, vmin = self.rate, self.size[1], self.vmin
        t_s = max(np.log(0.5 * e * h0 / vmin) / e, 0.0)
        if t <= t_s:
            return h0 * np.exp(-e * t)
        return max(h0 * np.exp(-e * t_s) - 2.0 * vmin * (t - t_s), 0.0)

    def wall_speed(self, t):
        return max(0.5 * self.rate * self.gap(t), self.vmin)

    def box(self, t):
        Lx0, _, Lz = self.size
        Lx = Lx0 * np.exp(self.rate * t)
        h = self.gap(t)
        return (np.array([-0.5 * Lx, -0.5 * h, 0.0]), np.array([Lx, h, Lz]),
                np.array([True, False, False]), 0.0)

    def walls(self, t):
        """[(normal into the fluid, point, velocity)] of the four walls, SI."""
        h, v, Lz = self.gap(t), self.wall_speed(t), self.size[2]
        return [(np.array([0.0, 1.0, 0.0]), np.array([0.0, -0.5 * h, 0.0]), np.array([0.0, v, 0.0])),
                (np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.5 * h, 0.0]), np.array([0.0, -v, 0.0])),
                (np.array([0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3)),
                (np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, Lz]), np.zeros(3))]

    def wrap(self, x, t):
        Lx = self.size[0] * np.exp(self.rate * t)
        x = x.copy()
        x[:, 0] -= np.floor(x[:, 0] / Lx + 0.5) * Lx
        return x


FLOWS = {"shear": SimpleShear, "elongation": PlanarElongation}
