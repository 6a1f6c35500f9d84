"""Orientation cost per step of the thermal plate's end of fill and packing.

Run: ``python benchmarks/packing_steps.py [--size 6e-4] [--last 30]`` (21k nodes: about 2 min on 2
cores; ``--size 1e-3``: 7.6k nodes, about 40 s). Runs ``cases/plate_thermal.toml`` (no frames) and
prints, for the last ``--last`` transported steps, the phase, step length, wall time and what the
local kinetics solves did (rate evaluations, updates, Newton iterations, flow-map fallbacks, failed
solves), then the packing totals. This is how the first packing step after the jump to the holding
pressure was found to cost 40M rate evaluations (it is now split: ``[packing] start_substeps``).
Timings on a shared machine are inflated; the counts are not.

What it prints is also written to ``DIR/packing_steps.txt`` (``--out DIR``, default
``out/benchmarks/packing_steps``); ``--quick`` runs a short version.
"""

import argparse
import dataclasses
import os
import tempfile
import time
import warnings
from pathlib import Path

import moldfiber.solvers.transport.run as run_mod
from moldfiber.pipeline.case import load_case, run_case

from _output import add_out, tee

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=float, default=6e-4, help="element size, m (6e-4: 21k nodes)")
    ap.add_argument("--last", type=int, default=30, help="how many of the last steps to print")
    add_out(ap, "packing_steps")
    ap.add_argument("--quick", action="store_true", help="the plate at 5e-3 (about 10 s)")
    a = ap.parse_args(argv)
    if a.quick:
        a.size = 5e-3
    with tee(a.out, "packing_steps.txt"):
        return _run(a)


def _run(a):
    """The benchmark itself (prints its figures)."""
    case = load_case(ROOT / "cases" / "plate_thermal.toml")
    case = dataclasses.replace(case, mesh=dataclasses.replace(case.mesh, params={**case.mesh.params, "size": a.size}),
                               output=dataclasses.replace(case.output, frames=0, orientation_frames=0))
    rows = []
    step0 = run_mod.OrientationRun._step

    def step(self, s, *args):   # the transport's counters around each step
        st = self.tr.stats
        before = (st.rate_evaluations, st.updates, st.newton_iterations, st.fallbacks, st.failed_solves)
        t0 = time.perf_counter()
        step0(self, s, *args)
        after = (st.rate_evaluations, st.updates, st.newton_iterations, st.fallbacks, st.failed_solves)
        rows.append((getattr(s, "phase", "fill"), s.index, s.dt, time.perf_counter() - t0,
                     *[x - y for x, y in zip(after, before)]))

    run_mod.OrientationRun._step = step
    print(f"load average before: {os.getloadavg()}", flush=True)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            summary = run_case(case, Path(tempfile.mkdtemp(prefix="moldfiber_packing_steps_")), progress=False)
    finally:
        run_mod.OrientationRun._step = step0
    print(f"nodes {summary['n_nodes']}, layers {summary['n_layers']}")
    print("| phase | step | dt s | wall s | rate evals | updates | Newton | fallbacks | failed |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows[-a.last:]:
        print(f"| {r[0]} | {r[1]} | {r[2]:.3g} | {r[3]:.2f} | {r[4]} | {r[5]} | {r[6]} | {r[7]} | {r[8]} |")
    pack = [r for r in rows if r[0] == "pack"]
    print(f"packing: {len(pack)} steps, {sum(r[3] for r in pack):.1f} s, {sum(r[4] for r in pack) / 1e6:.2f}M rate "
          f"evaluations, {sum(r[8] for r in pack)} failed local solves; fill: "
          f"{sum(r[4] for r in rows if r[0] == 'fill') / 1e6:.2f}M rate evaluations")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
