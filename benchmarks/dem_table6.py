"""The seed's Table 6 virtual elongational test (PP-GF30), timed.

Run: ``python benchmarks/dem_table6.py [--strain 2.0] [--out DIR]`` (writes A(t), the five
layers, the plot and VTK to ``DIR``, default ``out/benchmarks/dem_table6``, and prints the
times, steps and PCG iterations with the load average). The case is
``cases/dem/elongation_table6.toml`` (13904 fibers of 250 x 10 um at 18.2 %, 0.05 1/s,
900 Pa s; a random RVE of the growth migration); ``--strain`` below 2 runs part of it. The
summary also holds A11 and A33 of the RVE's own fibers without interactions (exact Jeffery
orbits from the t = 0 state), so the interactions' share is the difference.
"""

import argparse
import json
import os
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from _output import add_out

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    import logging

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strain", type=float, default=2.0, help="Hencky strain to run to (the case: 2)")
    add_out(ap, "dem_table6")
    ap.add_argument("--case", default=str(ROOT / "cases" / "dem" / "elongation_table6.toml"))
    args = ap.parse_args(argv)
    from moldfiber.pipeline.dem import run_virtual_test

    cfg = tomllib.loads(Path(args.case).read_text())
    cfg["flow"]["strain"] = args.strain
    cfg["output"]["n_out"] = max(int(round(20 * args.strain)), 2) + 1
    cfg["output"]["vtk_every"] = cfg["output"]["n_out"] - 1
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    res = run_virtual_test(cfg, args.out)
    wall = time.perf_counter() - t0
    st = res.stats
    from moldfiber.solvers.dem.jeffery import elongation_orbit
    from moldfiber.pipeline.dem import load_case

    p0 = np.asarray(res.snapshots[0][2])
    q = elongation_orbit(p0, cfg["flow"]["rate"], load_case(cfg)["fiber"].xi, res.t)
    free = [[round(float(np.mean(qk[:, 0] ** 2)), 5), round(float(np.mean(qk[:, 2] ** 2)), 5)] for qk in q]
    summary = dict(strain=args.strain, fibers=st["n_fibers"], volume_fraction=st["volume_fraction"],
                   steps=st["steps"], cg_iterations=st["cg_iterations"], t_rve_s=st["t_rve"], t_run_s=st["t_run"],
                   wall_s=wall, t_neighbours_s=st["t_neighbours"], t_contacts_s=st["t_contacts"],
                   t_solve_s=st["t_solve"], t_update_s=st["t_update"], rebuilds=st["rebuilds"],
                   A_final=[res.A[-1, 0, 0], res.A[-1, 1, 1], res.A[-1, 2, 2]],
                   min_gap_over_d=float(res.min_gap[1:].min() / 1e-5),
                   min_gap_over_d_per_output=[round(float(g / 1e-5), 4) for g in res.min_gap[1:]],
                   strain_out=[round(float(e), 4) for e in res.strain[1:]],
                   A11_A33_free_fibers=free[1:],
                   A11_A33_run=[[round(float(a[0, 0]), 5), round(float(a[2, 2]), 5)] for a in res.A[1:]],
                   load_before=load0, load_after=os.getloadavg())
    print(json.dumps(summary, indent=1))
    Path(args.out, "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    sys.exit(main())
