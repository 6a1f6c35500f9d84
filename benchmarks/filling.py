"""Cost of a plate fill (flow + 20-layer kinematics + Mz) against the node count.

Run: ``python benchmarks/filling.py`` (about 2-4 min on 2 cores); options
``--sizes 1e-3 6e-4 3.8e-4`` (element sizes, m), ``--solver auto|direct|amg``,
``--layers 20``. Prints, per mesh: nodes, steps, pressure solves, seconds per
solve, solve / kinematics / total seconds, and the exponent of total cost
against node count (least-squares slope of log cost on log N).

Material: PBT-GF30 (Cross-WLF, 533 K), 2.05e-5 m^3/s (0.63 s fill, as in the
seed paper's plate).

What it prints is also written to ``DIR/filling.txt`` (``--out DIR``, default
``out/benchmarks/filling``); ``--quick`` runs a short version.
"""

import argparse
import os
import time
from pathlib import Path

import numpy as np

from moldfiber.solvers.hele_shaw import FillSettings, fill
from moldfiber.io.materials import load_material
from moldfiber.io.mesh import load_mesh
from moldfiber.physics.rheology import make_viscosity

from _output import add_out, tee

PLATE = Path(__file__).resolve().parents[1] / "meshes" / "plate.py"


def run(size, solver, layers, kinematics=True):
    t0 = time.perf_counter()
    cav = load_mesh(PLATE, params={"size": size})
    t_mesh = time.perf_counter() - t0
    visc = make_viscosity(load_material("pbt_gf30")["viscosity"], temperature=533.15)
    t0 = time.perf_counter()
    res = fill(cav, visc, flow_rate=2.05e-5, settings=FillSettings(layers=layers, linear_solver=solver,
                                                                   kinematics=kinematics),
               callback=lambda s: None)
    total = time.perf_counter() - t0
    return dict(nodes=cav.n_nodes, mesh_s=t_mesh, steps=res.n_steps, solves=res.n_solves,
                solve_s=res.solve_time_s, kin_s=res.kinematics_time_s, total_s=total,
                fill_s=res.fill_time_s, p_max=res.max_pressure_Pa)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=float, nargs="+", default=[1.0e-3, 6.0e-4, 3.8e-4])
    ap.add_argument("--solver", default="auto")
    ap.add_argument("--layers", type=int, default=20)
    add_out(ap, "filling")
    ap.add_argument("--quick", action="store_true", help="one plate at 3e-3 (a few s)")
    a = ap.parse_args(argv)
    if a.quick:
        a.sizes = [3e-3]
    with tee(a.out, "filling.txt"):
        return _run(a)


def _run(a):
    """The benchmark itself (prints its figures)."""
    print(f"load average {os.getloadavg()[0]:.1f}", flush=True)
    run(3e-3, a.solver, a.layers)  # warm-up: numba kernels load from cache / compile
    rows = [run(h, a.solver, a.layers) for h in a.sizes]
    print(f"plate fill, PBT-GF30 Cross-WLF, {a.layers} layers, solver {a.solver}, "
          f"load average before {os.getloadavg()[0]:.1f} (2 cores; other work inflates the times)")
    print(f"{'nodes':>7} {'steps':>6} {'solves':>7} {'s/solve':>8} {'solve s':>8} {'kin s':>7} {'total s':>8}"
          f" {'fill s':>7} {'p_max MPa':>9} {'mesh s':>7}")
    for r in rows:
        print(f"{r['nodes']:7d} {r['steps']:6d} {r['solves']:7d} {r['solve_s'] / r['solves']:8.4f} "
              f"{r['solve_s']:8.2f} {r['kin_s']:7.2f} {r['total_s']:8.2f} {r['fill_s']:7.4f} "
              f"{r['p_max'] / 1e6:9.2f} {r['mesh_s']:7.2f}")
    n = np.array([r["nodes"] for r in rows], float)
    for key in ("total_s", "solve_s", "kin_s") if len(rows) > 1 else ():
        c = np.array([r[key] for r in rows])
        print(f"scaling exponent of {key}: {np.polyfit(np.log(n), np.log(c), 1)[0]:.2f}")
    return rows


if __name__ == "__main__":
    main()
