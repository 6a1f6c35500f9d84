"""The command line on bad inputs and faults: an expected failure is one line on stderr naming the
file or setting (exit 2), a bug keeps its traceback and says where to report it (exit 1), Ctrl-C
exits 130 without a traceback; workflow and compare --models check every file before the first run."""

import errno
import re
from pathlib import Path

import numpy as np
import pytest

from moldfiber.cli import main

ROOT = Path(__file__).resolve().parents[1]
STRIP = ROOT / "meshes" / "strip.py"
DISK = ROOT / "meshes" / "disk.py"

CASE = """[mesh]
file = "{mesh}"
params = {params}
[mesh.thickness]
cavity = 2.0e-3
[material]
viscosity = {{ law = "newtonian", mu = 500.0 }}
[process]
{process}
switchover = 1.0
[numerics]
layers = 4
steps = 10
[output]
frames = 0
{extra}
"""

STRIP_PARAMS = '{ size = 5.0e-3, L = 0.1, W = 0.01, arrangement = "Right" }'


def write_case(tmp_path, name="case.toml", *, mesh=STRIP, params=STRIP_PARAMS, process="flow_rate = 1.0e-6",
               extra=""):
    f = tmp_path / name
    f.write_text(CASE.format(mesh=Path(mesh).as_posix(), params=params, process=process, extra=extra))
    return f


def one_line_error(capsys, code, argv, *patterns):
    """Run the CLI; assert exit ``code``, one stderr line without a traceback, matching every pattern."""
    assert main([str(a) for a in argv]) == code
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err, err
    assert "\n" not in err, err
    assert err.startswith("moldfiber: error: "), err
    for p in patterns:
        assert re.search(p, err), (p, err)
    return err


def calibration_file(tmp_path):
    f = tmp_path / "cal.toml"
    iso = np.eye(3).ravel() / 3.0
    np.savetxt(tmp_path / "a.csv", np.column_stack([[0.0, 1.0, 2.0], np.tile(iso, (3, 1))]), delimiter=",")
    f.write_text('[data]\nfiles = ["a.csv"]\nL = [[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]\n'
                 '[fit]\nmodel = "rsc"\nbounds = { CI = [1e-4, 0.1] }\n')
    return f


def commands(tmp_path):
    """argv (without --out) of run, dem, calibrate and demo."""
    return {"run": ["run", write_case(tmp_path)], "dem": ["dem", ROOT / "cases" / "dem" / "shear_small.toml"],
            "calibrate": ["calibrate", calibration_file(tmp_path)], "demo": ["demo"]}


# --- output folders --------------------------------------------------------------------------------

@pytest.mark.parametrize("command", ["run", "dem", "calibrate", "demo"])
def test_out_unwritable_names_the_folder(tmp_path, capsys, command):
    """``--out /sys/x``: sysfs is read-only even for root."""
    if not Path("/sys").is_dir():
        pytest.skip("no /sys")
    one_line_error(capsys, 2, [*commands(tmp_path)[command], "--out", "/sys/x"],
                   r"output folder /sys/x", r"permission denied", r"choose a folder you can write to")


@pytest.mark.parametrize("command", ["run", "dem", "calibrate", "demo"])
@pytest.mark.parametrize("sub", ["", "inner"])
def test_out_an_existing_file_names_the_folder(tmp_path, capsys, command, sub):
    f = tmp_path / "afile"
    f.write_text("not a folder")
    out = f / sub if sub else f
    one_line_error(capsys, 2, [*commands(tmp_path)[command], "--out", out],
                   re.escape(f"output folder {out}"), re.escape(str(f)) + " is a file, not a folder",
                   r"give a folder")


def test_permission_error_while_writing_names_the_output_folder(tmp_path, capsys, monkeypatch):
    """A PermissionError the early check cannot see (raised while the run writes)."""
    def denied(self, *a, **k):
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    case = write_case(tmp_path)
    monkeypatch.setattr(Path, "mkdir", denied)
    out = tmp_path / "o"
    one_line_error(capsys, 2, ["run", case, "--out", out],
                   re.escape(f"output folder {out}"), r"permission denied")


