"""``moldfiber workflow``: DEM virtual tests -> fitted flow-dependent sets -> the part simulation."""

import json
from pathlib import Path

import pytest

from moldfiber.cli import main
from moldfiber.io.materials import orientation_sets, read_toml

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.usefixtures("one_numba_thread")

DEM = '''[fiber]
length = 2.5e-4
diameter = 1e-5
[rve]
size = [6e-4, 6e-4, 6e-4]
volume_fraction = 0.02
seed = 2
A = [[0.45, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.45]]
[flow]
kind = "{kind}"
rate = 1.0
viscosity = 100.0
strain = {strain}
[output]
n_out = 9
'''


def _workflow(tmp_path, **over):
    (tmp_path / "shear.toml").write_text(DEM.format(kind="shear", strain=2.0))
    (tmp_path / "elong.toml").write_text(DEM.format(kind="elongation", strain=1.0))
    text = (f'[dem]\nshear = "shear.toml"\nelongation = "elong.toml"\n'
            f'[fit]\npopsize = 6\nelongation = {{ model = "folgar_tucker", fit = {{ CI = [1e-6, 0.1] }} }}\n'
            f'[case]\nfile = "{ROOT / "cases" / "strip.toml"}"\nsize = 4e-3\n')
    for k, v in over.items():
        text = text.replace(k, v)
    f = tmp_path / "wf.toml"
    f.write_text(text)
    return f


def test_workflow_runs_every_stage(tmp_path, capsys):
    f = _workflow(tmp_path)
    assert main(["workflow", str(f), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    s = json.loads((tmp_path / "out" / "workflow.json").read_text())
    st = s["stages"]
    assert set(st) == {"dem_shear", "dem_elongation", "calibration", "case"}
    assert st["dem_shear"]["fibers"] > 0 and st["dem_elongation"]["strain"] == pytest.approx(1.0)
    # the fitted file is what the case used: material layout, shear and elongation sets, DEM's xi
    mat = read_toml(st["calibration"]["file"], "material")
    assert set(mat["orientation"]) >= {"shear", "elongation"}
    assert mat["orientation"]["xi"] == pytest.approx(st["dem_shear"]["xi"])
    summary = json.loads((tmp_path / "out" / "case" / "summary.json").read_text())
    assert summary["orientation"]["params"] == orientation_sets(st["calibration"]["file"])
    assert (tmp_path / "out" / "case" / "orientation_final.vtu").is_file()
    assert "DEM shear" in capsys.readouterr().out


def test_workflow_bad_input_is_named(tmp_path, capsys):
    f = _workflow(tmp_path, **{"[case]": "[cases]"})
    assert main(["workflow", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "unknown table 'cases'" in capsys.readouterr().err
    f = _workflow(tmp_path, **{'shear = "shear.toml"': 'shear = "elong.toml"'})
    assert main(["workflow", str(f), "--out", str(tmp_path / "o2")]) == 2
    assert "needs 'shear'" in capsys.readouterr().err


@pytest.mark.slow
def test_dem_elongation_folgar_tucker_fit(tmp_path):
    """Seed section 3.3: a scalar diffusion (Folgar-Tucker) fits the DEM virtual elongation test.

    The seed's RVE (18.2 %) gave CI = 0.0019; the shipped case is at 4 % (what the RVE generator
    reaches so far), where fibers rarely interact: CI must come out positive but below the seed's
    range 0.001-0.003, and the fit must follow the DEM curve. Measured: CI 2.9e-4, rms 0.0019 (about 60 s).
    """
    from moldfiber.solvers.calibrate import FitSettings, fit_model
    from moldfiber.pipeline.workflow import _dem_stage

    curve, info = _dem_stage(ROOT / "cases" / "dem" / "elongation_small.toml", tmp_path, "elongation")
    r = fit_model([curve], "folgar_tucker", {"CI": (1e-6, 0.1)}, fixed={"xi": info["xi"]},
                  settings=FitSettings(popsize=8))
    ci = r.params["CI"]
    print(f"DEM elongation at vf {info['volume_fraction']:.3f}: Folgar-Tucker CI = {ci:.3g} (rms {r.rms:.4f})")
    assert 1e-6 < ci < 1e-3 and r.rms < 0.02
