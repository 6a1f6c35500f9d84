"""The ``moldfiber sweep`` sub-command (wired into ``moldfiber.cli`` by ``add_sweep_parser``).

``moldfiber sweep SWEEP.toml --out DIR [--workers N | --scheduler ADDRESS]`` runs
a sweep file (:mod:`moldfiber.pipeline.case_sweep`): every point's case into
``DIR/runs/<id>/``, the table into ``DIR/sweep.csv`` and ``DIR/sweep.json``,
the plots into ``DIR/plots/``. Run again into the same folder, it runs only the
points that are not complete.
"""

import logging

__all__ = ["add_sweep_parser", "run_command"]


def add_sweep_parser(sub):
    """Add the ``sweep`` sub-command to an argparse sub-parser collection; returns its parser."""
    p = sub.add_parser("sweep", help="run a case at many points: a grid, explicit points or a sample (DOE)",
                       description="Run the base case of a sweep file at every point of its grid, explicit "
                                   "points or Latin hypercube / Sobol sample; writes each run, the table "
                                   "sweep.csv / sweep.json and plots. A rerun into the same folder runs only "
                                   "the points that are not complete.")
    p.add_argument("file", help="sweep TOML file")
    p.add_argument("--out", required=True, help="output folder")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=0,
                       help="local Dask worker processes (default 0: the points one after the other here)")
    where.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--overwrite", action="store_true",
                   help="run every point afresh, replacing the runs of an earlier sweep in the folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="no PNG plots")
    p.set_defaults(func=run_command)
    return p


def run_command(args) -> int:
    """Run ``args.file`` into ``args.out``; print the counts and the files."""
    from moldfiber.io.errors import check_input_file
    from moldfiber.pipeline.case_sweep import run_sweep

    check_input_file(args.file, "sweep file")
    if not getattr(args, "verbose", False):   # Dask's cluster start and stop lines only with -v
        logging.getLogger("distributed").setLevel(logging.WARNING)
    if args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    s = run_sweep(args.file, args.out, workers=args.workers, scheduler=args.scheduler,
                  progress=not args.no_progress, overwrite=args.overwrite, plots=not args.no_plots)
    c = s["counts"]
    print(f"sweep {s['status']}: {c['complete']} complete, {c['failed']} failed, {c['pending']} pending "
          f"of {len(s['points'])} points")
    for p in s["points"]:
        if p["status"] == "failed":
            print(f"  {p['id']} failed: {p['error']}")
    print(f"wrote {args.out}/sweep.csv, {args.out}/sweep.json and {args.out}/runs/")
    return 0 if c["failed"] == 0 and c["pending"] == 0 else 3
