"""Thermal case files: the [thermal] and [packing] tables, their errors, and run_case end to end."""

import json
from pathlib import Path

import pytest

from moldfiber.pipeline.case import load_case, run_case

ROOT = Path(__file__).resolve().parent.parent

CASE = """
[mesh]
file = "{mesh}"
params = {{ size = 2.0e-3, L = 0.05, W = 0.01 }}
[mesh.thickness]
cavity = 2.0e-3
[material]
preset = "pbt_gf30"
[process]
flow_rate = 2.0e-6
melt_temperature = 533.15
{extra}
[numerics]
layers = 10
steps = 30
[output]
frames = 2
probes = {{ mid = [0.025, 0.005] }}
"""

THERMAL = """
[thermal]
mold_temperature = 353.15
[packing]
pressure_profile = [[0.0, 3.0e7], [2.0, 3.0e7]]
steps = 10
"""


def write(tmp_path, extra, name="case.toml"):
    p = tmp_path / name
    p.write_text(CASE.format(mesh=ROOT / "meshes" / "strip.py", extra=extra))
    return p


def test_thermal_case_runs_and_reports_the_energy_balance_and_packing(tmp_path):
    s = run_case(write(tmp_path, THERMAL + "\n[orientation]\nmodel = \"flow_dependent\"\n"), tmp_path / "out",
                 progress=False)
    on_disk = json.loads((tmp_path / "out" / "summary.json").read_text())
    th = on_disk["thermal"]
    assert abs(th["energy_balance_fill"]["relative_residual"]) < 1e-9
    assert th["energy_balance_fill"]["wall_J"] > 0 and th["energy_balance_fill"]["dissipation_J"] > 0
    mid = th["probes"]["mid"]
    assert len(mid["temperature_K"]) == 10 and 0 < mid["frozen_gap_fraction"] <= 1
    assert all(353.15 <= T < 540.0 for T in mid["temperature_K"])
    pk = on_disk["packing"]
    assert pk["n_steps"] >= 1 and len(pk["gate_flow_m3s"]) == pk["n_steps"]
    assert pk["mass_kg"][-1] > pk["mass0_kg"] and 0 < pk["volumetric_shrinkage"] < 0.2
    assert s["orientation"]["frozen_node_layers_last_step"] > 0
    assert "thermal" in s["time_split_s"]
    assert (tmp_path / "out" / "thermal.png").stat().st_size > 10_000


def test_isothermal_case_has_no_thermal_entry(tmp_path):
    s = run_case(write(tmp_path, ""), tmp_path / "out", progress=False)
    assert "thermal" not in s and "packing" not in s


@pytest.mark.parametrize("extra, match", [
    ("[packing]\npressure_profile = [[0.0, 3e7], [1.0, 3e7]]", r"\[packing\] needs a \[thermal\] table"),
    ("[thermal]\nhtc = 1000.0", "needs mold_temperature"),
    ("[thermal]\nmold_temperature = 353.15\nmold_temp = 1.0", "unknown key 'mold_temp' in \\[thermal\\]"),
    ("[thermal]\nmold_temperature = 353.15\n[packing]\nsteps = 3", "needs pressure_profile"),
])
def test_bad_thermal_tables_are_named(tmp_path, extra, match):
    with pytest.raises(ValueError, match=match):
        load_case(write(tmp_path, extra))


@pytest.mark.parametrize("extra, match", [
    ("[thermal]\nmold_temperature = 353.15\nmaterial = { density = 1340.0, heat_capacity = 1700.0, "
     "conductivity = 0.27 }", r"missing \['no_flow_temperature'\]"),
    ("[thermal]\nmold_temperature = -5.0", "mold_temperature must be a positive temperature"),
    ("[thermal]\nmold_temperature = 353.15\n[packing]\npressure_profile = [[1.0, 3e7]]", "pressure_profile must"),
])
def test_bad_thermal_values_are_named(tmp_path, extra, match):
    with pytest.raises(ValueError, match=match):
        run_case(write(tmp_path, extra), tmp_path / "out", progress=False)
