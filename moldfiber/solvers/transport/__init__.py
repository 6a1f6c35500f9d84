"""SUPG transport of tensor fields and the orientation transport through a filling cavity."""

from moldfiber.solvers.transport.orientation import OrientationTransport, TransportStats
from moldfiber.solvers.transport.settings import TransportSettings
from moldfiber.solvers.transport.supg import P1Geometry, advect

__all__ = ["OrientationTransport", "TransportSettings", "TransportStats", "P1Geometry", "advect"]
