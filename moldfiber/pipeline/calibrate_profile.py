"""Fit orientation-model parameters of a case to measured through-thickness profiles.

``moldfiber calibrate CASE.toml --profile PROBE=CSV ... --out DIR`` runs the case again and
again with the orientation parameters a differential evolution proposes and minimises the
eigenvalue RMSD (:func:`moldfiber.post.rmsd.eigenvalue_rmsd`, the mean over the probes) between
the predicted profiles at the named probes and the measured ones
(:func:`moldfiber.io.reference.read_orientation_profile`; a file of diagonal components only
uses them as eigenvalues). The runs of one population go to the Dask runner
(:class:`moldfiber.pipeline.sweep.Runner`: local processes, or a scheduler's workers); every run
is cached in ``DIR/runs`` under a hash of its parameters, so a repeated or resumed fit reuses
them.

Parameters are named by their path in ``[orientation] params``: ``CI``, ``kappa`` for a registry
model, ``shear.CI``, ``shear.kappa``, ``shear.D2``, ``elongation.CI`` ... for ``flow_dependent``
(the other values stay the case's). ``CI``-like parameters (``CI``, ``kappa``, ``b*``) are
searched on a log scale.

Uncertainty: for each parameter, the conditional profile of the objective with the others held
at the optimum, on ``n_profile`` points across its bounds; the interval is where the sum of squared
eigenvalue residuals stays within ``sigma^2`` of its minimum (a one-parameter 68 % interval; the
crossings interpolated linearly between the profile's points), with
``sigma^2`` the residual variance ``SSR / (n - p)``, at least the measurement's reading
uncertainty squared (``reading_sigma``). Each probe's profile takes the predicted profile on its
measured positions (linear in ``z / h``).
"""

import hashlib
import json
import logging
import math
import shutil
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["DEFAULT_BOUNDS", "fit_profiles", "profile_objective"]

#: Default fitted parameters of ``flow_dependent`` and their bounds
DEFAULT_BOUNDS = {"shear.CI": (1e-3, 0.05), "shear.kappa": (0.02, 1.0), "shear.D2": (0.2, 1.0),
                  "elongation.CI": (1e-4, 0.02)}


def _log_scale(name):
    leaf = name.split(".")[-1]
    return leaf in ("CI", "kappa") or leaf.startswith("b")


def _params_with(base, values):
    """``base`` orientation params (nested dict) with ``values`` (path -> number) set."""
    out = json.loads(json.dumps(base))
    for path, v in values.items():
        keys = path.split(".")
        d = out
        for k in keys[:-1]:
            d = d.setdefault(k, {})
        d[keys[-1]] = float(v)
    return out


def _key(values):
    s = json.dumps({k: float(f"{v:.10g}") for k, v in sorted(values.items())})
    return hashlib.sha1(s.encode()).hexdigest()[:16]


def _load(case_path, mesh_size=None, layers=None):
    from moldfiber.pipeline.case import load_case

    case = load_case(case_path)
    if mesh_size is not None:
        case = replace(case, mesh=replace(case.mesh, params={**case.mesh.params, "size": float(mesh_size)}))
    if layers is not None:
        case = replace(case, numerics=replace(case.numerics, layers=int(layers)))
    return case


def base_params(case):
    """The case's orientation params as a plain nested dict (the preset's sets resolved)."""
    from moldfiber.pipeline import inputs

    p = inputs.orientation_params(case)
    return json.loads(json.dumps(p, default=float))


