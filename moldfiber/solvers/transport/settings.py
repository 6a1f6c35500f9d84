"""The numerical settings of the orientation transport, one frozen keyword-only record."""

from collections.abc import Mapping
from dataclasses import dataclass, fields

__all__ = ["TransportSettings", "COUPLINGS", "SCHEMES"]

#: Couplings of advection and kinetics (see :mod:`moldfiber.solvers.transport.orientation`).
COUPLINGS = ("implicit", "split")
#: Advection schemes of the split coupling.
SCHEMES = ("implicit", "explicit")


@dataclass(frozen=True, kw_only=True)
class TransportSettings:
    """Numerical settings of :class:`~moldfiber.solvers.transport.orientation.OrientationTransport`.

    Build one with keywords, or with :meth:`of` from a mapping of the same keys
    (an unknown key is a ``ValueError`` naming it).
    """

    #: ``"implicit"`` (coupled backward-Euler SUPG, :mod:`.coupled`) or ``"split"`` (Strang splitting).
    coupling: str = "implicit"
    #: Largest change of A (dimensionless) per Gauss-Seidel update at convergence (implicit coupling).
    #: The stopping error accumulates along streamlines, at most about ``tol`` per node (less where
    #: the kinetics relax it).
    tol: float = 1e-4
    #: Relative change of L (max norm, dimensionless) below which a node-layer's rate is reused
    #: (implicit coupling).
    l_tol: float = 1e-2
    #: Gauss-Seidel sweeps per step at most (implicit coupling).
    max_sweeps: int = 30
    #: Newton iterations per local solve at most (implicit coupling).
    max_newton: int = 12
    #: Solves of one node-layer per step at most, after which it keeps its last value (implicit coupling).
    max_visits: int = 8
    #: Lump the SUPG source coupling of elements with a large strain per transit time (implicit coupling).
    stiff_lumping: bool = True
    #: Relative tolerance (dimensionless) of the kinetics integrator (split coupling).
    rtol: float = 1e-6
    #: Absolute tolerance of the kinetics integrator, in units of A (dimensionless; split coupling).
    atol: float = 1e-8
    #: Change of A (dimensionless) over a step below which a node-layer takes one Euler step
    #: instead of the integrator (split coupling).
    steady_tol: float = 1e-8
    #: Courant number (dimensionless) of the explicit advection sub-steps (split coupling).
    cfl: float = 0.5
    #: Eigenvalues of A below ``-realizability_tol`` (dimensionless) are projected back to realizable.
    realizability_tol: float = 1e-10
    #: Advection of the split coupling: ``"implicit"`` (theta-scheme) or ``"explicit"`` (SSP-RK3).
    scheme: str = "implicit"
    #: Implicitness of the theta-scheme advection (dimensionless, 1: backward Euler; split coupling).
    theta: float = 1.0

    def __post_init__(self):
        if self.scheme not in SCHEMES:
            raise ValueError(f"unknown advection scheme {self.scheme!r}; valid schemes: {', '.join(SCHEMES)}")
        if self.coupling not in COUPLINGS:
            raise ValueError(f"unknown coupling {self.coupling!r}; valid couplings: {', '.join(COUPLINGS)}")

    @classmethod
    def of(cls, settings=None):
        """``settings`` as a :class:`TransportSettings`: None (the defaults), a mapping of its keys, or one."""
        if settings is None:
            return cls()
        if isinstance(settings, cls):
            return settings
        if not isinstance(settings, Mapping):
            raise TypeError(f"transport settings: expected a TransportSettings or a mapping, got "
                            f"{type(settings).__name__}")
        valid = [f.name for f in fields(cls)]
        unknown = [k for k in settings if k not in valid]
        if unknown:
            raise ValueError(f"unknown transport setting(s) {', '.join(map(repr, unknown))}; "
                             f"valid settings: {', '.join(valid)}")
        return cls(**settings)
