"""Fit registry-model parameters to A(t) curves: differential evolution, a polish, a profile.

The optimizer works in a scaled space ``u``: ``log10`` for parameters that
span decades (``CI`` by default), linear otherwise. Differential evolution
(scipy, ``vectorized=True``) hands the whole population to
:class:`~moldfiber.solvers.calibrate.objective.Objective`, which integrates it as one
batch; L-BFGS-B polishes with central-difference gradients, also one batch.

Uncertainty, two honest measures (neither is a textbook confidence interval
when the misfit is systematic rather than noise):

* ``profile``: the profile of the misfit over each parameter (the others
  re-optimized) and the interval where it rises by ``dJ = sigma^2 / n_eff``:
  ``sigma^2 = SSR/(n - p)`` is the residual variance and ``n_eff`` the number
  of independent residuals after their autocorrelation (``n / tau``, see
  :mod:`~moldfiber.solvers.calibrate.profile`); white noise gives the usual 1-sigma
  profile interval, correlated residuals a wider one. An interval that
  reaches a bound says the data do not determine the parameter there. On
  the DFS data the misfit is mostly systematic (model error, not noise), and
  the profile interval is far narrower than the spread over the seeds: report
  both.
* ``per_curve``: each curve fitted alone; the spread (standard deviation)
  of the estimates over the curves (the seeds of a virtual test).

Differential evolution: Storn, Price, J. Global Optim. 11 (1997) 341,
doi:10.1023/A:1008202821328.
"""

import time
import warnings
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from scipy.optimize import differential_evolution

from moldfiber.physics.models import model_spec, pack_model
from moldfiber.solvers.calibrate.local import Space, polish as _polish
from moldfiber.solvers.calibrate.objective import Objective
from moldfiber.solvers.calibrate.profile import n_eff as _n_eff, profile as _profile

__all__ = ["fit_model", "FitResult", "FitSettings", "FitWarning"]

#: Relative distance (-) from a bound within which a fitted value counts as sitting on it.
BOUND_RTOL = 1e-6


class FitWarning(UserWarning):
    """A fit that ran but that the data do not determine (a parameter on its bound, an open interval)."""

_LOG_DEFAULT = ("CI", "b1")


@dataclass(frozen=True, kw_only=True)
class FitSettings:
    """Optimizer, uncertainty and integration settings of :func:`fit_model`."""

    #: Seed of differential evolution (int).
    seed: int = 0
    #: Differential-evolution population per fitted parameter (-; population ``popsize * n_params``).
    popsize: int = 15
    #: Largest number of differential-evolution generations (-).
    maxiter: int = 300
    #: Relative convergence tolerance of differential evolution (-).
    tol: float = 1e-3
    #: Polish the best member with L-BFGS-B (bool).
    polish: bool = True
    #: ``"profile"``: profile intervals (see the module docstring); None: no uncertainty.
    uncertainty: str | None = "profile"
    #: Evenly spaced profile points over the bounds (-; more are placed near the optimum).
    n_profile: int = 7
    #: Also fit each curve alone (no profile) and report the spread of the estimates (bool).
    per_curve: bool = False
    #: Relative integration tolerance of the model's A(t) (-).
    rtol: float = 1e-7
    #: Absolute integration tolerance of the model's A(t) (-, A is dimensionless).
    atol: float = 1e-9
    #: Fewest data points after t = 0 every curve must have (-); fewer cannot constrain a fit.
    min_points: int = 3

    def __post_init__(self):
        if int(self.min_points) < 1:
            raise ValueError(f"min_points must be >= 1 data point after t = 0, got {self.min_points}")
        if self.uncertainty not in ("profile", None):
            raise ValueError(f"uncertainty must be 'profile' or None, got {self.uncertainty!r}")
        if int(self.n_profile) < 2:
            raise ValueError(f"n_profile must be >= 2 profile points, got {self.n_profile}")


