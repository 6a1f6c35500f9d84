"""Calibration: fit orientation-model parameters to A(t) curves (seed Figure 12).

Public API: :func:`fit_model` (any registry model, differential evolution +
polish + profile uncertainty), :func:`fit_flow_dependent` (shear and
elongation sets of the flow-dependent model), :class:`Curve`,
:func:`make_curve`, :func:`read_curve_csv`, :func:`load_meyer2020` (public DFS
shear data), :class:`Objective`. The files of a fit are written by
:mod:`moldfiber.post.calibration_plots`; a calibration TOML file is run by
:func:`moldfiber.pipeline.calibrate.run_config`.
"""

from moldfiber.solvers.calibrate.curves import (
    MEYER2020_XI,
    SHEAR_YX,
    Curve,
    load_meyer2020,
    make_curve,
    read_curve_csv,
    shape_factor_of,
    zhang_aspect_ratio,
)
from moldfiber.solvers.calibrate.fit import FitResult, FitSettings, FitWarning, fit_model
from moldfiber.solvers.calibrate.objective import DEFAULT_COMPONENTS, Objective
from moldfiber.solvers.calibrate.flow_dependent import fit_flow_dependent

__all__ = ["fit_model", "fit_flow_dependent", "FitResult", "FitSettings", "FitWarning", "Objective", "Curve",
           "make_curve", "read_curve_csv", "load_meyer2020", "zhang_aspect_ratio", "shape_factor_of", "MEYER2020_XI", "SHEAR_YX",
           "DEFAULT_COMPONENTS",
           ]
