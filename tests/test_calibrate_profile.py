"""``calibrate --profile``: fit a case's orientation parameters to a through-thickness profile.

Reference: a profile the same case made with a known parameter (a manufactured measurement);
the fit must recover the parameter inside its reported interval, and a repeated fit must take
every run from the cache.
"""

import json

import numpy as np

from conftest import strip_case_text
from moldfiber.pipeline.calibrate_profile import fit_profiles
from moldfiber.pipeline.case import run_case

CI_TRUE = 0.01


def _case(tmp_path, ci):
    text = strip_case_text(size=5e-3, layers=8, steps=10, output="probes = { mid = [0.05, 0.005] }",
                           extra=f"""
[orientation]
model = "folgar_tucker"
closure = "ibof"
params = {{ CI = {ci}, xi = 1.0 }}
""")
    path = tmp_path / f"case_{ci}.toml"
    path.write_text(text)
    return path


def test_fit_recovers_a_known_parameter_and_caches_runs(tmp_path):
    run_case(_case(tmp_path, CI_TRUE), tmp_path / "truth", progress=False)
    measured = tmp_path / "truth" / "profile_mid.csv"
    start = _case(tmp_path, 0.05)   # the case to fit starts elsewhere
    kw = dict(bounds={"CI": (1e-3, 0.1)}, popsize=3, maxiter=3, n_profile=3, progress=False)
    rep = fit_profiles(start, {"mid": measured}, tmp_path / "fit", **kw)
    ci = rep["fitted"]["CI"]
    assert abs(np.log(ci / CI_TRUE)) < 0.25, rep["fitted"]
    iv = rep["intervals"]["CI"]
    assert iv["lower"] <= CI_TRUE <= iv["upper"]
    # (differential evolution proposes a point twice at times: the cache answers the second)
    assert rep["rmsd"] < 0.01 and rep["failed_runs"] == 0 and 0 < rep["runs"] <= rep["evaluations"]
    saved = json.loads((tmp_path / "fit" / "calibration_profile.json").read_text())
    assert saved["fitted"] == rep["fitted"]
    assert "[orientation.params]" in (tmp_path / "fit" / "fitted_params.toml").read_text()
    again = fit_profiles(start, {"mid": measured}, tmp_path / "fit", **kw)
    assert again["runs"] == 0 and again["fitted"] == rep["fitted"]   # every run from the cache


def test_cli_errors_name_the_argument(tmp_path, capsys):
    from moldfiber.cli import main

    case = _case(tmp_path, 0.05)
    assert main(["calibrate", str(case), "--profile", "mid=/nonexistent.csv", "--out", str(tmp_path / "o")]) != 0
    err = capsys.readouterr().err
    assert "/nonexistent.csv" in err and "Traceback" not in err
    measured = tmp_path / "m.csv"
    measured.write_text("z_over_h,a11,a22,a33\n-0.5,0.8,0.1,0.1\n0.5,0.8,0.1,0.1\n")
    assert main(["calibrate", str(case), "--profile", f"mid={measured}", "--fit", "CI=a:b", "--out",
                 str(tmp_path / "o2")]) != 0
    assert "--fit CI=a:b" in capsys.readouterr().err
