"""Per-step overlap check of a DEM elongation run: the smallest gap over all pairs and the pair.

Run: ``python benchmarks/dem_overlaps.py [--strain 1.0] [--height 9e-4]`` (a slice of the
Table 6 RVE: 600 x height x 500 um, layered, 18.2 %, 0.05 1/s, 900 Pa s; the default slice of
2503 fibers takes about 1 min to strain 1; ``--height 5e-3`` is the whole Table 6 RVE, about
10 min to strain 1). After every step all pairs with an axis distance below d (overlapping)
are found afresh by the cell list (``find_pairs`` with cut d, independent of the run's Verlet
list). Each step prints the smallest fiber-fiber and fiber-wall gaps; when a pair overlaps by
more than ``--report`` d it also prints the pair: ids, closest-point parameters s/hl and t/hl,
|cos| of its angle, the x image shift and the position. ``inf`` means no overlapping pair.
The same check (then by an instrumented copy of ``simulate``) found the cause of the Table 6
overlaps: nearly parallel pairs crossing in the middle of their overlap. With the current
defaults (2503 fibers, strain 1) no pair overlaps at any step.

What it prints is also written to ``DIR/dem_overlaps.txt`` (``--out DIR``, default
``out/benchmarks/dem_overlaps``); ``--quick`` runs a short version.
"""

import argparse
import sys
import time

import numpy as np

from moldfiber.solvers.dem import FiberSpec, InteractionParams, OutputControl, PlanarElongation, simulate
from moldfiber.solvers.dem.geometry import closest_params_numpy
from moldfiber.solvers.dem.neighbours import find_pairs
from moldfiber.solvers.dem.rve import generate_rve, RVESettings

from _output import add_out, tee

FIBER = FiberSpec(length=2.5e-4, diameter=1e-5)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strain", type=float, default=1.0, help="Hencky strain to run to")
    ap.add_argument("--height", type=float, default=9e-4, help="fiber region in y, m (Table 6: 5e-3)")
    ap.add_argument("--report", type=float, default=0.02, help="print pairs overlapping by more than this, in d")
    ap.add_argument("--method", default="layers", choices=("layers", "grow"), help="RVE generation method")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--kn-factor", type=float, default=1.0, help="contact stiffness over its default")
    ap.add_argument("--min-gap", type=float, default=0.02, help="generation gap, in d")
    ap.add_argument("--friction", type=float, default=0.3, help="fiber-fiber Coulomb coefficient")
    ap.add_argument("--quiet", action="store_true", help="print every 10th step only")
    add_out(ap, "dem_overlaps")
    ap.add_argument("--quick", action="store_true", help="Hencky strain 0.02")
    args = ap.parse_args(argv)
    if args.quick:
        args.strain = 0.02
    with tee(args.out, "dem_overlaps.txt"):
        return _run(args)


def _run(args):
    """The benchmark itself (prints its figures)."""
    size = np.array([6e-4, args.height, 5e-4])
    n_layers = max(int(round(args.height / 1.8e-4)), 1)  # about 180 um per layer, as in Table 6
    rve = generate_rve(fiber=FIBER, size=size, volume_fraction=0.182, A=np.diag([0.45, 0.1, 0.45]),
                       periodic=(True, False, False), seed=args.seed,
                       settings=RVESettings(method=args.method, min_gap=args.min_gap * FIBER.diameter,
                                            n_layers=n_layers if args.method == "layers" else None))
    flow = PlanarElongation(rate=0.05, size=(size[0], size[1] + 4e-4, size[2]))
    d, hl = FIBER.diameter, FIBER.length / 2
    worst = [np.inf, np.inf]

    def check(t, x, p, stats):
        lo, sz, per, off = flow.box(t)
        i, j, sh = find_pairs(x, p, hl, d, lo, sz, per, off)
        g, k = np.inf, -1
        if len(i):
            s, u = closest_params_numpy(x[i], p[i], x[j] + sh, p[j], hl)
            gaps = np.linalg.norm(x[i] + s[:, None] * p[i] - x[j] - sh - u[:, None] * p[j], axis=1) - d
            k = int(np.argmin(gaps))
            g = gaps[k]
        gw = min(((x + sg * hl * p - pt) @ nrm).min() - 0.5 * d for nrm, pt, _ in flow.walls(t) for sg in (-1, 1))
        worst[0], worst[1] = min(worst[0], g), min(worst[1], gw)
        if not args.quiet or stats["steps"] % 10 == 0:
            print(f"step {stats['steps']:4d} t {t:8.3f} s strain {flow.rate * t:.3f}: smallest pair gap {g / d:8.4f} d, "
                  f"wall gap {gw / d:8.4f} d, {len(i)} overlapping pairs, {stats['cg_iterations']} PCG", flush=True)
        if g < -args.report * d and not args.quiet:
            a, b = i[k], j[k]
            print(f"    pair {a} {b}: s/hl {s[k] / hl:.3f}, t/hl {u[k] / hl:.3f}, |cos| {abs(p[a] @ p[b]):.5f}, "
                  f"x image shift {sh[k][0]:.3g} m, centre {np.round(x[a] * 1e6, 1)} um", flush=True)

    kn0 = InteractionParams().resolved(FIBER, 900.0, flow.rate).contact_stiffness
    ip = InteractionParams(contact_stiffness=args.kn_factor * kn0, friction=args.friction)
    t0 = time.perf_counter()
    res = simulate(rve.x, rve.p, fiber=FIBER, flow=flow, viscosity=900.0, t_end=args.strain / flow.rate,
                   on_step=check, interactions=ip, output=OutputControl(n_out=2))
    print(f"{len(rve.x)} fibers, {res.stats['steps']} steps, {time.perf_counter() - t0:.1f} s; smallest pair gap "
          f"{worst[0] / d:.4f} d, smallest wall gap {worst[1] / d:.4f} d over the run")


if __name__ == "__main__":
    sys.exit(main())
