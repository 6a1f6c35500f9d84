"""The Table-8 model comparison through the real pipeline (coarse plate, five real runs).

No µCT data are available, so the reference is one of the five runs' own
profiles: the comparison must give exactly zero for that model (the same
pipeline, the same file reader and interpolation) and clearly non-zero for
models with other kinetics. A test of the plumbing, not of the physics.
"""

import dataclasses
import shutil
from pathlib import Path

import pytest

from moldfiber.io.materials import orientation_sets
from moldfiber.pipeline.case import load_case
from moldfiber.pipeline.compare import TABLE8_COLUMNS, model_comparison

CASES = Path(__file__).resolve().parents[1] / "cases"


def test_model_comparison_runs_the_five_models_of_table8(tmp_path):
    case = load_case(CASES / "plate.toml")
    case = dataclasses.replace(case, mesh=dataclasses.replace(case.mesh, params={"size": 4e-3}),
                               output=dataclasses.replace(case.output, frames=0, orientation_frames=0),
                               # the preset's flow-dependent sets, as the case loader resolves them
                               orientation=dataclasses.replace(case.orientation,
                                                               params=orientation_sets(case.material.preset)))
    first = tmp_path / "first"
    from moldfiber.pipeline.case import run_case

    run_case(case, first, progress=False)            # the flow-dependent model: the case's own
    ref = tmp_path / "ref"
    ref.mkdir()
    for p in ("pos1", "pos2", "pos3"):
        shutil.copy(first / f"profile_{p}.csv", ref / f"{p}.csv")
    res = model_comparison(case, ref, tmp_path / "t8")
    table = res["table"]
    assert list(table) == list(TABLE8_COLUMNS)
    assert all(set(v) >= {"pos1", "pos2", "pos3", "mean"} for v in table.values())
    assert table["Flow-Dependent"]["mean"] == pytest.approx(0.0, abs=1e-8)
    for label in ("RSC", "MRD", "Elongation"):
        assert table[label]["mean"] > 0.01, (label, table[label])
    assert (tmp_path / "t8" / "table8.md").read_text().count("|") > 20