@dataclass(kw_only=True)
class FitResult:
    """Outcome of :func:`fit_model`; ``to_dict()`` is the JSON report.

    ``params`` fitted values; ``objective`` the misfit J (weighted mean square of A,
    see :mod:`~moldfiber.solvers.calibrate.objective`), ``rms = sqrt(J)``; ``uncertainty``
    per parameter ``lower``/``upper``/``sigma`` of the profile interval (flags when it
    reaches a bound) and, with ``per_curve``, ``curve_mean``/``curve_std``/``curve_sem``
    over the curves fitted alone; ``n_evals`` parameter sets integrated (each over all
    curves; curves sharing A0 and L share one integration), ``n_batches`` batched
    kernel calls, ``wall_time_s`` and ``kernel_time_s`` (integration only) in s;
    ``warnings`` the messages of the :class:`FitWarning` s the fit issued (a parameter
    at its bound, a profile interval reaching a bound), also in the JSON report.
    """

    model: str
    closure: str
    params: dict
    fixed: dict
    bounds: dict
    scale: dict
    objective: float
    rms: float
    uncertainty: dict
    n_evals: int
    n_batches: int
    wall_time_s: float
    kernel_time_s: float
    optimizer: dict
    curves: list
    components: list
    weights: list
    per_curve: list = field(default_factory=list)
    profiles: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def _check(model, fit, fixed, scale):
    spec = model_spec(model)
    if spec is None:
        raise ValueError("model 'flow_dependent' is fitted branch by branch: use fit_flow_dependent")
    where = f"fit of model {spec.name!r}"
    fittable = [p for p in spec.params if p != "aspect_ratio"]
    if not fit:
        raise ValueError(f"{where}: no parameters to fit; fittable parameters: {', '.join(fittable)}")
    bad = [n for n in fit if n not in fittable]
    if bad:
        raise ValueError(f"{where}: cannot fit {', '.join(bad)}; fittable parameters: {', '.join(fittable)}")
    both = set(fit) & set(fixed)
    if both:
        raise ValueError(f"{where}: {', '.join(sorted(both))} both fitted and fixed")
    bounds, log = {}, {}
    for n, b in fit.items():
        try:
            lo, hi = (float(v) for v in b)
        except (TypeError, ValueError):
            raise ValueError(f"{where}: bounds of {n} must be a pair (low, high), got {b!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"{where}: bounds of {n} must be finite with low < high, got ({lo}, {hi})")
        bounds[n] = (lo, hi)
        s = (scale or {}).get(n, "log" if n in _LOG_DEFAULT and lo > 0 else "linear")
        if s not in ("log", "linear"):
            raise ValueError(f"{where}: scale of {n} must be 'log' or 'linear', got {s!r}")
        if s == "log" and lo <= 0:
            raise ValueError(f"{where}: log scale of {n} needs a low bound > 0, got {lo}")
        log[n] = s == "log"
    unknown = set(scale or {}) - set(fit)
    if unknown:
        raise ValueError(f"{where}: scale given for {', '.join(sorted(unknown))}, which are not fitted")
    missing = [p for p in spec.required if p not in fit and p not in fixed]
    if missing:
        raise ValueError(f"{where}: missing parameter(s) {', '.join(missing)}: fit them (bounds) or fix them")
    mid = {n: 0.5 * (lo + hi) for n, (lo, hi) in bounds.items()}
    for n, (lo, hi) in bounds.items():  # every corner value must be a valid parameter
        for v in (lo, hi):
            try:
                pack_model(spec.name, {**fixed, **mid, n: v})
            except ValueError as exc:
                raise ValueError(f"{where}: bounds of {n} ({lo}, {hi}) leave the valid range: {exc}") from None
    return spec.name, bounds, log


def fit_model(curves, model, fit, *, fixed=None, closure="ibof", components=None, weights=None, scale=None,
              settings: FitSettings = FitSettings(), runner=None) -> FitResult:
    """Fit parameters of a registry model to A(t) curves.

    Parameters
    ----------
    curves : list of :class:`~moldfiber.solvers.calibrate.curves.Curve`
        Data; each carries its velocity gradient (1/s) and initial tensor.
    model : str
        A name of ``moldfiber.physics.MODELS``.
    fit : dict
        Fitted parameter -> ``(low, high)`` bounds, e.g. ``{"CI": (1e-4, 0.1), "kappa": (0.05, 1)}``.
    fixed : dict
        The other parameters (``xi`` or ``aspect_ratio``, ...), default none (``xi = 1``).
    closure : str
        A name of ``CLOSURES``.
    components, weights
        Components used (default the six independent ones, A11 ... A23) and their weights.
    scale : dict
        Parameter -> ``"log"`` or ``"linear"`` optimizer coordinate (default log for CI, b1).
    settings : FitSettings
        Optimizer (seed, population, generations, polish), uncertainty (profile,
        per-curve fits) and integration tolerances.
    runner : :class:`moldfiber.pipeline.sweep.Runner` or None
        With workers, differential evolution splits each population over them and the
        per-curve fits run on them; default: everything in this process.

    Returns
    -------
    FitResult

    Raises
    ------
    ValueError
        For a curve with fewer than ``settings.min_points`` data points after t = 0
        (the data must constrain the fit), and for invalid models, bounds or names.

    Warns
    -----
    FitWarning
        When a fitted value ends within ``BOUND_RTOL`` of a bound or its profile
        interval reaches a bound (the data do not determine it there); the messages
        are also kept in ``FitResult.warnings``.
    """
    t0 = time.perf_counter()
    s = settings
    fixed = dict(fixed or {})
    name, bounds, log = _check(model, fit, fixed, scale)
    _check_data(curves, name, int(s.min_points))
    names = tuple(fit)
    obj = Objective(curves, name, names, fixed, closure, components, weights, s.rtol, s.atol)
    space = Space(names, bounds, log)
    evaluate = _distributed(obj, runner) if runner is not None and runner.client is not None else obj
    de = differential_evolution(lambda U: evaluate(space.to_x(U.T)), list(zip(space.lo, space.hi)), rng=s.seed,
                                popsize=s.popsize, maxiter=s.maxiter, tol=s.tol, polish=False, vectorized=True,
                                updating="deferred", init="latinhypercube")
    u, J = de.x, float(de.fun)
    n_de = obj.n_evals
    if s.polish:
        up, Jp = _polish(obj, space, u, np.ones(u.size, dtype=bool))
        if Jp <= J:
            u, J = up, Jp
    unc, profiles = {}, {}
    if s.uncertainty == "profile":
        res, _ = obj.residuals(space.to_x(u[None]))
        series = [r[0, :, c] for r in res for c in range(r.shape[2]) if obj.w[c] > 0]
        n = sum(s.size for s in series)
        n_eff, rho = _n_eff(series, n, len(names))
        dJ = J * n / ((n - len(names)) * n_eff) if n > len(names) else J
        for i, p in enumerate(names):
            (ulo, uhi, at_lo, at_hi), profiles[p] = _profile(obj, space, u, J, i, dJ, s.n_profile)
            lo_x, hi_x = space.to_x_list(i, [ulo, uhi])
            unc[p] = {"lower": float(lo_x), "upper": float(hi_x), "sigma": 0.5 * float(hi_x - lo_x),
                      "lower_at_bound": bool(at_lo), "upper_at_bound": bool(at_hi), "method": "profile"}
        unc["_profile"] = {"delta_J": dJ, "n_residuals": n, "n_eff": n_eff, "lag1_autocorrelation": rho,
                            "threshold": "J_min + sigma^2/n_eff, sigma^2 = SSR/(n - p)"}
    x = space.to_x(u)
    params = {p: float(v) for p, v in zip(names, x)}
    per = []
    if s.per_curve and len(curves) > 1:
        kw = dict(model=name, fit=fit, fixed=fixed, closure=closure, components=components, weights=weights,
                  scale=scale, settings=replace(s, uncertainty=None, per_curve=False))
        tasks = [dict(kw, curves=[c]) for c in curves]
        fits = runner.map(fit_model, tasks) if runner is not None else [fit_model(**t) for t in tasks]
        per = [{"curve": c.name, "params": r.params, "objective": r.objective} for c, r in zip(curves, fits)]
        for p in names:
            v = np.array([r["params"][p] for r in per])
            unc.setdefault(p, {}).update(curve_mean=float(v.mean()), curve_std=float(v.std(ddof=1)),
                                         curve_sem=float(v.std(ddof=1) / np.sqrt(v.size)))
    notes = _bound_warnings(name, params, bounds, unc)
    for msg in notes:
        warnings.warn(msg, FitWarning, stacklevel=2)
    return FitResult(model=name, closure=obj.closure, params=params, fixed=fixed, bounds=bounds,
                     scale={p: "log" if log[p] else "linear" for p in names}, objective=J, rms=float(np.sqrt(J)),
                     uncertainty=unc, n_evals=obj.n_evals, n_batches=obj.n_calls,
                     wall_time_s=time.perf_counter() - t0, kernel_time_s=obj.kernel_time,
                     optimizer={"method": "differential_evolution+L-BFGS-B" if s.polish else "differential_evolution",
                                "de_evals": n_de, "de_generations": int(de.nit), "de_message": str(de.message),
                                "seed": s.seed, "popsize": s.popsize, "tol": s.tol},
                     curves=[c.name for c in curves], components=list(obj.components), weights=obj.w.tolist(),
                     per_curve=per, profiles=profiles, warnings=notes)


def _check_data(curves, model, need):
    """Every curve needs ``need`` points after t = 0: a curve of its initial state alone fits anything."""
    curves = list(curves)
    if not curves:
        raise ValueError(f"fit of model {model!r}: no curves to fit")
    for c in curves:
        n = int(np.sum(np.asarray(c.times) > 0.0))
        if n < need:
            raise ValueError(f"fit of model {model!r}: curve {c.name!r} has {n} data point(s) after t = 0 "
                             f"({np.asarray(c.times).size} in all); a fit needs at least {need} per curve to "
                             "constrain the parameters: give longer curves (or lower min_points)")


def _bound_warnings(model, params, bounds, unc):
    notes = []
    for p, x in params.items():
        lo, hi = bounds[p]
        for side, b in (("lower", lo), ("upper", hi)):
            if abs(x - b) <= BOUND_RTOL * (abs(b) if b != 0.0 else hi - lo):
                notes.append(f"fit of model {model!r}: {p} = {x:.6g} is at its {side} bound {b:g}: the optimum may "
                             "lie outside the bounds; widen them or fix the parameter")
        u = unc.get(p, {})
        open_sides = [side for side in ("lower", "upper") if u.get(f"{side}_at_bound")]
        if open_sides:
            notes.append(f"fit of model {model!r}: the profile interval of {p} reaches its "
                         f"{' and '.join(open_sides)} bound{'s' if len(open_sides) > 1 else ''} ({u['lower']:.4g}, {u['upper']:.4g}): the data do "
                         f"not determine {p} there")
    return notes


def _eval_chunk(obj, X):
    return obj(X)


def _distributed(obj, runner):
    """Population evaluation split over the runner's workers (the objective is sent once)."""
    handle = runner.scatter(obj)
    nw = runner.n_workers

    def evaluate(X):
        parts = runner.map(_eval_chunk, [{"obj": handle, "X": c} for c in np.array_split(X, min(nw, len(X)))])
        obj.n_evals += len(X)
        obj.n_calls += 1
        return np.concatenate(parts)

    return evaluate
