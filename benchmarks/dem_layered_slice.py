"""Why a slice of the Table 6 layered RVE aligns further than the whole RVE.

Run: ``python benchmarks/dem_layered_slice.py [--no-run] [--seeds 10] [--table6 DIR] [--out DIR]``.
A layered RVE (``method="layers"``) holds one direction per layer; the whole Table 6 RVE has
28 layers, a 600 x 900 x 500 um slice of it (the slow test of tests/test_micro_dynamics.py,
2503 fibers) 5. The second moments of both are the target, the fourth and higher are not,
and A(t) in planar elongation depends on the whole direction distribution: a fiber
``(p_x, p_y, p_z)`` turns as ``(p_x e^{xi e t}, p_y e^{-xi e t}, p_z)``, so A11 at strain 2 is
set by how much of the in-plane weight sits near x rather than near z.
The script compares each RVE with its own fibers without interactions (exact Jeffery orbits,
:func:`moldfiber.solvers.dem.jeffery.elongation_orbit`, from the t = 0 directions):

* the whole RVE: its t = 0 directions read from ``fibers_0000.vtu`` of a run of
  ``benchmarks/dem_table6.py`` with the layered RVE (``--table6 DIR``, default
  ``out/benchmarks/dem_table6``) and its DEM A(t) from ``orientation.csv`` there (not rerun here);
* the slice (seed 1): generated as in the test and run to Hencky strain 2 (82 s at load 3.0-3.2
  here; ``--no-run`` skips it);
* slices of seeds 1..``--seeds`` and whole RVEs are not run: only their free-fiber A11, to
  show the spread that few layers give.

Prints the figures and writes ``DIR/summary.json`` (``--out DIR``, default
``out/benchmarks/dem_layered_slice``).
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from moldfiber.solvers.dem import FiberSpec, OutputControl, PlanarElongation, simulate
from moldfiber.solvers.dem.jeffery import elongation_orbit
from moldfiber.solvers.dem.rve import generate_rve, RVESettings, sample_orientations

from _output import add_out

FIBER = FiberSpec(length=2.5e-4, diameter=1e-5)
A0 = np.diag([0.45, 0.1, 0.45])
RATE = 0.05
STRAINS = (0.5, 1.0, 2.0)


def free_A(p0, strains=STRAINS):
    """Diagonal of A at the Hencky strains of fibers p0 (N, 3) without interactions."""
    P = elongation_orbit(p0, RATE, FIBER.xi, np.asarray(strains) / RATE)
    return np.einsum("tni,tni->ti", P, P) / len(p0)


def share_normal(p, cut=0.15):
    """Share of fibers nearly normal to the stretch in the plane, ``|p_x| < cut``: with xi ~ 1 a fiber
    has turned to x by Hencky strain 2 only if ``|p_x| e^2 >> |p_z|``, so these set 1 - A11(2)."""
    return round(float(np.mean(np.abs(p[:, 0]) < cut)), 4)


def slice_rve(seed):
    size = np.array([6e-4, 9e-4, 5e-4])
    rve = generate_rve(fiber=FIBER, size=size, volume_fraction=0.182, A=A0, periodic=(True, False, False), seed=seed,
                       settings=RVESettings(method="layers", n_layers=5))
    return rve, size


def directions(p, decimals=2):
    """Distinct directions (sign-folded, rounded) and the fibers on each."""
    q = p * np.where(p[:, 0] < 0, -1.0, 1.0)[:, None]
    u, c = np.unique(np.round(q, decimals), axis=0, return_counts=True)
    return u, c


def read_vtu_directions(path):
    import meshio

    m = meshio.read(path)
    seg = m.points[m.cells[0].data]  # (N, 2, 3) end points
    p = seg[:, 1] - seg[:, 0]
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-run", action="store_true", help="skip the DEM run of the slice")
    ap.add_argument("--seeds", type=int, default=10, help="slices of seeds 1..N for the free-fiber spread")
    ap.add_argument("--table6", type=Path, default=Path("out") / "benchmarks" / "dem_table6",
                    help="output folder of a benchmarks/dem_table6.py run (layered RVE)")
    add_out(ap, "dem_layered_slice")
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    summary = dict(strains=list(STRAINS), xi=FIBER.xi)
    # a random (uncorrelated ACG) sample with the same A: the 'many directions' reference
    p_acg = sample_orientations(A0, 200_000, np.random.default_rng(0))
    summary["acg_free_A"] = free_A(p_acg).round(4).tolist()
    summary["acg_share_px_below_0_15"] = share_normal(p_acg)
    # the whole Table 6 RVE: a run of benchmarks/dem_table6.py
    t6 = args.table6
    if not (t6 / "fibers_0000.vtu").is_file():
        ap.error(f"{t6}/fibers_0000.vtu not found: run benchmarks/dem_table6.py --out {t6} first (or give --table6)")
    p_full = read_vtu_directions(t6 / "fibers_0000.vtu")
    dem = np.genfromtxt(t6 / "orientation.csv", delimiter=",", names=True)
    k = [int(np.argmin(np.abs(dem["strain"] - e))) for e in STRAINS]
    u, c = directions(p_full)
    summary["full"] = dict(fibers=len(p_full), directions=len(u), free_A=free_A(p_full).round(4).tolist(),
                           share_px_below_0_15=share_normal(p_full),
                           dem_A=[[round(float(dem[f"A{i}{i}"][m]), 4) for i in (1, 2, 3)] for m in k],
                           mean_px2_over_inplane=round(float(np.mean(p_full[:, 0] ** 2 / (1 - p_full[:, 1] ** 2))), 4))
    print("whole RVE", summary["full"], flush=True)
    # slices of several seeds: free fibers only
    spread = []
    for s in range(1, args.seeds + 1):
        try:
            rve, _ = slice_rve(s)
        except RuntimeError as err:   # the layered start cannot fill a layer for some seeds
            spread.append(dict(seed=s, failed=str(err)))
            print("slice", spread[-1], flush=True)
            continue
        u, c = directions(rve.p)
        fa = free_A(rve.p)
        spread.append(dict(seed=s, fibers=len(rve.p), directions=len(u), free_A11=fa[:, 0].round(4).tolist(),
                           share_px_below_0_15=share_normal(rve.p)))
        print("slice", spread[-1], flush=True)
    summary["slices_free"] = spread
    if not args.no_run:
        rve, size = slice_rve(1)
        u, c = directions(rve.p)
        flow = PlanarElongation(rate=RATE, size=(size[0], size[1] + 4e-4, size[2]))
        load0 = os.getloadavg()
        t0 = time.perf_counter()
        res = simulate(rve.x, rve.p, fiber=FIBER, flow=flow, viscosity=900.0, t_end=2.0 / RATE,
                       output=OutputControl(n_out=41))
        wall = time.perf_counter() - t0
        k = [int(np.argmin(np.abs(res.strain - e))) for e in STRAINS]
        summary["slice_seed1"] = dict(
            fibers=len(rve.p), directions=len(u), layer_directions=u.round(3).tolist(), fibers_per_direction=c.tolist(),
            free_A=free_A(rve.p).round(4).tolist(), share_px_below_0_15=share_normal(rve.p),
            dem_A=[[round(float(res.A[m, i, i]), 4) for i in range(3)] for m in k],
            mean_px2_over_inplane=round(float(np.mean(rve.p[:, 0] ** 2 / (1 - rve.p[:, 1] ** 2))), 4),
            steps=res.stats["steps"], seconds=round(wall, 1), load_before=load0, load_after=os.getloadavg(),
            min_gap_over_d=round(float(res.min_gap[1:].min() / FIBER.diameter), 4))
        print("slice seed 1 run", summary["slice_seed1"], flush=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"wrote {out / 'summary.json'}")


if __name__ == "__main__":
    sys.exit(main())
