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
    p.add_argument("file", help="calibration TOML file")
    p.add_argument("--out", required=True, help="output folder (not the folder of the file)")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier run in the output folder")
    p.add_argument("--workers", type=int, default=0,
                   help="local Dask worker processes (default 0: everything in this process)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    p.set_defaults(func=run_command)
    return p


def run_command(args) -> int:
    """Run ``args.file`` into ``args.out``; print the fitted parameters and the files."""
    if args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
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
