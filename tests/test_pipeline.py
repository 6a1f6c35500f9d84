"""The orientation transport in a worker thread beside the fill: same results as in sequence."""

import dataclasses
from pathlib import Path

import meshio
import numpy as np
import pytest

import moldfiber.solvers.transport.run as run_mod
from moldfiber.pipeline.case import load_case, run_case

CASES = Path(__file__).resolve().parents[1] / "cases"
_INIT = run_mod.OrientationRun.__init__


def _coarse_plate():
    case = load_case(CASES / "plate.toml")
    return dataclasses.replace(case, mesh=dataclasses.replace(case.mesh, params={**case.mesh.params, "size": 3e-3}),
                               output=dataclasses.replace(case.output, frames=2, orientation_frames=2))


def _run(monkeypatch, tmp_path, pipeline, tag):
    def init(self, *a, **k):
        _INIT(self, *a, **{**k, "pipeline": pipeline})

    monkeypatch.setattr(run_mod.OrientationRun, "__init__", init)
    out = tmp_path / tag
    s = run_case(_coarse_plate(), out, progress=False)
    return s, meshio.read(out / "orientation_final.vtu").point_data["A"]


def test_pipelined_transport_gives_the_sequential_results_bit_for_bit(monkeypatch, tmp_path):
    s_seq, A_seq = _run(monkeypatch, tmp_path, False, "seq")
    s_par, A_par = _run(monkeypatch, tmp_path, True, "par")
    np.testing.assert_array_equal(A_par, A_seq)
    o_seq, o_par = s_seq["orientation"], s_par["orientation"]
    assert o_seq["pipelined_steps"] == 0 and o_seq["overlap_s"] == 0.0
    assert o_par["pipelined_steps"] >= o_par["n_steps"] - 1   # the first step may run inline
    assert o_par["stats"]["rate_evaluations"] == o_seq["stats"]["rate_evaluations"]
    for name in ("profile_pos1.csv", "profile_pos2.csv", "profile_pos3.csv"):
        assert (tmp_path / "par" / name).read_text() == (tmp_path / "seq" / name).read_text()
    t = s_par["time_split_s"]
    stages = t["flow"] + t["kinematics"] + t["orientation"] + t["orientation_output"] + t["other"]
    assert t["overlap"] >= 0.0 and t["other"] >= 0.0
    assert stages - t["overlap"] == pytest.approx(t["total"], rel=1e-9)


def test_an_error_in_the_worker_reaches_the_caller(monkeypatch, tmp_path):
    calls = []
    orig_step = run_mod.OrientationTransport.step

    def failing(self, *a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("kinetics blew up at step 3")
        return orig_step(self, *a, **k)

    monkeypatch.setattr(run_mod.OrientationTransport, "step", failing)
    with pytest.raises(RuntimeError, match="kinetics blew up at step 3"):
        run_case(_coarse_plate(), tmp_path, progress=False)


def test_kinematics_losing_their_symmetry_mid_fill_switch_to_all_layers(monkeypatch, tmp_path):
    """From the 20th step the lower layers' gradients are 1 % stronger: from there on every layer is
    computed (pipelined and in sequence alike, bit for bit)."""
    import moldfiber.solvers.hele_shaw.kinematics as kin

    orig = kin.layer_kinematics
    calls = []

    def skewed(*a, **k):
        u, L = orig(*a, **k)
        calls.append(1)
        if len(calls) >= 20:
            L[:, : L.shape[1] // 2] *= 1.01
        return u, L

    monkeypatch.setattr(kin, "layer_kinematics", skewed)
    runs = {}
    for pipeline in (False, True):
        calls.clear()
        runs[pipeline] = _run(monkeypatch, tmp_path, pipeline, f"skew{pipeline}")
    (s_seq, A_seq), (s_par, A_par) = runs[False], runs[True]
    np.testing.assert_array_equal(A_par, A_seq)
    for s in (s_seq, s_par):
        o = s["orientation"]
        assert o["skipped"]["mirrored_layers"] == 0
        assert "symmetry lost at step" in o["skipped"]["mirrored_note"]
