"""Parameters of the DEM micro-model as frozen, keyword-only dataclasses (SI units).

One source of defaults. ``None`` for the contact stiffness or the stick
resistance means "scaled from the problem" (see :func:`resolved`), so that a
case at 1 1/s and one at 100 1/s see the same dimensionless contact law.

References
----------
Cox, J. Fluid Mech. 45 (1971) 625, doi:10.1017/S0022112071000259 (effective aspect ratio).
Zhang, Smith, Jack, Nixon-Pearson, Tucker, Compos. A 42 (2011) 1397 (bead-chain r_e, fitted).
Lindstrom, Uesaka, Phys. Fluids 19 (2007) 113307, doi:10.1063/1.2778937 (interaction regimes).
"""

from dataclasses import dataclass, replace

import numpy as np


def _aspect_geometric(r):
    return r


def _aspect_cox(r):
    # Cox (1971) slender-body result for a blunt-ended cylinder, widely used for fibers
    return 1.24 * r / np.sqrt(np.log(r))


def _aspect_zhang(r):
    # Zhang et al. (2011): fit to bead-chain fibers (valid for r in about 5..100)
    return 3.5e-5 * r**3 - 4.67e-3 * r**2 + 0.764 * r + 0.404


#: effective (Jeffery) aspect ratio r_e as a function of the geometric aspect ratio l/d
ASPECT_MODELS = {"geometric": _aspect_geometric, "cox": _aspect_cox, "zhang": _aspect_zhang}


def _positive(name, value, *, allow_zero=False):
    v = float(value)
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        want = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {want}, got {value!r}")
    return v


@dataclass(frozen=True, kw_only=True)
class FiberSpec:
    """Geometry of the (identical) fibers."""

    #: Fiber length l, m.
    length: float = 2.5e-4
    #: Fiber diameter d, m.
    diameter: float = 1.0e-5
    #: Name in :data:`ASPECT_MODELS` giving the effective aspect ratio r_e of the Jeffery shape
    #: factor ``xi = (r_e^2 - 1)/(r_e^2 + 1)``; ``"cox"``: a cylinder rotates like an ellipsoid
    #: of r_e = 1.24 r / sqrt(ln r).
    aspect_model: str = "cox"
    #: Segments per fiber, - (1: a rigid fiber). Several segments make a chain joined by
    #: ball-and-socket joints with a bending stiffness (seed eqs. 33-35,
    #: :mod:`moldfiber.solvers.dem.chains`); each segment must be longer than 2 d.
    n_segments: int = 1
    #: Young's modulus E of the fiber, Pa, required for chains: the joints carry the bending
    #: moment ``M = (E I / l_s) theta`` (I = pi d^4/64, l_s = l/n_segments, theta the angle
    #: between neighbouring segments).
    youngs_modulus: float | None = None

    def __post_init__(self):
        _positive("FiberSpec.length", self.length)
        _positive("FiberSpec.diameter", self.diameter)
        if self.length <= self.diameter:
            raise ValueError(f"FiberSpec.length ({self.length} m) must exceed the diameter ({self.diameter} m)")
        if self.aspect_model not in ASPECT_MODELS:
            raise ValueError(f"FiberSpec.aspect_model {self.aspect_model!r} unknown; valid: {sorted(ASPECT_MODELS)}")
        if int(self.n_segments) != self.n_segments or self.n_segments < 1:
            raise ValueError(f"FiberSpec.n_segments must be an integer >= 1, got {self.n_segments!r}")
        if self.n_segments > 1:
            if self.length / self.n_segments <= 2.0 * self.diameter:
                raise ValueError(f"FiberSpec.n_segments = {self.n_segments}: segments of "
                                 f"{self.length / self.n_segments:.3g} m must be longer than 2 d = {2 * self.diameter:.3g} m")
            if self.youngs_modulus is None:
                raise ValueError("FiberSpec.youngs_modulus (Pa) is required when n_segments > 1 (bending stiffness)")
        if self.youngs_modulus is not None:
            _positive("FiberSpec.youngs_modulus", self.youngs_modulus)

    @property
    def aspect_ratio(self) -> float:
        """Geometric aspect ratio l/d, -."""
        return self.length / self.diameter

    @property
    def effective_aspect_ratio(self) -> float:
        """r_e of :attr:`aspect_model`, -."""
        return float(ASPECT_MODELS[self.aspect_model](self.aspect_ratio))

    @property
    def xi(self) -> float:
        """Jeffery shape factor of r_e, -."""
        re = self.effective_aspect_ratio
        return (re * re - 1.0) / (re * re + 1.0)

    @property
    def segment_length(self) -> float:
        """l_s = l / n_segments, m."""
        return self.length / self.n_segments

    @property
    def bending_stiffness(self) -> float:
        """Joint stiffness k_b = E I / l_s, N m (0 for a rigid single-segment fiber)."""
        if self.n_segments == 1 or self.youngs_modulus is None:
            return 0.0
        return self.youngs_modulus * np.pi * self.diameter**4 / 64.0 / self.segment_length

    @property
    def volume(self) -> float:
        """Volume of one fiber (cylinder), m^3."""
        return np.pi * 0.25 * self.diameter**2 * self.length


