"""Benchmark: calibration wall time and evaluations, serial and on two Dask workers.

Run: ``python benchmarks/calibration.py [--repeats 1] [--out DIR]`` (writes ``DIR/calibration.json``,
default ``out/benchmarks/calibration``)
(about 1-2 minutes; needs ``--dfs-data``, default ``$MOLDFIBER_DFS_DATA`` or
``../shared/reference/dfs_shear_meyer2020`` beside the repository; numba compilation is cached after the first run).

Prints
1. a two-parameter RSC + IBOF fit (CI, kappa; differential evolution +
   L-BFGS-B polish, then the profile uncertainty) to one curve (10 %, seed 1)
   and to the five seeds of the 10 % data: wall time, model evaluations,
   fitted values; serial (this process, numba on all cores) and with the
   population split over a local two-worker Dask cluster (start-up timed
   apart). Target: the five-curve fit under 20 s.
2. five independent per-seed fits (the seed-spread uncertainty) serial and
   as a sweep over the two workers;
3. the time per model evaluation (one parameter set integrated over the 146
   strains of the data, output at its 1003 times) in a population batch, in
   single calls, and the batched field integrator's rate
   (``moldfiber.solvers.ode``) on the same problem.
Timings are the best of ``--repeats`` (the machine may be shared).
"""

import argparse
import json
import os
import platform
import time

import numba
import numpy as np

from moldfiber.solvers.calibrate import MEYER2020_XI, FitSettings, Objective, fit_model, load_meyer2020
from moldfiber.solvers.calibrate.curves import SHEAR_YX
from moldfiber.solvers.ode import integrate
from moldfiber.pipeline.sweep import Runner

from _output import add_out

DFS_DATA = Path(os.environ.get("MOLDFIBER_DFS_DATA")
                or Path(__file__).resolve().parents[2] / "shared" / "reference" / "dfs_shear_meyer2020")
FIT = {"CI": (1e-5, 0.1), "kappa": (0.05, 1.0)}
FIXED = {"xi": MEYER2020_XI}


def best_fit(curves, repeats, runner=None, **settings):
    best = None
    for _ in range(repeats):
        r = fit_model(curves, "rsc", FIT, fixed=FIXED, settings=FitSettings(seed=0, **settings), runner=runner)
        if best is None or r.wall_time_s < best.wall_time_s:
            best = r
    return best


def row(label, r):
    return {"case": label, "wall_time_s": r.wall_time_s, "n_evals": r.n_evals, "de_evals": r.optimizer["de_evals"],
            "de_generations": r.optimizer["de_generations"], "batches": r.n_batches, "CI": r.params["CI"],
            "kappa": r.params["kappa"], "rms": r.rms,
            **{f"{p}_profile": [r.uncertainty[p]["lower"], r.uncertainty[p]["upper"]]
               for p in FIT if "lower" in r.uncertainty.get(p, {})}}