def profile_objective(*, case_path, values, references, cache_dir, mesh_size=None, layers=None):
    """Run the case with the orientation parameters ``values`` and compare its probe profiles.

    Returns a dict: ``values``, ``rmsd`` (mean eigenvalue RMSD over the probes), ``per_probe``,
    ``component_rmsd`` (where the reference has components), ``ssr`` and ``n`` (squared
    eigenvalue residuals and their count), ``wall_s``, ``cached``; a failed run has ``rmsd``
    inf and its ``error``. Cached in ``cache_dir/<hash>.json``.
    """
    from moldfiber.io.reference import read_orientation_profile
    from moldfiber.pipeline.case import run_case
    from moldfiber.post.rmsd import component_rmsd, eigenvalue_rmsd, points_in_range

    cache_dir = Path(cache_dir)
    key = _key(values)
    hit = cache_dir / f"{key}.json"
    if hit.is_file():
        rec = json.loads(hit.read_text())
        rec["cached"] = True
        return rec
    t0 = time.perf_counter()
    case = _load(case_path, mesh_size, layers)
    case = replace(case, orientation=replace(case.orientation, params=_params_with(base_params(case), values)))
    run_dir = cache_dir / f"run_{key}"
    shutil.rmtree(run_dir, ignore_errors=True)
    rec = {"values": dict(values)}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run_case(case, run_dir, progress=False)
        ssr, n, per, comp = 0.0, 0, {}, {}
        for probe, ref_path in references.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)   # a diagonal-only file: its diagonal as eigenvalues
                ref = read_orientation_profile(ref_path)
            sim = read_orientation_profile(run_dir / f"profile_{probe}.csv")
            per[probe] = eigenvalue_rmsd(sim, ref)
            m = 3 * points_in_range(sim, ref)
            ssr += per[probe] ** 2 * m
            n += m
            comp[probe] = component_rmsd(sim, ref)
            rec.setdefault("profiles", {})[probe] = {"z_over_h": sim.z_over_h.tolist(),
                                                     "components": sim.components[:, :3].tolist()}
        rec.update(rmsd=float(np.mean(list(per.values()))), per_probe=per, component_rmsd=comp, ssr=ssr, n=n)
    except Exception as exc:   # a parameter set the case cannot run: the optimizer moves on
        rec.update(rmsd=math.inf, error=f"{type(exc).__name__}: {str(exc)[:300]}", ssr=math.inf, n=0)
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)
    rec["wall_s"] = time.perf_counter() - t0
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = hit.with_suffix(".tmp")
    tmp.write_text(json.dumps(rec))
    tmp.replace(hit)
    rec["cached"] = False
    return rec


