"""End-to-end cost of the main job: fill plus orientation of the plate and the housing, split by stage.

Run: ``python benchmarks/orientation_cases.py`` (about 5 min on 2 cores);
``--plate-sizes 1e-3 6e-4`` (element sizes, m), ``--housing-size 1.5e-3``,
``--no-housing``. Prints, per run: nodes, layers, steps, the time of flow
(pressure solves), kinematics (layer velocities, L, Mz), orientation
transport (coupled SUPG + kinetics), orientation output (VTK, profiles,
maps), other (meshing, fill frames), the overlap (the transport runs in a
worker thread beside the fill: total = the stages - overlap), the total, and the transport's work
counters (node-layer steps, solves, rate evaluations, what was skipped).

A warm-up run on a coarse plate compiles the numba kernels first, so the
figures are those of a user's second run (compiled kernels are cached on disk).

What it prints is also written to ``DIR/orientation_cases.txt`` (``--out DIR``, default
``out/benchmarks/orientation_cases``); ``--quick`` runs a short version.
"""

import argparse
import dataclasses
import os
import tempfile
import time
import warnings
from pathlib import Path

from moldfiber.pipeline.case import load_case, run_case

from _output import add_out, tee

CASES = Path(__file__).resolve().parents[1] / "cases"


def rate_cost_us():
    """Single-thread cost of one flow-dependent + IBOF rate evaluation, us (best of 5, 2e4 points)."""
    import numba
    import numpy as np

    from moldfiber.io.materials import orientation_sets
    from moldfiber.physics.kinetics import resolve
    from moldfiber.physics.kernels import rate_field
    from orientation_rate import best_time, random_field

    kin = resolve("flow_dependent", **orientation_sets("pbt_gf30"))
    A, L = random_field(20000, np.random.default_rng(0), scale=100.0)
    out = np.empty_like(A)
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        t = best_time(lambda: rate_field(A, L, kin.P, kin.closure, kin.flowdep, out), 5)
    finally:
        numba.set_num_threads(old)
    return 1e6 * t / A.shape[0]


def run(name, size, frames=True):
    case = load_case(CASES / f"{name}.toml")
    case = dataclasses.replace(case, mesh=dataclasses.replace(case.mesh, params={**case.mesh.params, "size": size}))
    if not frames:
        case = dataclasses.replace(case, output=dataclasses.replace(case.output, frames=0, orientation_frames=0))
    with tempfile.TemporaryDirectory() as out, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_case(case, out, progress=False)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plate-sizes", type=float, nargs="+", default=[1.0e-3, 6.0e-4])
    ap.add_argument("--housing-size", type=float, default=1.5e-3)
    ap.add_argument("--no-housing", action="store_true")
    add_out(ap, "orientation_cases")
    ap.add_argument("--quick", action="store_true", help="the plate at 4e-3 only (about 30 s)")
    a = ap.parse_args()
    if a.quick:
        a.plate_sizes, a.no_housing = [4e-3], True
    with tee(a.out, "orientation_cases.txt"):
        return _run(a)


def _run(a):
    """The benchmark itself (prints its figures)."""
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average {os.getloadavg()[0]:.2f}, "
          f"NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'all')}")
    run("plate", 4e-3, frames=False)  # warm-up: compile
    t_rate = rate_cost_us()
    print(f"one rate evaluation (flow-dependent + IBOF, one thread): {t_rate:.2f} us; 'kinetics' below is "
          f"rate evaluations x that / 2 threads (an estimate: the coupled solver does both at once), "
          f"'transport' the rest of the orientation time")
    jobs = [("plate", h) for h in a.plate_sizes] + ([] if a.no_housing else [("housing", a.housing_size)])
    print("| case | size m | nodes | layers | steps | flow s | kinematics s | orientation s (kinetics / transport) "
          "| output s | other s | overlap s | total s | node-layer steps | solves | rate evals | steady skipped "
          "| mirrored layers |")
    print("|" + "---|" * 17)
    for name, h in jobs:
        s = run(name, h)
        t, o = s["time_split_s"], s["orientation"]
        st = o["stats"]
        print(f"| {name} | {h:g} | {s['n_nodes']} | {s['n_layers']} | {s['n_steps']} | {t['flow']:.1f} | "
              f"{t['kinematics']:.1f} | {t['orientation']:.1f} ({st['rate_evaluations'] * t_rate * 1e-6 / 2:.1f} / "
              f"{t['orientation'] - st['rate_evaluations'] * t_rate * 1e-6 / 2:.1f}) | {t['orientation_output']:.1f} | "
              f"{t['other']:.1f} | "
              f"{t['overlap']:.1f} | {t['total']:.1f} | {st['node_layer_steps']} | {st['updates']} | {st['rate_evaluations']} | "
              f"{o['skipped']['steady_fraction']:.0%} | {o['skipped']['mirrored_layers']} |", flush=True)
    print("Targets: the plate at >= 20k nodes, 20 layers, fill + orientation < 60 s; the housing < 180 s.")


if __name__ == "__main__":
    main()
