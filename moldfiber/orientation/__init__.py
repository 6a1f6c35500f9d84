"""Orientation kinetics: closures, models, flow type, batched integration.

Public API: :func:`rate`, :func:`integrate`, :func:`integrate_history`, :func:`manas_zloczower`,
:func:`fourth_order`, and the registries :data:`MODELS`, :data:`CLOSURES`,
:data:`INTEGRATORS`.
"""

from .api import rate, resolve
from .closures import CLOSURES, fourth_order
from .flowtype import manas_zloczower
from .integrate import INTEGRATORS, integrate, integrate_history
from .models import MODELS

MODEL_NAMES = (*MODELS, "flow_dependent")

__all__ = ["rate", "integrate", "integrate_history", "manas_zloczower", "fourth_order", "resolve",
           "MODELS", "MODEL_NAMES", "CLOSURES", "INTEGRATORS"]