def fit_profiles(case_path, references, out_dir, *, bounds=None, runner=None, seed=0, popsize=5, maxiter=6,
                 tol=0.01, n_profile=5, reading_sigma=0.03, mesh_size=None, layers=None, progress=True):
    """Fit the case's orientation parameters to measured profiles (see the module docstring).

    Parameters
    ----------
    case_path : str or Path
        The case file.
    references : dict
        Probe name -> measured profile CSV.
    out_dir : str or Path
        Writes ``calibration_profile.json`` (fitted values, intervals, objective, runs, time),
        ``fitted_params.toml`` (the case's ``[orientation] params`` with the fitted values) and
        ``calibration_profile.png`` (measured against fitted profiles); runs are cached in
        ``out_dir/runs``.
    bounds : dict, optional
        Parameter path -> (low, high); default :data:`DEFAULT_BOUNDS` (``flow_dependent``).
    runner : moldfiber.pipeline.sweep.Runner, optional
        Runs each population's cases (default: one after the other in this process).
    seed, popsize, maxiter, tol : differential evolution settings (scipy).
    n_profile : int
        Points of each parameter's conditional profile.
    reading_sigma : float
        Reading uncertainty of the measured components (-), the least residual standard deviation.
    mesh_size, layers : optional overrides of the case's mesh ``size`` (m) and layer count.
    """
    from scipy.optimize import differential_evolution

    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    cache = out_dir / "runs"
    cache.mkdir(parents=True, exist_ok=True)
    case = _load(case_path, mesh_size, layers)
    for probe, path in references.items():
        if not Path(path).is_file():
            raise ValueError(f"calibrate --profile: measured profile {path} (probe {probe}) does not exist")
    bounds = dict(bounds or DEFAULT_BOUNDS)
    names = list(bounds)
    base = base_params(case)
    for n in names:
        lo, hi = bounds[n]
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"calibrate --profile: bounds of {n} must be 0 < low < high, got {bounds[n]}")
    log = np.array([_log_scale(n) for n in names])
    lo = np.array([bounds[n][0] for n in names], dtype=float)
    hi = np.array([bounds[n][1] for n in names], dtype=float)
    ulo, uhi = np.where(log, np.log(lo), lo), np.where(log, np.log(hi), hi)

    def to_x(u):
        return np.where(log, np.exp(u), u)

    kw = dict(case_path=str(case_path), references={k: str(v) for k, v in references.items()},
              cache_dir=str(cache), mesh_size=mesh_size, layers=layers)
    records = []
    from tqdm import tqdm

    bar = tqdm(desc="calibrate runs", unit="run", disable=not progress)

    def evaluate(U):
        tasks = [dict(kw, values=dict(zip(names, map(float, to_x(u))))) for u in U]
        recs = runner.map(profile_objective, tasks) if runner is not None else [profile_objective(**t) for t in tasks]
        records.extend(recs)
        bar.update(len(recs))
        best = min((r["rmsd"] for r in records), default=math.inf)
        bar.set_postfix(best_rmsd=f"{best:.4f}")
        return np.array([r["rmsd"] for r in recs])

    de = differential_evolution(lambda U: evaluate(np.atleast_2d(U.T)), list(zip(ulo, uhi)), rng=seed,
                                popsize=popsize, maxiter=maxiter, tol=tol, polish=False, vectorized=True,
                                updating="deferred", init="latinhypercube")
    rec_best = min(records, key=lambda r: r["rmsd"])
    x_best = np.array([rec_best["values"][n] for n in names])
    u_best = np.where(log, np.log(x_best), x_best)
    n_res, ssr_min = int(rec_best["n"]), float(rec_best["ssr"])
    p = len(names)
    sigma2 = max(ssr_min / max(n_res - p, 1), reading_sigma ** 2)
    # conditional profiles: one parameter across its bounds, the others at the optimum
    grid = []
    for i in range(p):
        for v in np.linspace(ulo[i], uhi[i], n_profile):
            u = u_best.copy()
            u[i] = v
            grid.append(u)
    evaluate(np.array(grid))
    prof_recs = records[-len(grid):]
    intervals = {}
    for i, name in enumerate(names):
        pts = [(rec_best["values"][name], ssr_min)]
        pts += [(r["values"][name], r["ssr"]) for r in prof_recs[i * n_profile:(i + 1) * n_profile]]
        pts.sort()
        xs = np.array([a for a, _ in pts])
        ss = np.array([b for _, b in pts])
        thr = ssr_min + sigma2
        inside = ss <= thr
        k = int(np.argmin(np.abs(xs - rec_best["values"][name])))
        a = b = k
        while a > 0 and inside[a - 1]:
            a -= 1
        while b < xs.size - 1 and inside[b + 1]:
            b += 1
        # the threshold crossings between the last point inside and the first outside (linear in the
        # search coordinate), so the interval is not limited to the grid
        c = np.log(xs) if log[i] else xs

        def cross(j_in, j_out):
            f = (thr - ss[j_in]) / (ss[j_out] - ss[j_in]) if np.isfinite(ss[j_out]) else 0.0
            v = c[j_in] + f * (c[j_out] - c[j_in])
            return float(np.exp(v) if log[i] else v)

        lo_v = float(xs[a]) if a == 0 else cross(a, a - 1)
        hi_v = float(xs[b]) if b == xs.size - 1 else cross(b, b + 1)
        intervals[name] = {"lower": lo_v, "upper": hi_v, "lower_at_bound": bool(a == 0),
                           "upper_at_bound": bool(b == xs.size - 1), "method": "conditional profile",
                           "profile": [[float(x), float(s)] for x, s in zip(xs, ss)]}
    bar.close()
    wall = time.perf_counter() - t0
    n_runs = sum(1 for r in records if not r.get("cached"))
    fitted = _params_with(base, rec_best["values"])
    report = {"case": str(case_path), "references": kw["references"], "fitted": rec_best["values"],
              "rmsd": rec_best["rmsd"], "per_probe_rmsd": rec_best.get("per_probe"),
              "component_rmsd": rec_best.get("component_rmsd"), "intervals": intervals,
              "sigma": math.sqrt(sigma2), "n_residuals": n_res, "bounds": {k: list(v) for k, v in bounds.items()},
              "optimizer": {"method": "differential_evolution", "seed": seed, "popsize": popsize,
                            "maxiter": maxiter, "generations": int(de.nit), "message": str(de.message)},
              "evaluations": len(records), "runs": n_runs, "cached_runs": len(records) - n_runs,
              "failed_runs": sum(1 for r in records if not math.isfinite(r["rmsd"])),
              "run_wall_s_mean": float(np.mean([r["wall_s"] for r in records if not r.get("cached")] or [0.0])),
              "wall_time_s": wall, "mesh_size": mesh_size, "layers": layers, "params": fitted,
              "best_profiles": rec_best.get("profiles")}
    (out_dir / "calibration_profile.json").write_text(json.dumps(report, indent=1))
    _write_toml(out_dir / "fitted_params.toml", fitted, report)
    from moldfiber.post.calibration_plots import plot_profile_fit

    plot_profile_fit(out_dir / "calibration_profile.png", report)
    return report


def _write_toml(path, params, report):
    lines = [f"# orientation params fitted to {', '.join(report['references'].values())}",
             f"# by moldfiber calibrate --profile: eigenvalue RMSD {report['rmsd']:.4f}, {report['runs']} runs",
             "[orientation.params]"]
    tables = {}
    for k, v in params.items():
        if isinstance(v, dict):
            tables[k] = v
        elif isinstance(v, (int, float)):
            lines.append(f"{k} = {float(v)!r}")
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    for k, t in tables.items():
        lines.append(f"\n[orientation.params.{k}]")
        lines += [f"{kk} = {float(vv)!r}" for kk, vv in t.items()]
    Path(path).write_text("\n".join(lines) + "\n")
