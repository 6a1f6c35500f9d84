"""The calibration half of the seed's workflow (its Figure 12): shear and elongation sets.

Virtual (DEM) or measured shear tests give A(t) in simple shear, elongation
tests A(t) in elongation. In pure shear the flow-dependent model (seed eqs.
44-47) is its shear branch, in pure elongation its elongation branch, so
each set is fitted to its own curves and the two are written as one
flow-dependent parameter file. Shear branch: pARD-RSC (CI, omega, kappa);
elongation branch: Folgar-Tucker (CI; kappa = 1, D = (1, 1, 1)), as in the
seed paper (section 3.3, Table 7).

Reference: Sharma et al., J. Compos. Sci. 4 (2020) 96, doi:10.3390/jcs4030096.
"""

import time

from moldfiber.solvers.calibrate.fit import FitSettings, fit_model

__all__ = ["fit_flow_dependent", "SHEAR_DEFAULT", "ELONGATION_DEFAULT", "BRANCH_MODELS"]

SHEAR_DEFAULT = {"model": "pard_rsc", "fit": {"CI": (1e-4, 0.1), "omega": (0.5, 1.0), "kappa": (0.05, 1.0)}}
ELONGATION_DEFAULT = {"model": "folgar_tucker", "fit": {"CI": (1e-4, 0.1)}}
#: registry models that are a branch of the flow-dependent model (pARD-RSC with some terms fixed)
BRANCH_MODELS = ("folgar_tucker", "rsc", "pard_rsc")
_BRANCH_KEYS = ("model", "fit", "fixed", "components", "weights")


def _branch_spec(curves, spec, default, what):
    spec = {**default, **(spec or {})}
    unknown = set(spec) - set(_BRANCH_KEYS)
    if unknown:
        raise ValueError(f"{what} branch: unknown key(s) {', '.join(sorted(unknown))}; "
                         f"valid keys: {', '.join(_BRANCH_KEYS)}")
    if spec["model"] not in BRANCH_MODELS:
        raise ValueError(f"{what} branch: model {spec['model']!r} is not a branch of the flow-dependent "
                         f"model; valid branch models: {', '.join(BRANCH_MODELS)}")
    if not curves:
        raise ValueError(f"{what} branch: no curves to fit")
    return spec


def _branch_fit(curves, spec, xi, closure, settings, runner):
    fixed = {**spec.get("fixed", {}), "xi": xi}
    res = fit_model(curves, spec["model"], spec["fit"], fixed=fixed, closure=closure,
                    components=spec.get("components"), weights=spec.get("weights"), settings=settings,
                    runner=runner)
    return res, {k: v for k, v in {**res.fixed, **res.params}.items() if k != "xi"}


def fit_flow_dependent(shear_curves, elongation_curves, *, shear=None, elongation=None, xi=1.0, closure="ibof",
                       settings: FitSettings = FitSettings(), runner=None) -> dict:
    """Fit the shear and elongation sets of the flow-dependent model.

    Parameters
    ----------
    shear_curves, elongation_curves : lists of :class:`~moldfiber.solvers.calibrate.curves.Curve`
        Shear curves (e.g. ``L[0, 1] = G``) and elongation curves (e.g. ``L = diag(e, -e, 0)``).
    shear, elongation : dict or None
        ``{"model": ..., "fit": {name: (low, high)}, "fixed": {...}}`` per branch (optionally
        ``components`` and ``weights`` of its misfit); defaults
        :data:`SHEAR_DEFAULT` (pARD-RSC) and :data:`ELONGATION_DEFAULT` (Folgar-Tucker).
    xi : float
        Shape factor shared by both branches.
    closure : str
        Closure of both fits.
    settings : FitSettings
        Optimizer settings of both fits (:func:`~moldfiber.solvers.calibrate.fit.fit_model`).
    runner : :class:`moldfiber.pipeline.sweep.Runner` or None
        Workers for both fits.

    Returns
    -------
    dict with ``shear`` and ``elongation`` (:class:`FitResult`), ``params`` (the two branch
    dicts and ``xi``, as ``integrate(model="flow_dependent", ...)`` takes them) and ``wall_time_s``;
    :func:`moldfiber.post.calibration_plots.write_flow_dependent_outputs` writes its files.
    """
    t0 = time.perf_counter()
    shear = _branch_spec(shear_curves, shear, SHEAR_DEFAULT, "shear")
    elongation = _branch_spec(elongation_curves, elongation, ELONGATION_DEFAULT, "elongation")
    rs, shear_set = _branch_fit(shear_curves, shear, xi, closure, settings, runner)
    re, elong_set = _branch_fit(elongation_curves, elongation, xi, closure, settings, runner)
    return {"shear": rs, "elongation": re, "params": {"xi": xi, "shear": shear_set, "elongation": elong_set},
            "wall_time_s": time.perf_counter() - t0}