def per_evaluation(curves, repeats):
    """Seconds per parameter-set evaluation: population batch, single calls, field integrator."""
    obj = Objective(curves, "rsc", tuple(FIT), FIXED)
    rng = np.random.default_rng(0)
    X = np.column_stack([10 ** rng.uniform(-4, -1.5, 30), rng.uniform(0.2, 1.0, 30)])
    same = np.repeat([[0.004, 0.8]], 30, axis=0)  # the field integrator's single parameter set
    obj(X[:2])  # compile / warm
    t_batch = t_same = t_single = t_field = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        obj(X)
        t_batch = min(t_batch, (time.perf_counter() - t0) / len(X))
        t0 = time.perf_counter()
        obj(same)
        t_same = min(t_same, (time.perf_counter() - t0) / len(X))
        t0 = time.perf_counter()
        for x in X[:10]:
            obj(x[None])
        t_single = min(t_single, (time.perf_counter() - t0) / 10)
        t0 = time.perf_counter()
        A0 = np.repeat(curves[0].A0[None], 30, axis=0)
        integrate(A0, SHEAR_YX, float(curves[0].times[-1]), model="rsc", CI=0.004, kappa=0.8, **FIXED,
                  rtol=1e-7, atol=1e-9)
        t_field = min(t_field, (time.perf_counter() - t0) / 30)
    steps = obj.steps / obj.n_evals
    return {"batch_s_per_eval": t_batch, "batch_same_params_s_per_eval": t_same, "single_call_s_per_eval": t_single,
            "field_integrate_s_per_point_end_time_only": t_field, "steps_per_eval": steps,
            "evals_per_s_batched": 1.0 / t_batch}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=1)
    add_out(ap, "calibration")
    ap.add_argument("--dfs-data", type=Path, default=DFS_DATA,
                    help="the dfs_shear_meyer2020 folder (default: $MOLDFIBER_DFS_DATA or ../shared/reference)")
    args = ap.parse_args()
    five = load_meyer2020(10, args.dfs_data)
    one = five[:1]
    quick = FitSettings(maxiter=2, uncertainty=None)
    fit_model(one, "rsc", FIT, fixed=FIXED, settings=quick)  # compile outside the timings
    rows = [row("1 curve, serial", best_fit(one, args.repeats)),
            row("5 curves, serial", best_fit(five, args.repeats)),
            row("5 curves, serial, no profile", best_fit(five, args.repeats, uncertainty=None))]
    t0 = time.perf_counter()
    with Runner("local", n_workers=2, threads_per_worker=1) as runner:
        startup = time.perf_counter() - t0
        fit_model(one, "rsc", FIT, fixed=FIXED, settings=quick, runner=runner)  # warm workers
        rows.append(row("1 curve, 2 Dask workers", best_fit(one, args.repeats, runner=runner)))
        rows.append(row("5 curves, 2 Dask workers", best_fit(five, args.repeats, runner=runner)))
        t0 = time.perf_counter()
        alone = FitSettings(uncertainty=None)
        seeds_dist = runner.map(fit_model, [dict(curves=[c], model="rsc", fit=FIT, fixed=FIXED, settings=alone)
                                            for c in five])
        t_seeds_dist = time.perf_counter() - t0
    t0 = time.perf_counter()
    seeds = [fit_model([c], "rsc", FIT, fixed=FIXED, settings=FitSettings(uncertainty=None)) for c in five]
    t_seeds = time.perf_counter() - t0
    assert all(a.params == b.params for a, b in zip(seeds, seeds_dist))
    ev = per_evaluation(five, max(args.repeats, 3))
    print(f"numba threads {numba.get_num_threads()}, cores {os.cpu_count()}, load {os.getloadavg()[0]:.1f}")
    print(f"{'case':34s} {'wall s':>7s} {'evals':>6s} {'DE gen':>6s} {'CI':>9s} {'kappa':>7s} {'rms':>7s}")
    for r in rows:
        print(f"{r['case']:34s} {r['wall_time_s']:7.2f} {r['n_evals']:6d} {r['de_generations']:6d} "
              f"{r['CI']:9.5f} {r['kappa']:7.4f} {r['rms']:7.4f}")
    print(f"Dask local cluster start-up (2 workers): {startup:.2f} s (not in the fit times)")
    print(f"five per-seed fits (no profile; same results both ways): serial {t_seeds:.2f} s, "
          f"2 Dask workers {t_seeds_dist:.2f} s")
    print(f"per evaluation (146 strains, 1003 output times, {ev['steps_per_eval']:.0f} steps): "
          f"population batch {1e3 * ev['batch_s_per_eval']:.2f} ms, single call "
          f"{1e3 * ev['single_call_s_per_eval']:.2f} ms; one parameter set (CI 0.004, kappa 0.8): batch "
          f"{1e3 * ev['batch_same_params_s_per_eval']:.2f} ms, field integrate to t_end only "
          f"{1e3 * ev['field_integrate_s_per_point_end_time_only']:.2f} ms per point")
    five_wall = rows[1]["wall_time_s"]
    print(f"target: 5-curve two-parameter fit < 20 s: {five_wall:.1f} s -> {'met' if five_wall < 20 else 'MISSED'}")
    out = args.out / "calibration.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"rows": rows, "dask_startup_s": startup, "per_evaluation": ev,
                               "per_seed_fits_s": {"serial": t_seeds, "dask_2_workers": t_seeds_dist,
                                                   "params": [r.params for r in seeds]},
                               "machine": {"cores": os.cpu_count(), "numba_threads": numba.get_num_threads(),
                                           "load_1min": os.getloadavg()[0], "python": platform.python_version()},
                               "published": {"CI": 0.004632, "kappa": 0.817659}}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
