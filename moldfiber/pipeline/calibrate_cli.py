"""The ``moldfiber calibrate`` sub-command (wired into ``moldfiber.cli`` by ``add_calibrate_parser``).

``moldfiber calibrate FILE --out DIR [--workers N | --scheduler ADDRESS]`` runs a
calibration file (see :mod:`moldfiber.pipeline.calibrate`) and writes the fitted
parameter TOML, the JSON report and the PNG into DIR. ``--workers N`` splits
the optimizer's populations and the per-curve fits over a local Dask cluster
of N processes; ``--scheduler`` uses an existing Dask scheduler instead.
"""

import json

from moldfiber.pipeline.sweep import Runner
from moldfiber.pipeline.calibrate import run_config

__all__ = ["add_calibrate_parser", "run_command"]


def add_calibrate_parser(sub):
    """Add the ``calibrate`` sub-command to an argparse sub-parser collection; returns its parser."""
    p = sub.add_parser("calibrate", help="fit orientation-model parameters to A(t) curves (calibration file)",
                       description="Fit a registry model (or the flow-dependent shear and elongation sets) to "
                                   "A(t) curves as a calibration TOML file describes (cases/calibration/); "
                                   "writes the parameter file, a JSON report and a plot of data against fit.")
    p.add_argument("file", help="calibration TOML file (with --profile: the case file)")
    p.add_argument("--out", required=True, help="output folder (not the folder of the file)")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier run in the output folder")
    p.add_argument("--workers", type=int, default=None,
                   help="local Dask worker processes (0: everything in this process; default 0, with "
                        "--profile one per core)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    g = p.add_argument_group("fit to measured through-thickness profiles (FILE is a case)")
    g.add_argument("--profile", action="append", metavar="PROBE=CSV",
                   help="a probe of the case and its measured profile (repeatable)")
    g.add_argument("--fit", action="append", metavar="NAME=LOW:HIGH",
                   help="a fitted [orientation] params path and its bounds, e.g. shear.CI=1e-3:0.05 "
                        "(repeatable; default shear.CI, shear.kappa, shear.D2, elongation.CI)")
    g.add_argument("--mesh-size", type=float, help="the case's mesh size for the fit runs, m")
    g.add_argument("--layers", type=int, help="the case's gap-wise layers for the fit runs")
    g.add_argument("--popsize", type=int, default=5, help="differential evolution population factor")
    g.add_argument("--maxiter", type=int, default=6, help="differential evolution generations at most")
    g.add_argument("--seed", type=int, default=0, help="differential evolution seed")
    p.set_defaults(func=run_command)
    return p


def run_command(args) -> int:
    """Run ``args.file`` into ``args.out``; print the fitted parameters and the files."""
    if args.workers is not None and args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    if getattr(args, "profile", None):
        return _run_profile(args)
    runner = None
    if args.scheduler:
        runner = Runner(address=args.scheduler)
    elif args.workers:
        runner = Runner("local", n_workers=args.workers)
    try:
        summary = run_config(args.file, args.out, runner=runner, overwrite=args.overwrite)
    finally:
        if runner is not None:
            runner.close()
    print(json.dumps({"params": summary["params"], "wall_time_s": round(summary["wall_time_s"], 2)}, indent=1))
    for kind, path in summary["files"].items():
        print(f"wrote {kind}: {path}")
    return 0


def _pairs(items, what):
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"{what} {item!r}: expected NAME=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _run_profile(args) -> int:
    """``calibrate CASE --profile ...``: the arguments checked before a cluster starts; the runs on
    a local Dask cluster of one worker per core by default (``--workers 0``: in this process)."""
    import os
    from pathlib import Path

    from moldfiber.pipeline.calibrate_profile import DEFAULT_BOUNDS, fit_profiles

    refs = _pairs(args.profile, "--profile")
    for probe, path in refs.items():
        if not Path(path).is_file():
            raise ValueError(f"--profile {probe}={path}: measured profile {path} does not exist")
    bounds = {}
    for name, v in _pairs(args.fit, "--fit").items():
        try:
            lo, hi = (float(x) for x in v.split(":"))
        except ValueError:
            raise ValueError(f"--fit {name}={v}: expected LOW:HIGH numbers") from None
        bounds[name] = (lo, hi)
    out = Path(args.out)
    if (out / "calibration_profile.json").exists() and not args.overwrite:
        raise ValueError(f"output folder {out} holds an earlier profile calibration; choose another folder or "
                         "pass --overwrite (its cached runs are reused)")
    workers = (os.cpu_count() or 1) if args.workers is None else args.workers
    runner = (Runner(address=args.scheduler) if args.scheduler else
              Runner("local", n_workers=workers) if workers else None)
    try:
        rep = fit_profiles(args.file, refs, out, bounds=bounds or DEFAULT_BOUNDS, runner=runner, seed=args.seed,
                           popsize=args.popsize, maxiter=args.maxiter, mesh_size=args.mesh_size, layers=args.layers)
    finally:
        if runner is not None:
            runner.close()
    print(json.dumps({"fitted": rep["fitted"], "rmsd": round(rep["rmsd"], 4), "runs": rep["runs"],
                      "cached_runs": rep["cached_runs"], "wall_time_s": round(rep["wall_time_s"], 1),
                      "intervals": {k: [v["lower"], v["upper"]] for k, v in rep["intervals"].items()}}, indent=1))
    for f in ("calibration_profile.json", "fitted_params.toml", "calibration_profile.png"):
        print(f"wrote {out / f}")
    return 0
