"""SUPG transport of tensor fields and the orientation transport through a filling cavity."""

from .orientation import OrientationTransport, TransportStats
from .supg import P1Geometry, advect

__all__ = ["OrientationTransport", "TransportStats", "P1Geometry", "advect"]