@dataclass(frozen=True, kw_only=True)
class InteractionParams:
    """The regime law of seed eq. 36 for fiber-fiber and fiber-wall pairs.

    With ``h`` the surface gap at the closest points of two segments:

    * ``delta_sur < h < delta_lub``: normal lubrication resistance
      ``c(h) = 6 pi mu a^2 / sin(theta) * (1/h - 1/delta_lub)`` (crossed cylinders of
      radius a at angle theta, shifted to vanish at the cut-off; Yamane et al. 1994,
      Lindstrom & Uesaka 2007); fiber-wall: sphere-plane ``6 pi mu a^2 (1/h - 1/delta_lub)``.
    * ``|h| < delta_sur`` (transitional, asperities touch): the resistance is frozen
      at ``c(delta_sur)``, a normal spring ``k_n (delta_sur - h)`` acts and the
      friction weight rises linearly from 0 at ``h = delta_sur`` to 1 at ``h = -delta_sur``.
    * ``h < -delta_sur`` (mechanical contact): spring plus full Coulomb friction
      ``|F_t| <= friction * F_n`` (stick regularised by a tangential resistance).
    """

    #: Lubrication cut-off gap, m (None: 0.5 d).
    delta_lub: float | None = None
    #: Surface roughness, m (None: 0.01 d).
    delta_sur: float | None = None
    #: Fiber-fiber Coulomb coefficient, -.
    friction: float = 0.3
    #: Fiber-wall Coulomb coefficient, - (0: the seed's frictionless walls).
    wall_friction: float = 0.0
    #: Normal contact stiffness k_n, N/m; None: ``8000 (l/d) mu l rate``, so that typical
    #: hydrodynamic forces ``mu l^2 rate`` compress a contact by about 0.00013 d, and dense aligned
    #: or random networks stay free of overlaps deeper than a small fraction of d
    #: (``benchmarks/dem_overlaps.py`` checks it by brute force over all pairs).
    contact_stiffness: float | None = None
    #: Tangential resistance while sticking, N s/m; None: 100 x the perpendicular drag
    #: coefficient of one fiber.
    stick_resistance: float | None = None
    #: Floor of sin(theta) for near-parallel pairs, -; pairs below it get contacts at both ends of
    #: their overlap and a weighted one at their closest points
    #: (:func:`~moldfiber.solvers.dem.contacts.pair_contacts`).
    min_sin_angle: float = 0.1
    #: Verlet skin, m (None: 2 d): pairs are searched within ``delta_lub + skin`` and the list is
    #: rebuilt when a bound on the relative motion of two listed segments exceeds the skin.
    skin: float | None = None
    #: False switches all fiber-fiber and fiber-wall forces off (dilute tests).
    enabled: bool = True

    def __post_init__(self):
        for name in ("delta_lub", "delta_sur", "contact_stiffness", "stick_resistance", "skin"):
            v = getattr(self, name)
            if v is not None:
                _positive(f"InteractionParams.{name}", v)
        _positive("InteractionParams.friction", self.friction, allow_zero=True)
        _positive("InteractionParams.wall_friction", self.wall_friction, allow_zero=True)
        if not 0.0 < self.min_sin_angle <= 1.0:
            raise ValueError(f"InteractionParams.min_sin_angle must be in (0, 1], got {self.min_sin_angle}")
        if self.delta_lub is not None and self.delta_sur is not None and self.delta_sur >= self.delta_lub:
            raise ValueError(f"InteractionParams.delta_sur ({self.delta_sur} m) must be below "
                             f"delta_lub ({self.delta_lub} m)")

    def resolved(self, fiber: FiberSpec, viscosity: float, rate: float) -> "InteractionParams":
        """A copy with every ``None`` replaced by its scaled default."""
        from moldfiber.solvers.dem.hydro import drag_coefficients

        d, l = fiber.diameter, fiber.length
        rate = abs(rate) if rate else 1.0
        kn = self.contact_stiffness
        if kn is None:
            kn = 8000.0 * (l / d) * viscosity * l * rate
        cs = self.stick_resistance
        if cs is None:
            cs = 100.0 * drag_coefficients(fiber, viscosity)[1]
        out = replace(self, delta_lub=self.delta_lub if self.delta_lub is not None else 0.5 * d,
                      delta_sur=self.delta_sur if self.delta_sur is not None else 0.01 * d,
                      contact_stiffness=kn, stick_resistance=cs,
                      skin=self.skin if self.skin is not None else 2.0 * d)
        if out.delta_sur >= out.delta_lub:
            raise ValueError(f"InteractionParams.delta_sur ({out.delta_sur} m) must be below "
                             f"delta_lub ({out.delta_lub} m)")
        return out
