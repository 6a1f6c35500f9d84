"""The case pipeline: solver registry, keys a solver cannot honour, the config loader, one summary,
the output-folder marker, ``moldfiber --version``."""

import dataclasses
import json
from pathlib import Path

import pytest

import moldfiber
from moldfiber.cli import main
from moldfiber.pipeline import calibrate, case_config, case_sweep, dem, workflow
from moldfiber.pipeline.case import load_case, run_case
from moldfiber.pipeline.config import ConfigError, from_dict, table_fields
from moldfiber.pipeline.registry import SOLVERS, Solver, get_solver
from moldfiber.pipeline.summary import Summary

from conftest import section_case_text, strip_case_text

ROOT = Path(__file__).resolve().parents[1]

STRIP = strip_case_text()

SECTION = section_case_text(size=1.0e-3, length=0.008, steps=8)

VOLUME = f'''
[mesh]
file = "{(ROOT / 'meshes' / 'housing3d.py').as_posix()}"
params = {{ size = 4.0e-3 }}
[material]
preset = "pbt_gf30"
[process]
flow_rate = 2.0e-5
melt_temperature = 533.15
[numerics]
solver = "stokes_3d"
steps = 8
[orientation]
model = "flow_dependent"
'''


def _write(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_registry_holds_the_three_solvers_behind_one_interface():
    get_solver("hele_shaw")   # the built-in solvers register on first use
    assert {"hele_shaw", "stokes_2d", "stokes_3d"} <= set(SOLVERS)
    for name, solver in SOLVERS.items():
        assert isinstance(solver, Solver) and solver.name == name
    with pytest.raises(ValueError, match="unknown \\[numerics\\] solver 'shell'; valid solvers: hele_shaw"):
        get_solver("shell")


@pytest.mark.parametrize("base, old, new, key, solver", [
    (VOLUME, 'model = "flow_dependent"', 'model = "flow_dependent"\ntol = 1e-5', "[orientation] tol", "stokes_3d"),
    (VOLUME, 'model = "flow_dependent"', 'model = "flow_dependent"\ncoupling = "split"', "[orientation] coupling",
     "stokes_3d"),
    (VOLUME, 'model = "flow_dependent"', 'model = "flow_dependent"\nl_tol = 0.1', "[orientation] l_tol", "stokes_3d"),
    (VOLUME, 'model = "flow_dependent"', 'model = "flow_dependent"\nsymmetry = false', "[orientation] symmetry",
     "stokes_3d"),
    (VOLUME, "steps = 8", "steps = 8\n[stokes]\nwidth = 0.01", "[stokes] width", "stokes_3d"),
    (SECTION, "frames = 2", "frames = 2\n[orientation]\nsymmetry = false", "[orientation] symmetry", "stokes_2d"),
    (SECTION, "steps = 8", "steps = 8\nlayers = 10", "[numerics] layers", "stokes_2d"),
    (SECTION, "steps = 8", "steps = 8\npicard_tol = 1e-4", "[numerics] picard_tol", "stokes_2d"),
    (SECTION, "flow_rate = 1.0e-6", "flow_rate = 1.0e-6\nmax_pressure = 1e8", "[process] max_pressure", "stokes_2d"),
    (SECTION, "frames = 2", "frames = 2\nprobes = { a = [0.001, 0.0] }", "[output] probes", "stokes_2d"),
    (SECTION, "[material]", "[mesh.thickness]\ncavity = 2e-3\n[material]", "[mesh] thickness", "stokes_2d"),
    (STRIP, "frames = 3", "frames = 3\n[stokes]\nair_ratio = 1e-2", "[stokes] air_ratio", "hele_shaw"),
])
def test_a_key_the_solver_cannot_honour_names_key_solver_and_file(tmp_path, base, old, new, key, solver):
    assert old in base
    path = _write(tmp_path, base.replace(old, new))
    with pytest.raises(ValueError) as err:
        load_case(path)
    msg = str(err.value)
    assert f"{key} is not used by solver {solver}" in msg and str(path) in msg, msg


def test_thermal_under_stokes_is_an_error(tmp_path):
    text = SECTION.replace("flow_rate = 1.0e-6", "flow_rate = 1.0e-6\nmelt_temperature = 533.15")
    path = _write(tmp_path, text + "[thermal]\nmold_temperature = 353.15\n")
    with pytest.raises(ValueError, match="need \\[numerics\\] solver = \"hele_shaw\""):
        load_case(path)


def test_defaults_left_untouched_are_fine_and_set_keys_are_recorded(tmp_path):
    c = load_case(_write(tmp_path, VOLUME))
    assert c.orientation.tol == case_config.OrientationConfig().tol   # a default the 3D solver ignores
    assert {"orientation.model", "numerics.solver", "mesh.params"} <= c.given
    assert "orientation.tol" not in c.given


def test_config_loader_checks_types_and_names_key_table_and_file(tmp_path):
    path = _write(tmp_path, STRIP.replace("layers = 4", 'layers = "four"'))
    with pytest.raises(ConfigError, match=f"case file {path}: \\[numerics\\] layers must be an integer"):
        load_case(path)
    path = _write(tmp_path, STRIP.replace("switchover = 1.0", "switchover = true"), "b.toml")
    with pytest.raises(ValueError, match="\\[process\\] switchover must be a number"):
        load_case(path)
    path = _write(tmp_path, STRIP.replace('file = "', 'fil = "'), "c.toml")
    with pytest.raises(ValueError, match="unknown key 'fil' in \\[mesh\\]"):
        load_case(path)
    with pytest.raises(ValueError, match="workflow file x.toml: \\[dem\\] needs 'elongation'"):
        from_dict({"dem": {"shear": "a.toml"}, "case": {"file": "c.toml"}}, workflow.Workflow, path="x.toml",
                  kind="workflow file")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_case(tmp_path / "missing.toml")


def _docs(module):
    from sphinx.pycode import ModuleAnalyzer

    return ModuleAnalyzer.for_module(module.__name__).find_attr_docs()


@pytest.mark.parametrize("module", [case_config, workflow, calibrate, dem, case_sweep])
def test_every_config_field_has_a_field_doc(module):
    pytest.importorskip("sphinx")
    docs = _docs(module)
    classes = [c for c in vars(module).values() if isinstance(c, type) and dataclasses.is_dataclass(c)
               and c.__module__ == module.__name__]
    assert classes
    for cls in classes:
        for name in table_fields(cls):
            # an inherited field carries its doc where it is declared: in a base dataclass of the module
            owners = [k.__name__ for k in cls.__mro__ if (k.__name__, name) in docs]
            assert owners, f"{module.__name__}.{cls.__name__}.{name} has no #: doc"


def test_every_solver_writes_the_same_top_level_keys(tmp_path):
    common = {f.name for f in dataclasses.fields(Summary)} - {"extras"}
    hs = run_case(_write(tmp_path, STRIP), tmp_path / "hs", progress=False)
    st = run_case(_write(tmp_path, SECTION, "s.toml"), tmp_path / "st", progress=False)
    for s, sub in ((hs, {"hele_shaw", "weld_lines"}), (st, {"stokes"})):
        on_disk = json.loads(Path(s["vtk"]).with_name("summary.json").read_text())
        assert set(on_disk) == common | sub, sorted(set(on_disk) ^ (common | sub))
    assert hs["solver"] == "hele_shaw" and st["solver"] == "stokes_2d"
    assert hs["n_solves"] >= hs["n_steps"] and st["n_solves"] >= st["n_steps"]
    assert st["n_layers"] is None and hs["n_layers"] == 4


def test_run_refuses_a_folder_with_earlier_results_unless_overwrite(tmp_path, capsys):
    strip = _write(tmp_path, STRIP)
    other = _write(tmp_path, STRIP.replace("frames = 3", "frames = 2"), "other.toml")
    out = tmp_path / "out"
    assert main(["run", str(strip), "--out", str(out), "--no-progress"]) == 0
    marker = json.loads((out / "run.json").read_text())
    assert marker["case"] == str(strip) and "summary.json" in marker["files"]
    assert main(["run", str(strip), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"output folder {out} holds an earlier run of this case" in err and "--overwrite" in err
    assert main(["run", str(other), "--out", str(out), "--no-progress"]) == 2
    assert f"holds the results of case {strip}" in capsys.readouterr().err
    (out / "mine.txt").write_text("not a moldfiber output")
    assert len(list(out.glob("fill_*.vtu"))) == 3
    assert main(["run", str(other), "--out", str(out), "--no-progress", "--overwrite"]) == 0
    assert len(list(out.glob("fill_*.vtu"))) == 2          # no stale frame of the first run is left
    assert (out / "mine.txt").read_text() == "not a moldfiber output"
    assert json.loads((out / "run.json").read_text())["case"] == str(other)


def test_a_failed_run_leaves_a_marker_only_when_it_wrote_files(tmp_path):
    out = tmp_path / "out"
    bad = _write(tmp_path, STRIP.replace("mu = 500.0", "mu = -5.0"), "bad.toml")
    with pytest.raises(ValueError, match="mu must be positive"):
        run_case(bad, out, progress=False)
    assert not (out / "run.json").exists()          # nothing written: the folder is free again
    strip = _write(tmp_path, STRIP)

    def fail(step):
        if step.fill.mean() > 0.8:   # after the frames at 1/3 and 2/3 of the volume
            raise RuntimeError("stop at 80 %")

    with pytest.raises(RuntimeError, match="stop at 80 %"):
        run_case(strip, out, progress=False, on_step=[fail])
    assert list(out.glob("fill_*.vtu"))
    with pytest.raises(ValueError, match="holds an unfinished run of this case"):
        run_case(strip, out, progress=False)
    s = run_case(strip, out, progress=False, overwrite=True)
    assert s["filled_fraction"] == pytest.approx(1.0) and len(list(out.glob("fill_*.vtu"))) == 3


def test_version(capsys):
    with pytest.raises(SystemExit) as ex:
        main(["--version"])
    assert ex.value.code == 0
    assert capsys.readouterr().out.strip() == f"moldfiber {moldfiber.__version__}"
