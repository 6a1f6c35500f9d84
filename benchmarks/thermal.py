"""Cost of the thermal plate (fill and pack, with orientation) against the isothermal plate fill.

Run: ``python benchmarks/thermal.py`` (the cases' 21k-node mesh; about 3-5 min on 2 cores) or
``python benchmarks/thermal.py --size 1e-3`` (7.6k nodes, about 2 min). Runs
``cases/plate.toml`` (isothermal fill + orientation) and ``cases/plate_thermal.toml`` (the same
fill non-isothermal, then packing until the gate freezes, with orientation through both) on the
same mesh, after a warm-up on a coarse mesh (numba kernels load from cache or compile), and prints
both wall times, their time splits and the ratio (target: thermal under 2x isothermal), with the
load average: on a shared machine the timings are inflated. ``--repeat N`` runs the pair N times
(alternating) and reports the fastest of each.
"""

import argparse
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path

from moldfiber.pipeline.case import load_case, run_case

ROOT = Path(__file__).resolve().parents[1]
CASES = {"isothermal": ROOT / "cases" / "plate.toml", "thermal": ROOT / "cases" / "plate_thermal.toml"}


def run(name, size, out):
    case = load_case(CASES[name])
    if size is not None:
        case = dataclasses.replace(case, mesh=dataclasses.replace(case.mesh, params={**case.mesh.params,
                                                                                      "size": size}))
    t0 = time.perf_counter()
    s = run_case(case, out / name, progress=False)
    s["benchmark_wall_s"] = time.perf_counter() - t0
    return s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=float, default=None, help="element size, m (default: the cases')")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: a temporary one)")
    ap.add_argument("--quick", action="store_true", help="the cases at 5e-3 (about 30 s)")
    a = ap.parse_args(argv)
    if a.quick:
        a.size = 5e-3
    out = a.out or Path(tempfile.mkdtemp(prefix="moldfiber_thermal_bench_"))
    print(f"load average before: {os.getloadavg()}", flush=True)
    for name in CASES:   # warm-up: compile / load the kernels
        run(name, 4e-3, out / "warmup")
    best = {}
    for _ in range(a.repeat):
        for name in CASES:
            s = run(name, a.size, out)
            if name not in best or s["benchmark_wall_s"] < best[name]["benchmark_wall_s"]:
                best[name] = s
            print(f"{name}: {s['benchmark_wall_s']:.1f} s (load average {os.getloadavg()[0]:.1f})", flush=True)
    iso, th = best["isothermal"], best["thermal"]
    print(f"\nnodes {iso['n_nodes']}, layers {iso['n_layers']}")
    for name, s in best.items():
        split = {k: round(v, 1) for k, v in s["time_split_s"].items()}
        print(f"{name:10s} wall {s['benchmark_wall_s']:6.1f} s  fill {s['fill_time_s']:.3f} s  "
              f"p_max {s['max_pressure_Pa'] / 1e6:.1f} MPa  fill steps {s['n_steps']}  split {split}")
        o = s["orientation"]
        print(f"{'':10s} orientation by phase {json.dumps({k: round(v, 1) for k, v in o['time_by_phase_s'].items()})}")
    pk = th["packing"]
    print(f"thermal packing: {pk['n_steps']} steps, {pk['end_reason']}, mass {pk['mass0_kg'] * 1e3:.2f} -> "
          f"{pk['mass_kg'][-1] * 1e3:.2f} g, volumetric shrinkage {100 * pk['volumetric_shrinkage']:.1f} %")
    eb = th["thermal"]["energy_balance_fill"]
    print(f"thermal fill energy balance: inflow {eb['inflow_J']:.1f} J, dissipation {eb['dissipation_J']:.1f} J, "
          f"wall {eb['wall_J']:.1f} J, stored {eb['stored_change_J']:.1f} J, residual {eb['relative_residual']:.1e}")
    ratio = th["benchmark_wall_s"] / iso["benchmark_wall_s"]
    print(f"\nthermal / isothermal wall time: {ratio:.2f} (target < 2)   load average after: {os.getloadavg()}")
    return ratio


if __name__ == "__main__":
    main()