@pytest.mark.parametrize("exc_type", [FileExistsError, NotADirectoryError])
def test_file_in_the_way_while_writing_names_the_output_folder(tmp_path, capsys, monkeypatch, exc_type):
    def in_the_way(self, *a, **k):
        raise exc_type(errno.EEXIST, "File exists", str(self))

    case = write_case(tmp_path)
    monkeypatch.setattr(Path, "mkdir", in_the_way)
    out = tmp_path / "o"
    one_line_error(capsys, 2, ["run", case, "--out", out],
                   re.escape(f"output folder {out}"), r"is a file, not a folder")


def test_disk_full_is_one_line(tmp_path, capsys, monkeypatch):
    import os

    def full(src, dst, *a, **k):   # every result file is written to a temporary file, then moved into place
        raise OSError(errno.ENOSPC, "No space left on device", str(dst))

    case = write_case(tmp_path)
    monkeypatch.setattr(os, "replace", full)
    out = tmp_path / "o"
    one_line_error(capsys, 2, ["run", case, "--out", out],
                   re.escape(f"output folder {out}"), r"disk is full", r"free space")


def test_disk_full_in_demo(tmp_path, capsys, monkeypatch):
    import moldfiber.pipeline.demo as demo

    def full(out_dir, **kw):
        raise OSError(errno.ENOSPC, "No space left on device", str(Path(out_dir) / "demo.png"))

    monkeypatch.setattr(demo, "run_demo", full)
    one_line_error(capsys, 2, ["demo", "--out", tmp_path / "d"], r"output folder .*: the disk is full")


# --- input files -----------------------------------------------------------------------------------

@pytest.mark.parametrize("command, kind", [("run", "case file"), ("dem", "DEM case file"),
                                           ("workflow", "workflow file"), ("calibrate", "calibration file")])
def test_input_a_folder(tmp_path, capsys, command, kind):
    folder = tmp_path / "somefolder"
    folder.mkdir()
    one_line_error(capsys, 2, [command, folder, "--out", tmp_path / "o"],
                   re.escape(f"{kind} {folder} is a folder; give a .toml file"))


def test_mesh_size_zero(tmp_path, capsys):
    f = write_case(tmp_path, params='{ size = 0.0, L = 0.1, W = 0.01 }')
    # the case loader checks the element size before the mesh script runs
    one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"],
                   re.escape(f"case file {f}"), r"\[mesh\] params size must be a number > 0", r"got 0\.0")


def test_mesh_size_inf(tmp_path, capsys):
    f = write_case(tmp_path, params='{ size = inf }')
    one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"], re.escape(f"case file {f}"),
                   r"\[mesh\] params size must be a number > 0", r"got inf")


def test_misspelt_mesh_parameter_lists_the_valid_ones(tmp_path, capsys):
    f = write_case(tmp_path, params='{ size = 5.0e-3, arrangment = "Right" }')
    one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"], re.escape(str(STRIP)),
                   r"unknown parameter 'arrangment'", r"valid parameters: size, L, W, structured, arrangement")


def test_mesh_size_a_string_names_the_type(tmp_path, capsys):
    f = write_case(tmp_path, params='{ size = "2.5e-3" }')
    one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"], re.escape(f"case file {f}"),
                   r"\[mesh\] params size must be a number", r"got '2\.5e-3'")


def test_mesh_string_parameter_given_a_number(tmp_path, capsys):
    f = write_case(tmp_path, params='{ size = 5.0e-3, arrangement = 3 }')
    one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"], r"'arrangement' must be a string")


def test_mesh_script_syntax_error_names_file_and_line(tmp_path, capsys):
    script = tmp_path / "broken.py"
    script.write_text("import gmsh\n\n\ndef build(*, size=1e-3):\n    x = (\n")
    f = write_case(tmp_path, mesh=script, params="{ size = 1e-3 }")
    one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"], re.escape(str(script)),
                   r"syntax error at line 5")


def test_garbage_msh(tmp_path, capsys):
    msh = tmp_path / "garbage.msh"
    msh.write_text("garbage garbage\n")
    f = write_case(tmp_path, mesh=msh, params="{}")
    one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"], re.escape(str(msh)),
                   r"not a gmsh mesh file")


