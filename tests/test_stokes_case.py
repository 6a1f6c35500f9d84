"""A Stokes section case through ``run_case``: outputs, their consistency, and bad case files named."""

import json

import meshio
import numpy as np
import pytest

from moldfiber.pipeline.case import load_case, run_case
from moldfiber.io.reference import read_reference

from conftest import section_case_text


CASE = section_case_text(size=5.0e-4, length=0.012, steps=20,
                         extra='[orientation]\nmodel = "flow_dependent"\nparams = { material = "pbt_gf30" }\n')


def _write(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_section_case_runs_and_writes_its_outputs(tmp_path):
    s = run_case(_write(tmp_path, CASE), tmp_path / "out", progress=False)
    out = tmp_path / "out"
    assert s["solver"] == "stokes_2d" and not s["short_shot"]
    # per unit width q = Q / width; the section is 12 x 2 mm
    assert s["fill_time_s"] == pytest.approx(0.012 * 0.002 / (1e-6 / 0.01), rel=1e-9)
    assert s["max_mass_error"] < 1e-12
    assert json.loads((out / "summary.json").read_text())["n_steps"] == s["n_steps"]
    m = meshio.read(out / "final.vtu")
    assert m.points.shape[1] == 3 and np.allclose(m.points[:, 1], 0.0)  # x-z section at y = 0
    A = m.point_data["A"].reshape(-1, 3, 3)
    assert np.allclose(np.trace(A, axis1=1, axis2=2), 1.0, atol=1e-8)
    # recorded where a node is wet at a step start: all but those a step fills from empty (-1)
    assert np.mean(m.point_data["mz_at_fill"] >= 0.0) > 0.9
    assert (out / "fill.pvd").exists() and len(list(out.glob("fill_*.vtu"))) == 2
    assert (out / "mz_pos1.png").stat().st_size > 0
    ref = read_reference(out / "orientation_pos1.csv")  # the compare tools read it back
    prof = next(iter(ref.values()))
    assert np.all(np.abs(prof.z_over_h) <= 0.5)


def test_bad_stokes_settings_are_named(tmp_path):
    with pytest.raises(ValueError, match="unknown \\[numerics\\] solver 'stokes'.*hele_shaw, stokes_2d, stokes_3d"):
        load_case(_write(tmp_path, CASE.replace('"stokes_2d"', '"stokes"')))
    with pytest.raises(ValueError, match="needs \\[stokes\\] width"):
        run_case(_write(tmp_path, CASE.replace("width = 0.01", "air_ratio = 1e-3"), "b.toml"), tmp_path / "o",
                 progress=False)
    with pytest.raises(ValueError, match="\\[stokes\\] domain must be one of 'auto', 'melt', 'cavity', got \"air\""):
        load_case(_write(tmp_path, CASE.replace("width = 0.01", "width = 0.01\ndomain = \"air\""), "e.toml"))
    with pytest.raises(ValueError, match="unknown key 'widht'"):
        load_case(_write(tmp_path, CASE.replace("width =", "widht ="), "c.toml"))
    with pytest.raises(ValueError, match="flow_rate"):
        run_case(_write(tmp_path, CASE.replace("flow_rate = 1.0e-6", "gate_pressure = 1.0e6"), "d.toml"),
                 tmp_path / "o", progress=False)
