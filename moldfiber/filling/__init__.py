"""Mold filling: generalized Hele-Shaw pressure, control-volume front, gap-wise kinematics."""

from .gapwise import layer_kinematics, layer_positions
from .hele_shaw import fluidity, stress_integrals
from .solver import FillResult, FillSettings, FillStep, fill

__all__ = ["fill", "FillSettings", "FillStep", "FillResult", "layer_positions", "layer_kinematics",
           "fluidity", "stress_integrals"]
