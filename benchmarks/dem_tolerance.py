"""DEM solver settings against accuracy: run time against error on a random RVE.

Run: ``python benchmarks/dem_tolerance.py [--strain 0.5] [--height 1.2e-3]`` (about 5 min here).
A random 18.2 % RVE (``generate_rve(method="grow")``, seed Table 6 fibers 250 x 10 um, 600 x
height x 500 um, A11 = A33 = 0.45, generation gap 0.1 d) in planar elongation (0.05 1/s,
900 Pa s) to ``--strain``, once per setting. Prints steps, repeated steps, PCG iterations,
run time and the largest difference of A, of the five layers' A, of the directions and of the
centres (in d) to the tightest run (the first row: implicit films, cg_tol 1e-7, a quarter of
the strain per step, gap_fraction 0.2), and the smallest gap. The default settings
(``StepControl``) come from this table; "explicit" is the scheme before the implicit films
(resistance at the start-of-step gap, max_move 0.2 d). The directions and centres of single
fibers diverge between any two settings (the packing is chaotic), the RVE's A does not.

What it prints is also written to ``DIR/dem_tolerance.txt`` (``--out DIR``, default
``out/benchmarks/dem_tolerance``); ``--quick`` runs a short version.
"""

import argparse
import os
import sys
import time

import numpy as np

from moldfiber.solvers.dem import (
    FiberSpec,
    OutputControl,
    PlanarElongation,
    RVESettings,
    StepControl,
    generate_rve,
    simulate,
)

from _output import add_out, tee

FIBER = FiberSpec(length=2.5e-4, diameter=1e-5)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strain", type=float, default=0.5)
    ap.add_argument("--height", type=float, default=1.2e-3, help="fiber region in y, m")
    add_out(ap, "dem_tolerance")
    ap.add_argument("--quick", action="store_true", help="Hencky strain 0.02 (about 15 s)")
    args = ap.parse_args(argv)
    if args.quick:
        args.strain = 0.02
    with tee(args.out, "dem_tolerance.txt"):
        return _run(args)


def _run(args):
    """The benchmark itself (prints its figures)."""
    d = FIBER.diameter
    rve = generate_rve(fiber=FIBER, size=(6e-4, args.height, 5e-4), volume_fraction=0.182,
                       A=np.diag([0.45, 0.1, 0.45]), periodic=(True, False, False), seed=1,
                       settings=RVESettings(method="grow", min_gap=0.1 * d))
    flow = PlanarElongation(rate=0.05, size=(6e-4, args.height + 4e-4, 5e-4))
    print(f"{len(rve.x)} fibers, strain {args.strain}, load {os.getloadavg()}")
    settings = [("reference", dict(cg_tol=1e-7, max_strain=0.0025, gap_fraction=0.2)),
                ("defaults", {}),
                ("explicit films", dict(implicit_films=False, max_move=0.2)),
                ("cg_tol 1e-6", dict(cg_tol=1e-6)),
                ("gap_fraction 0.5", dict(gap_fraction=0.5)),
                ("max_strain 0.005", dict(max_strain=0.005)),
                ("max_strain 0.02", dict(max_strain=0.02)),
                ("friction_sweeps 3", dict(friction_sweeps=3))]
    ref = None
    for name, kw in settings:
        t0 = time.perf_counter()
        res = simulate(rve.x, rve.p, fiber=FIBER, flow=flow, viscosity=900.0, t_end=args.strain / flow.rate,
                       control=StepControl(**kw), output=OutputControl(n_out=6))
        wall = time.perf_counter() - t0
        ref = res if ref is None else ref
        st = res.stats
        print(f"{name:18s} {kw}: {st['steps']} steps, {st['dt_limited']} repeated, {st['solves']} solves, "
              f"{st['cg_iterations']} PCG, {wall:.1f} s; |A - A_ref| {np.abs(res.A - ref.A).max():.1e}, layers "
              f"{np.abs(res.A_layers - ref.A_layers).max():.1e}, |p - p_ref| {np.abs(res.p - ref.p).max():.1e}, "
              f"|x - x_ref| {np.abs(res.x - ref.x).max() / d:.1e} d, smallest gap {res.min_gap[1:].min() / d:.4f} d",
              flush=True)
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    sys.exit(main())
