"""SUPG transport of tensor fields and the orientation transport through a filling cavity."""

from moldfiber.solvers.transport.orientation import OrientationTransport, TransportStats
from moldfiber.solvers.transport.supg import P1Geometry, advect

__all__ = ["OrientationTransport", "TransportStats", "P1Geometry", "advect"]