def test_disk_outer_radius_below_gate_radius(tmp_path, capsys):
    f = write_case(tmp_path, mesh=DISK, params="{ size = 4e-3, R = 0.001, r0 = 0.002 }")
    one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"], re.escape(str(DISK)),
                   r"R = 0\.001 m", r"r0 = 0\.002 m")


@pytest.mark.parametrize("process, key", [("flow_rate = inf", "flow_rate"), ("flow_rate = -1.0", "flow_rate"),
                                          ("gate_pressure = nan", "gate_pressure")])
def test_injection_not_finite(tmp_path, capsys, process, key):
    f = write_case(tmp_path, process=process)
    one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"], re.escape(str(f)), rf"\[process\] {key}")


@pytest.mark.parametrize("profile", ['"fast"', "[1.0, 2.0]", "[[0.0, inf]]", "[]"])
def test_flow_rate_profile_malformed(tmp_path, capsys, profile):
    f = write_case(tmp_path, process=f"flow_rate_profile = {profile}")
    err = one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"], re.escape(str(f)),
                         r"\[process\] flow_rate_profile")
    if profile != '"fast"':   # a string is refused by the case schema ("must be an array")
        assert "[[t_s, Q_m3s], ...]" in err


# --- the two kinds of failure and Ctrl-C -------------------------------------------------------------

