"""moldfiber: open multi-scale prediction of fiber orientation in injection molding.

Public API: the orientation kinetics (:func:`rate`, :func:`integrate`,
:func:`integrate_history`, :func:`manas_zloczower`) and :func:`run_case`
(imported on first use: it pulls in the mesh and finite-element stack).
"""

from .orientation import integrate, integrate_history, manas_zloczower, rate

__version__ = "0.1.0"
__all__ = ["rate", "integrate", "integrate_history", "manas_zloczower", "run_case", "__version__"]


def __getattr__(name):
    if name == "run_case":
        from .case import run_case

        return run_case
    raise AttributeError(f"module 'moldfiber' has no attribute {name!r}")
