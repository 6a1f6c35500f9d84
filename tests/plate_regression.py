"""The plate-profile regression setting, shared by the test and the script that regenerates its reference.

Regenerate the stored reference (after a change that is meant to move the
profiles, say why in the commit):

    python tests/plate_regression.py

It runs ``cases/plate.toml`` at the coarse regression mesh below and writes
``tests/data/plate_profiles_regression.csv``.
"""

import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "data" / "plate_profiles_regression.csv"
SIZE = 2.0e-3          # m, coarse so that the test takes seconds
COLUMNS = ("a11", "a22", "a33", "a12", "a13", "a23")


def run(out_dir):
    """Run the plate at the regression setting; returns (summary, {probe: profile dict})."""
    from moldfiber.pipeline.case import load_case, run_case
    from moldfiber.io.orientation_output import read_profile

    case = load_case(ROOT / "cases" / "plate.toml")
    case = dataclasses.replace(
        case, mesh=dataclasses.replace(case.mesh, params={**case.mesh.params, "size": SIZE}),
        output=dataclasses.replace(case.output, frames=0, orientation_frames=0))
    s = run_case(case, out_dir, progress=False)
    return s, {p: read_profile(Path(out_dir) / f"profile_{p}.csv") for p in ("pos1", "pos2", "pos3")}


def write_reference(profiles, path=REFERENCE):
    lines = ["# REGRESSION GUARD, not an independent reference: moldfiber's own plate profiles at the",
             f"# regression setting of tests/plate_regression.py (plate.toml, size {SIZE} m).",
             "# Regenerate: python tests/plate_regression.py",
             "probe,z_over_h," + ",".join(COLUMNS)]
    for p, prof in profiles.items():
        for k in range(len(prof["z_over_h"])):
            lines.append(",".join([p, f"{prof['z_over_h'][k]:.10g}"] + [f"{prof[c][k]:.10g}" for c in COLUMNS]))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def read_reference(path=REFERENCE):
    rows = [ln.split(",") for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    head, rows = rows[0], rows[1:]
    out = {}
    for r in rows:
        out.setdefault(r[0], []).append([float(v) for v in r[1:]])
    return {p: dict(zip(head[1:], np.array(v).T)) for p, v in out.items()}


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        summary, profiles = run(tmp)
    write_reference(profiles)
    print(f"wrote {REFERENCE} ({summary['n_nodes']} nodes, {summary['n_steps']} steps, "
          f"{summary['wall_time_s']:.1f} s)", file=sys.stderr)
