"""The calibration half of the seed's workflow (Figure 12) on synthetic virtual tests.

Stand-in for the DEM virtual tests until they exist: the shear test
(``L[0, 1] = G = 1/s``, 40 strains) and the planar elongation test
(``L = diag(e, -e, 0)``, e = 1/s, 4 s) are simulated with the flow-dependent
model and the PBT-GF30 sets of the seed (Table 7), seeded noise is added,
the curves are written as CSV, and a flow-dependent calibration file
fits both sets back and writes ``out_dir/pbt_chain.toml`` (material layout) with
JSON reports and PNGs; the generated inputs go to ``out_dir/inputs``.

Run: ``python cases/calibration/synthetic_chain.py out/synthetic_chain`` (about 10-20 s on 2 cores).
Replace the CSV files by DEM output (time, 9 components) to calibrate for real.
"""

import sys
from pathlib import Path

import numpy as np

from moldfiber.io.materials import orientation_sets
from moldfiber.pipeline.calibrate import run_config
from moldfiber.solvers.ode import integrate_history

SHEAR = [[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
ELONG = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 0.0]]
CONFIG = """# flow-dependent calibration of synthetic virtual tests (written by synthetic_chain.py)
[flow_dependent]
xi = 1.0
closure = "ibof"
seed = 0
uncertainty = "{uncertainty}"

[shear.data]
files = ["shear.csv"]
L = {shear}
A0 = [[0.3333333333333333, 0.0, 0.0], [0.0, 0.3333333333333333, 0.0], [0.0, 0.0, 0.3333333333333334]]

[shear.fit]
model = "pard_rsc"
bounds = {{ CI = [1e-4, 0.1], omega = [0.5, 1.0], kappa = [0.05, 1.0] }}

[elongation.data]
files = ["elongation.csv"]
L = {elong}
A0 = [[0.3333333333333333, 0.0, 0.0], [0.0, 0.3333333333333333, 0.0], [0.0, 0.0, 0.3333333333333334]]

[elongation.fit]
model = "folgar_tucker"
bounds = {{ CI = [1e-4, 0.1] }}
"""


def write_curves(out, noise=0.002, seed=0):
    """Synthetic shear and elongation A(t) as CSV (t, A11 ... A33) in ``out``."""
    rng = np.random.default_rng(seed)
    A0 = np.eye(3) / 3.0
    for name, L, t in (("shear", SHEAR, np.linspace(0.0, 40.0, 161)), ("elongation", ELONG, np.linspace(0.0, 4.0, 81))):
        A = integrate_history(A0, np.array(L), t, model="flow_dependent", **orientation_sets("pbt_gf30"), rtol=1e-10, atol=1e-12)
        e = rng.normal(scale=noise, size=A.shape)
        e = 0.5 * (e + np.swapaxes(e, 1, 2))
        e -= np.eye(3) * (np.trace(e, axis1=1, axis2=2) / 3.0)[:, None, None]
        A[1:] += e[1:]
        np.savetxt(out / f"{name}.csv", np.column_stack([t, A.reshape(-1, 9)]), delimiter=",",
                   header="t A11 A12 A13 A21 A22 A23 A31 A32 A33")


def run(out_dir, uncertainty="profile", noise=0.002):
    """Write the curves and the calibration file into ``out_dir/inputs``, fit, return ``run_config``'s summary."""
    out = Path(out_dir)
    inputs = out / "inputs"
    inputs.mkdir(parents=True, exist_ok=True)
    write_curves(inputs, noise=noise)
    cfg = inputs / "pbt_chain.toml"
    cfg.write_text(CONFIG.format(uncertainty=uncertainty, shear=SHEAR, elong=ELONG))
    return run_config(cfg, out)


if __name__ == "__main__":
    summary = run(sys.argv[1] if len(sys.argv) > 1 else "out/synthetic_chain")
    print(summary["params"])
    print(summary["files"])
