"""moldfiber: open multi-scale prediction of fiber orientation in injection molding.

Public API: the orientation kinetics (:func:`rate`, :func:`integrate`,
:func:`integrate_history`, :func:`manas_zloczower`, :func:`fourth_order`,
the registries :data:`MODELS`, :data:`MODEL_NAMES`, :data:`CLOSURES`,
:data:`INTEGRATORS`), :func:`orientation_sets` (a material file's
flow-dependent parameter sets) and :func:`run_case` (imported on first use: it pulls in
the mesh and finite-element stack).

The package is layered; a module imports only from its own floor or below:
:mod:`moldfiber.physics` (pure functions on arrays), :mod:`moldfiber.solvers`
(time loops, linear algebra), :mod:`moldfiber.io` and :mod:`moldfiber.post`
(files, plots, statistics), :mod:`moldfiber.pipeline` (case files, runs) and
the command line :mod:`moldfiber.cli`.
"""

from moldfiber.io.materials import orientation_sets
from moldfiber.physics.closures import CLOSURES, fourth_order
from moldfiber.physics.flowtype import manas_zloczower
from moldfiber.physics.kinetics import MODEL_NAMES, rate, resolve
from moldfiber.physics.models import MODELS
from moldfiber.solvers.ode import INTEGRATORS, integrate, integrate_history
from moldfiber.version import __version__


__all__ = ["rate", "resolve", "integrate", "integrate_history", "manas_zloczower", "fourth_order", "MODELS",
           "MODEL_NAMES", "CLOSURES", "INTEGRATORS", "orientation_sets", "run_case", "__version__"]


def __getattr__(name):
    if name == "run_case":
        from moldfiber.pipeline.case import run_case

        return run_case
    raise AttributeError(f"module 'moldfiber' has no attribute {name!r}")
