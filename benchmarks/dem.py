"""DEM speed: fiber-steps per second, share of time per phase, scaling with fiber count.

Run: ``python benchmarks/dem.py [--quick] [--table6]`` (about 1 min here, --table6 adds about 1 min).
Prints a table and writes it to ``benchmarks/results/dem.txt``.

Configurations: planar elongation (0.05 1/s, 900 Pa s, seed Table 6 fibers 250 x 10 um)
between walls. The 5 % and 15 % cases are generated random RVEs (``generate_rve``, SAM,
A11 = A33 = 0.45), the 25 % case a layered RVE (``method="layers"``: random packings jam near
15-17 % between walls); 18 % and 30 % use a staggered lattice of nearly aligned fibers (random
tilts that keep it overlap-free), kept for comparison with earlier runs.
The Table 6 estimate extrapolates the measured steps per unit strain and fiber-steps/s
at 18 % to 13904 fibers and Hencky strain 2. Timings on the shared 2-core machine are
inflated by other jobs running at the same time.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from moldfiber.micro import FiberSpec, InteractionParams, PlanarElongation, StepControl, generate_rve, simulate

FIBER = FiberSpec(length=2.5e-4, diameter=1e-5)
RATE, MU = 0.05, 900.0


def lattice(vf, n_target, rng):
    """Nearly x-aligned fibers on a staggered y-z lattice at volume fraction vf; returns x, p, size."""
    l, d = FIBER.length, FIBER.diameter
    gap_x = 0.05 * l
    s = np.sqrt(np.pi * d * d * l / (4.0 * vf * (l + gap_x)))  # lattice spacing in y and z
    nx = 3
    m = max(int(np.sqrt(n_target / nx)), 2)
    size = np.array([nx * (l + gap_x), m * s, m * s])
    iy, iz, ix = np.meshgrid(np.arange(m), np.arange(m), np.arange(nx), indexing="ij")
    x = np.stack([(ix + 0.5 * (iz % 2)) * (l + gap_x), (iy + 0.5) * s, (iz + 0.5) * s], -1).reshape(-1, 3)
    x[:, 0] -= 0.5 * size[0]
    x[:, 1] -= 0.5 * size[1]
    tilt = 0.4 * (s - d) / l  # rad: keeps neighbours apart
    p = np.column_stack([np.ones(len(x)), rng.uniform(-tilt, tilt, len(x)), rng.uniform(-tilt, tilt, len(x))])
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return x, p, size


def table6_lattice(rng):
    """13904 nearly x-aligned fibers at ~16-18 % in a 600 x ~6000 x 500 um box (seed Table 6 size)."""
    l, d = FIBER.length, FIBER.diameter
    gx = 0.05 * l
    s = np.sqrt(np.pi * d * d * l / (4 * 0.182 * (l + gx)))
    mz, nx = int(5e-4 // s), 2
    my = int(np.ceil(13904 / (nx * mz)))
    iy, iz, ix = np.meshgrid(np.arange(my), np.arange(mz), np.arange(nx), indexing="ij")
    x = np.stack([(ix + 0.5 * (iz % 2)) * (l + gx) - 3e-4, (iy + 0.5) * s - 0.5 * my * s, (iz + 0.5) * s],
                 -1).reshape(-1, 3)[:13904]
    tilt = 0.4 * (s - d) / l
    p = np.column_stack([np.ones(len(x)), rng.uniform(-tilt, tilt, len(x)), rng.uniform(-tilt, tilt, len(x))])
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return x, p, np.array([6e-4, my * s, mz * s])


def run(x, p, size, strain):
    flow = PlanarElongation(rate=RATE, size=(max(size[0], 6e-4), size[1] + 2 * 2e-5, size[2] + 1e-9))
    x = x.copy()
    x[:, 2] = np.clip(x[:, 2], 0.5 * FIBER.diameter + 1e-7, flow.size[2])
    t0 = time.perf_counter()
    res = simulate(x, p, fiber=FIBER, flow=flow, viscosity=MU, t_end=strain / RATE, n_out=2,
                   interactions=InteractionParams(), control=StepControl())
    return res, time.perf_counter() - t0


def line(label, res, wall):
    st = res.stats
    n, steps = st["n_fibers"], st["steps"]
    parts = [st[k] for k in ("t_neighbours", "t_contacts", "t_solve", "t_update")]
    share = [100 * v / wall for v in parts]
    return (f"{label:<28s} {n:6d} {steps:6d} {n * steps / wall:12.0f} {steps / (RATE * res.t[-1]):10.0f} "
            + " ".join(f"{v:6.1f}" for v in share) + f" {st['cg_iterations'] / max(steps, 1):7.1f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller systems and strains")
    ap.add_argument("--table6", action="store_true", help="also time 13904 fibers (Table 6 size) over strain 0.2")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(20261214)
    strain = 0.05 if args.quick else 0.1
    n0 = 600 if args.quick else 1500
    head = (f"{'case':<28s} {'fibers':>6s} {'steps':>6s} {'fiber-steps/s':>12s} {'steps/strain':>10s} "
            f"{'%nbr':>6s} {'%cont':>6s} {'%solve':>6s} {'%upd':>6s} {'cg/step':>7s}")
    out = [head]
    print(head)
    # warm up the numba caches
    x, p, size = lattice(0.05, 50, rng)
    run(x, p, size, 0.002)
    rve = generate_rve(fiber=FIBER, size=(6e-4, 1.0e-3 if args.quick else 2.0e-3, 6e-4), volume_fraction=0.05,
                       A=np.diag([0.45, 0.1, 0.45]), periodic=(True, False, False), seed=1)
    res, wall = run(rve.x, rve.p, rve.size, strain)
    rve_rate = (res.stats["steps"] / strain, res.stats["n_fibers"] * res.stats["steps"] / wall)
    out.append(line("RVE 5 % (A11=A33=0.45)", res, wall))
    print(out[-1])
    rve15 = generate_rve(fiber=FIBER, size=(6e-4, 3e-4 if args.quick else 6e-4, 5e-4), volume_fraction=0.15,
                         A=np.diag([0.45, 0.1, 0.45]), periodic=(True, False, False), seed=1)
    res, wall = run(rve15.x, rve15.p, rve15.size, strain)
    out.append(line("RVE 15 % (A11=A33=0.45)", res, wall))
    print(out[-1])
    rve25 = generate_rve(fiber=FIBER, size=(6e-4, 1e-3 if args.quick else 2e-3, 5e-4), volume_fraction=0.25,
                         A=np.diag([0.45, 0.1, 0.45]), periodic=(True, False, False), seed=1, method="layers")
    res, wall = run(rve25.x, rve25.p, rve25.size, strain)
    out.append(line("RVE 25 % layers", res, wall))
    print(out[-1])
    per_vf = {}
    for vf in (0.05, 0.18, 0.30):
        x, p, size = lattice(vf, n0, rng)
        res, wall = run(x, p, size, strain)
        per_vf[vf] = (res, wall)
        out.append(line(f"lattice {100 * vf:.0f} %", res, wall))
        print(out[-1])
    out.append("scaling with fiber count (lattice 18 %):")
    print(out[-1])
    rates = []
    for n in ((300, 600, 1200) if args.quick else (500, 1500, 4000)):
        x, p, size = lattice(0.18, n, rng)
        res, wall = run(x, p, size, strain)
        rates.append((res.stats["n_fibers"], res.stats["n_fibers"] * res.stats["steps"] / wall))
        out.append(line(f"lattice 18 %, N ~ {n}", res, wall))
        print(out[-1])
    res18, wall18 = per_vf[0.18]
    steps_per_strain = res18.stats["steps"] / strain
    fs = rates[-1][1]
    est = 13904 * steps_per_strain * 2.0 / fs
    out.append(f"Table 6 estimate (13904 fibers, Hencky 2): {steps_per_strain:.0f} steps/strain x 2 x 13904 "
               f"fibers / {fs:.0f} fiber-steps/s = {est:.0f} s ({est / 60:.1f} min; target 10 min)")
    print(out[-1])
    est2 = 13904 * rve_rate[0] * 2.0 / rve_rate[1]
    out.append(f"same from the 5 % RVE run (random planar orientations, many contacts): {rve_rate[0]:.0f} "
               f"steps/strain, {rve_rate[1]:.0f} fiber-steps/s -> {est2:.0f} s ({est2 / 60:.1f} min); both assume "
               "fiber-steps/s stays flat up to 13904 fibers, which the scaling rows do not fully support")
    print(out[-1])
    if args.table6:
        x, p, size = table6_lattice(rng)
        res, wall = run(x, p, size, 0.2)
        out.append(line("Table 6 size lattice", res, wall))
        vf = len(x) * FIBER.volume / np.prod(size)
        out.append(f"Table 6 size lattice (vf {vf:.3f}): {wall / res.stats['steps']:.2f} s/step; to Hencky 2 at "
                   f"{res.stats['steps'] / 0.2:.0f} steps/strain: {2 * wall / 0.2:.0f} s")
        print(out[-2])
        print(out[-1])
    import os

    out.append(f"load average during the run: {os.getloadavg()} on 2 shared cores (timings inflated by other jobs)")
    print(out[-1])
    dest = Path(__file__).resolve().parent / "results" / "dem.txt"
    dest.write_text("\n".join(out) + "\n")


if __name__ == "__main__":
    sys.exit(main())
