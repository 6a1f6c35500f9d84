"""DEM micro-model of fiber suspensions (seed paper section 2.3).

Rigid cylindrical fibers, inertia-free force and torque balance, hydrodynamic
resistance that reproduces Jeffery orbits with the shape factor of the
effective aspect ratio, interactions in the three regimes of seed eq. 36,
simple shear with Lees-Edwards boundaries and planar elongation between
approaching walls (seed eqs. 38-39).
"""

from moldfiber.solvers.dem.acg import sample_orientations
from moldfiber.solvers.dem.flows import FLOWS, PlanarElongation, SimpleShear, Unbounded
from moldfiber.solvers.dem.params import ASPECT_MODELS, FiberSpec, InteractionParams
from moldfiber.solvers.dem.rve import RVE, RVESettings, generate_rve
from moldfiber.solvers.dem.simulate import (
    OutputControl,
    Result,
    StepControl,
    layer_tensors,
    orientation_tensor,
    simulate,
)

__all__ = ["ASPECT_MODELS", "FLOWS", "FiberSpec", "InteractionParams", "OutputControl", "PlanarElongation", "Result",
           "RVE", "RVESettings", "SimpleShear", "StepControl", "Unbounded", "generate_rve", "layer_tensors",
           "orientation_tensor", "sample_orientations", "simulate"]