def test_bug_keeps_the_traceback_and_says_where_to_report(tmp_path, capsys, monkeypatch):
    import moldfiber.pipeline.demo as demo

    def bug(out_dir, **kw):
        return 1 / 0

    monkeypatch.setattr(demo, "run_demo", bug)
    assert main(["demo", "--out", str(tmp_path / "d")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "ZeroDivisionError" in err
    assert re.search(r"bug in moldfiber.*moldfiber issue tracker", err.strip().splitlines()[-1])


def test_ctrl_c(tmp_path, capsys, monkeypatch):
    import moldfiber.pipeline.demo as demo

    def interrupted(out_dir, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(demo, "run_demo", interrupted)
    assert main(["demo", "--out", str(tmp_path / "d")]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "moldfiber: interrupted"


# --- whole chains are checked before the first run ---------------------------------------------------

def no_runs(monkeypatch):
    """Make every DEM, case and fit run fail the test."""
    import moldfiber.pipeline.case as case
    import moldfiber.pipeline.dem as dem

    def started(*a, **k):
        raise AssertionError("a run started before the inputs were checked")

    monkeypatch.setattr(dem, "run_virtual_test", started)
    monkeypatch.setattr(case, "run_case", started)


def workflow_file(tmp_path, *, case, fit=""):
    dem = ROOT / "cases" / "dem"
    elong = "elongation_small.toml"
    if fit is None:   # both DEM cases a shear test
        fit, elong = "", "shear_small.toml"
    f = tmp_path / "chain.toml"
    f.write_text(f'[dem]\nshear = "{(dem / "shear_small.toml").as_posix()}"\n'
                 f'elongation = "{(dem / elong).as_posix()}"\n{fit}\n'
                 f'[case]\nfile = "{Path(case).as_posix()}"\n')
    return f


ORIENT = '[orientation]\nmodel = "flow_dependent"\nparams = { material = "pbt_gf30" }\n'


@pytest.mark.parametrize("what", ["mesh parameter", "mesh build", "mesh missing", "case key", "no orientation",
                                  "fit bounds", "fit model", "DEM kind"])
def test_workflow_checks_the_end_of_the_chain_first(tmp_path, capsys, monkeypatch, what):
    no_runs(monkeypatch)
    case = write_case(tmp_path, extra=ORIENT)
    fit, patterns = "", []
    if what == "mesh parameter":
        case = write_case(tmp_path, params='{ size = 5e-3, arrangment = "Right" }', extra=ORIENT)
        patterns = [r"unknown parameter 'arrangment'"]
    elif what == "mesh build":
        case = write_case(tmp_path, mesh=DISK, params="{ size = 4e-3, R = 0.001, r0 = 0.002 }", extra=ORIENT)
        patterns = [re.escape(str(DISK)), r"R = 0\.001 m"]
    elif what == "mesh missing":
        case = write_case(tmp_path, mesh=tmp_path / "nope.py", params="{}", extra=ORIENT)
        patterns = [r"nope\.py does not exist"]
    elif what == "DEM kind":
        fit = None
        patterns = [r"\[dem\] elongation needs 'elongation'"]
    elif what == "case key":
        case = write_case(tmp_path, extra=ORIENT + "colour = 1\n")
        patterns = [re.escape(str(case)), r"colour"]
    elif what == "no orientation":
        case = write_case(tmp_path)
        patterns = [r"no \[orientation\] table"]
    elif what == "fit bounds":
        fit = '[fit]\nelongation = { model = "folgar_tucker", fit = { CI = [0.1, 1e-4] } }\n'
        patterns = [r"\[fit\] elongation", r"CI = \[0\.1, 0\.0001\]", r"low < high"]
    else:
        fit = '[fit]\nelongation = { model = "jeffery_typo" }\n'
        patterns = [r"\[fit\] elongation", r"jeffery_typo", r"valid: "]
    out = tmp_path / "wf"
    one_line_error(capsys, 2, ["workflow", workflow_file(tmp_path, case=case, fit=fit), "--out", out], *patterns)
    assert not (out / "dem_shear").exists()


def test_compare_models_checks_the_reference_positions_first(tmp_path, capsys, monkeypatch):
    from moldfiber.io.reference import write_orientation_profile

    no_runs(monkeypatch)
    case = write_case(tmp_path, extra='probes = { mid = [0.05, 0.005], end = [0.09, 0.005] }\n'
                                      '[orientation]\nmodel = "folgar_tucker"\nparams = { CI = 0.01 }\n')
    ref = tmp_path / "ref"
    ref.mkdir()
    z = np.linspace(-0.5, 0.5, 5)
    for pos in ("mid", "end", "zzz_far"):     # the bad one is the last
        write_orientation_profile(ref / f"{pos}.csv", z, eigenvalues=np.tile([0.6, 0.3, 0.1], (5, 1)))
    out = tmp_path / "t8"
    one_line_error(capsys, 2, ["compare", "--models", case, ref, "--out", out],
                   r"position\(s\) zzz_far", r"its probes: mid, end", re.escape(str(case)))
    assert not out.exists()


def test_compare_models_checks_the_case_mesh_first(tmp_path, capsys, monkeypatch):
    from moldfiber.io.reference import write_orientation_profile

    no_runs(monkeypatch)
    case = write_case(tmp_path, params='{ size = 0.0 }', extra='probes = { mid = [0.05, 0.005] }\n')
    ref = tmp_path / "mid.csv"
    write_orientation_profile(ref, np.linspace(-0.5, 0.5, 5), eigenvalues=np.tile([0.6, 0.3, 0.1], (5, 1)),
                              metadata={"position": "mid"})
    one_line_error(capsys, 2, ["compare", "--models", case, ref, "--out", tmp_path / "t8"],
                   r"\[mesh\] params size must be a number > 0", r"got 0\.0")


def test_verbose_adds_the_traceback_of_an_expected_failure(tmp_path, capsys):
    f = write_case(tmp_path, process="flow_rate = inf")
    assert main(["-v", "run", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("moldfiber: error: ")


def test_mesh_script_parameter_without_default(tmp_path, capsys):
    script = tmp_path / "needs.py"
    script.write_text("def build(*, size, width):\n    pass\n")
    f = write_case(tmp_path, mesh=script, params="{ size = 1e-3 }")
    one_line_error(capsys, 2, ["run", f, "--out", tmp_path / "o"], re.escape(str(script)),
                   r"parameter\(s\) width have no default")


def test_check_script_params_takes_numpy_values():
    from moldfiber.io.gmsh_loader import check_script_params

    check_script_params(STRIP, {"size": np.float64(4e-3), "structured": np.bool_(True),
                                "arrangement": np.str_("Right"), "L": 1})


@pytest.mark.parametrize("size, pattern", [(0.0, r"size = 0\.0"), (float("inf"), r"size = inf"),
                                           ("2.5e-3", r"parameter 'size' must be a number")])
def test_mesh_script_checks_its_parameters_when_called_directly(size, pattern):
    """Beside the case loader's check, the mesh loader names the script for a bad size (Python API)."""
    from moldfiber.io.mesh import load_mesh

    with pytest.raises(ValueError, match=pattern) as info:
        load_mesh(STRIP, params={"size": size})
    assert str(STRIP) in str(info.value)
