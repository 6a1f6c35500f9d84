"""Orientation kinetics: closures, models, flow type, batched integration."""

from .flowtype import manas_zloczower

__all__ = ["manas_zloczower"]
