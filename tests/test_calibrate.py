"""Calibration: the batched kernel, synthetic recovery, outputs cases read, bad input.

Synthetic data come from the integrator with known parameters plus seeded
white noise; the fit must recover them within its stated (profile)
uncertainty. The DFS data tests are in ``test_calibrate_dfs.py``.
"""

import json

import numpy as np
import pytest
from conftest import TYPICAL

from moldfiber.solvers.calibrate import FitSettings, Objective, fit_model, make_curve, read_curve_csv
from moldfiber.solvers.calibrate.flow_dependent import fit_flow_dependent
from moldfiber.post.calibration_plots import write_flow_dependent_outputs, write_outputs
from moldfiber.solvers.calibrate.kernel import dopri_dense
from moldfiber.pipeline.case import OrientationConfig
from moldfiber.io.materials import load_material, orientation_sets, read_toml
from moldfiber.physics.models import MODELS
from moldfiber.solvers.ode import integrate, integrate_history
from moldfiber.physics.kinetics import resolve

SHEAR = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # L[0, 1] = G = 1/s
ELONG = np.diag([1.0, -1.0, 0.0])  # planar elongation, e = 1/s
ISO = np.eye(3) / 3.0
TIGHT = dict(rtol=1e-10, atol=1e-12)


def synthetic(model, params, L=SHEAR, t_end=30.0, n=61, noise=0.0, rng=None, A0=ISO, name="syn"):
    t = np.linspace(0.0, t_end, n)
    A = integrate_history(A0, L, t, model=model, **params, **TIGHT)
    if noise:
        e = rng.normal(scale=noise, size=A.shape)
        e = 0.5 * (e + np.swapaxes(e, -1, -2))
        e -= np.eye(3) * np.trace(e, axis1=-2, axis2=-1)[:, None, None] / 3.0
        e[0] = 0.0
        A = A + e
    return make_curve(t, A, L, A0=A0, name=name)


def test_kernel_matches_integrate_history_per_point():
    """One batch, each point its own model parameters and flow = integrate_history point by point."""
    sets = [("rsc", {"CI": 0.004, "kappa": 0.8, "xi": 0.86}, SHEAR), ("rsc", {"CI": 0.02, "kappa": 0.3}, ELONG),
            ("pard_rsc", {"CI": 0.012, "omega": 0.65, "kappa": 0.28}, SHEAR)]
    times = np.array([0.0, 0.3, 1.7, 5.0, 12.5])
    P = np.stack([resolve(m, "ibof", **p).P for m, p, _ in sets])
    L = np.stack([s[2] for s in sets])
    A0 = np.repeat(ISO[None], 3, axis=0)
    out = np.empty((3, times.size, 3, 3))
    stats = np.zeros((3, 4), dtype=np.int64)
    dopri_dense(A0, L, P, resolve("rsc", CI=0.0, kappa=1.0).closure, False, times, 1e-10, 1e-12, 1e-10,
                100000, out, stats)
    assert not stats[:, 3].any()
    for k, (m, p, Lk) in enumerate(sets):
        ref = integrate_history(ISO, Lk, times, model=m, **p, **TIGHT)
        err = np.abs(out[k] - ref).max()
        assert err < 1e-7, f"point {k} ({m}): dense output differs from integrate_history by {err:.2e}"


def test_curves_with_one_flow_share_one_integration(rng):
    c = [synthetic("rsc", {"CI": 0.01, "kappa": 0.5}, noise=0.01, rng=rng, name=f"s{k}") for k in range(5)]
    obj = Objective(c, "rsc", ("CI", "kappa"), {})
    assert len(obj.groups) == 1
    J = obj(np.array([[0.01, 0.5], [0.02, 0.5]]))
    assert obj.n_evals == 2 and J[0] < J[1]


def test_rsc_recovered_within_stated_uncertainty(rng):
    true = {"CI": 0.006, "kappa": 0.5}
    curves = [synthetic("rsc", true, noise=0.005, rng=rng, name=f"seed{k}") for k in range(3)]
    r = fit_model(curves, "rsc", {"CI": (1e-4, 0.1), "kappa": (0.05, 1.0)}, settings=FitSettings(seed=1))
    for p, v in true.items():
        u = r.uncertainty[p]
        assert not (u["lower_at_bound"] or u["upper_at_bound"]), f"{p}: profile reaches a bound: {u}"
        assert u["lower"] < r.params[p] < u["upper"]
        z = abs(r.params[p] - v) / u["sigma"]
        assert z < 3.0, f"{p}: fitted {r.params[p]:.5g}, true {v}, sigma {u['sigma']:.3g}: {z:.2f} sigma away"
    assert abs(r.rms - 0.005 * np.sqrt(2 / 3)) < 0.002  # rms misfit ~ the noise of a symmetric traceless tensor
    assert r.n_evals > r.optimizer["de_evals"] > 0 and r.wall_time_s > 0


@pytest.mark.parametrize("model", sorted(MODELS))
def test_every_registry_model_refits_one_parameter(model):
    """Noise-free data of each model; its first parameter (xi for jeffery) is recovered."""
    spec = MODELS[model]
    params = {p: TYPICAL[p] for p in spec.required}
    name = spec.required[0] if spec.required else "xi"
    true = params.pop(name) if name in params else 0.9
    lo, hi = (0.5 * true, 2.0 * true) if name != "kappa" else (0.1, 1.0)
    if name == "b1":
        params.update({k: TYPICAL[k] for k in spec.optional})
    c = synthetic(model, {**params, name: true}, t_end=10.0, n=21)
    r = fit_model([c], model, {name: (lo, min(hi, 1.0) if name == "xi" else hi)}, fixed=params,
                  settings=FitSettings(popsize=8, uncertainty=None))
    assert abs(r.params[name] - true) < 1e-3 * abs(true), f"{model}: {name} = {r.params[name]}, true {true}"


def test_outputs_are_read_by_cases(tmp_path, rng):
    c = synthetic("rsc", {"CI": 0.01, "kappa": 0.4, "xi": 0.9}, noise=0.003, rng=rng)
    r = fit_model([c], "rsc", {"CI": (1e-4, 0.1), "kappa": (0.05, 1.0)}, fixed={"xi": 0.9},
                  settings=FitSettings(popsize=8))
    files = write_outputs(tmp_path / "out", r, [c])
    table = read_toml(files["toml"], "fit file")["orientation"]
    cfg = OrientationConfig(**table)
    assert cfg.model == "rsc" and cfg.params["xi"] == 0.9
    A = integrate(ISO, SHEAR, 30.0, model=cfg.model, closure=cfg.closure, **cfg.params)
    assert np.abs(A - c.A[-1]).max() < 0.02
    rep = json.loads((tmp_path / "out" / "fit.json").read_text())
    for key in ("params", "uncertainty", "objective", "n_evals", "wall_time_s"):
        assert key in rep
    assert (tmp_path / "out" / "fit.png").stat().st_size > 1000


def test_flow_dependent_chain_recovers_both_sets(tmp_path):
    """Synthetic shear (L[0, 1] = G) and planar elongation curves of known sets -> the parameter file."""
    known = {"xi": 1.0, "shear": {"CI": 0.012, "kappa": 0.28, "omega": 0.65},
             "elongation": {"CI": 0.0019, "kappa": 1.0, "D1": 1.0, "D2": 1.0, "D3": 1.0}}
    shear = synthetic("flow_dependent", known, t_end=40.0, n=41, name="shear")
    elong = synthetic("flow_dependent", known, L=ELONG, t_end=4.0, n=41, name="elongation")
    out = fit_flow_dependent([shear], [elong], xi=1.0, settings=FitSettings(popsize=6, uncertainty=None))
    out["files"] = write_flow_dependent_outputs(tmp_path, out, [shear], [elong])
    got = out["params"]
    for k in ("CI", "kappa", "omega"):
        assert abs(got["shear"][k] - known["shear"][k]) < 1e-3 * known["shear"][k], (k, got["shear"])
    assert abs(got["elongation"]["CI"] - 0.0019) < 2e-6, got["elongation"]
    path = out["files"]["toml"]
    sets = orientation_sets(path)  # the preset reader takes the file
    assert sets["shear"]["D2"] == pytest.approx(0.65, rel=1e-3) and load_material(path)["name"] == "flow_dependent"
    for c in (shear, elong):
        A = integrate_history(ISO, c.L, c.times, model="flow_dependent", **sets, **TIGHT)
        assert np.abs(A - c.A).max() < 1e-4


def test_csv_round_trip_9_and_6_columns(tmp_path, rng):
    c = synthetic("rsc", {"CI": 0.01, "kappa": 0.4}, noise=0.002, rng=rng)
    nine = np.column_stack([c.times, c.A.reshape(-1, 9)])
    np.savetxt(tmp_path / "nine.csv", nine, delimiter=",")
    six = np.column_stack([c.times, c.A[:, [0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]])
    np.savetxt(tmp_path / "six.csv", six, header="t A11 A22 A33 A12 A13 A23", comments="")
    for f in ("nine.csv", "six.csv"):
        d = read_curve_csv(tmp_path / f, SHEAR)
        assert np.allclose(d.A, c.A, atol=1e-15) and np.allclose(d.times, c.times)


def test_bad_input_is_a_clear_error(tmp_path):
    c = synthetic("rsc", {"CI": 0.01, "kappa": 0.4}, n=11)
    with pytest.raises(ValueError, match="valid models: .*rsc"):
        fit_model([c], "rcs", {"CI": (1e-4, 0.1)})
    with pytest.raises(ValueError, match="kappa.*valid range.*\\(0, 1\\]"):
        fit_model([c], "rsc", {"CI": (1e-4, 0.1), "kappa": (0.1, 1.5)})
    with pytest.raises(ValueError, match="cannot fit omega; fittable parameters: xi, CI, kappa"):
        fit_model([c], "rsc", {"omega": (0.1, 0.9)}, fixed={"CI": 0.01, "kappa": 0.5})
    with pytest.raises(ValueError, match="low < high"):
        fit_model([c], "rsc", {"CI": (0.1, 0.01)}, fixed={"kappa": 0.5})
    with pytest.raises(ValueError, match="missing parameter.*kappa"):
        fit_model([c], "rsc", {"CI": (1e-4, 0.1)})
    with pytest.raises(ValueError, match="fit_flow_dependent"):
        fit_model([c], "flow_dependent", {"CI": (1e-4, 0.1)})
    with pytest.raises(ValueError, match="unknown component 'A14'"):
        fit_model([c], "rsc", {"CI": (1e-4, 0.1)}, fixed={"kappa": 0.5}, components=["A11", "A14"])
    bad = tmp_path / "bad.csv"
    np.savetxt(bad, np.zeros((4, 5)), delimiter=",")
    with pytest.raises(ValueError, match=f"curve file {bad}: expected 10 columns .* or 7 columns .* got 5"):
        read_curve_csv(bad, SHEAR)
    with pytest.raises(ValueError, match="not a branch of the flow-dependent model; valid branch models"):
        fit_flow_dependent([c], [c], elongation={"model": "mrd", "fit": {"CI": (1e-4, 0.1)}})


def _case_module(name):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "cases" / "calibration" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"calibration_case_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_synthetic_chain_case_recovers_table7(tmp_path):
    """cases/calibration/synthetic_chain.py: CSV curves -> calibration file -> flow-dependent file."""
    out = _case_module("synthetic_chain").run(tmp_path, uncertainty="none")
    p = out["params"]
    t7 = {"CI": 0.012, "omega": 0.65, "kappa": 0.28}
    for k, v in t7.items():
        assert abs(p["shear"][k] - v) < 0.02 * v, f"shear {k} = {p['shear'][k]:.5g}, Table 7: {v}"
    assert abs(p["elongation"]["CI"] - 0.0019) < 0.05 * 0.0019, p["elongation"]
    sets = orientation_sets(out["files"]["toml"])
    assert sets["elongation"]["kappa"] == 1.0 and sets["shear"]["D1"] == 1.0


def test_calibration_file_errors(tmp_path):
    from moldfiber.pipeline.calibrate import run_config

    f = tmp_path / "c.toml"
    f.write_text('[data]\ndfs_meyer2020 = 10\n[fit]\nmodel = "rsc"\nbounds = {CI = [1e-4, 0.1]}\nbogus = 1\n')
    with pytest.raises(ValueError, match=f"calibration file {f}: unknown key 'bogus' in \\[fit\\]; valid keys"):
        run_config(f, tmp_path / "out")
    with pytest.raises(ValueError, match="never into the inputs"):
        run_config(f, tmp_path)
    f.write_text('[data]\nfiles = ["a.csv"]\n[fit]\nmodel = "rsc"\nbounds = {CI = [1e-4, 0.1]}\n')
    with pytest.raises(ValueError, match="files need the velocity gradient L"):
        run_config(f, tmp_path / "out")


def test_calibrate_command(tmp_path, rng, capsys):
    """``moldfiber calibrate`` (the CLI entry point) on a CSV curve and a calibration file."""
    from moldfiber.cli import main

    c = synthetic("rsc", {"CI": 0.01, "kappa": 0.4}, noise=0.002, rng=rng)
    np.savetxt(tmp_path / "a.csv", np.column_stack([c.times, c.A.reshape(-1, 9)]), delimiter=",")
    f = tmp_path / "cal.toml"
    f.write_text('[data]\nfiles = ["a.csv"]\nL = [[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]\n'
                 'A0 = [[0.3333333333333333, 0.0, 0.0], [0.0, 0.3333333333333333, 0.0], [0.0, 0.0, 0.3333333333333334]]\n'
                 '[fit]\nmodel = "rsc"\nbounds = { CI = [1e-4, 0.1], kappa = [0.05, 1.0] }\npopsize = 8\n'
                 'uncertainty = "none"\n')
    assert main(["calibrate", str(f), "--out", str(tmp_path / "out")]) == 0
    assert "wrote toml" in capsys.readouterr().out
    assert main(["calibrate", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o2")]) == 2
    assert "missing.toml" in capsys.readouterr().err
    table = read_toml(tmp_path / "out" / "cal.toml", "fit")["orientation"]
    assert abs(table["params"]["kappa"] - 0.4) < 0.02


def test_undetermined_parameter_is_flagged(rng):
    """CI far below what noisy data can resolve: its profile interval reaches the lower bound."""
    c = synthetic("folgar_tucker", {"CI": 1e-6}, t_end=10.0, n=41, noise=0.01, rng=rng)
    r = fit_model([c], "folgar_tucker", {"CI": (1e-7, 0.1)}, settings=FitSettings(popsize=10))
    u = r.uncertainty["CI"]
    assert u["lower_at_bound"] and u["lower"] == pytest.approx(1e-7) and not u["upper_at_bound"]
    assert u["upper"] < 1e-3


@pytest.mark.parametrize("n", [1, 2, 3])
def test_curve_without_data_after_t0_is_an_error(n):
    """A one-row curve (t = 0 only) fits anything with rms 0: refused, naming the curve and its count."""
    c = synthetic("folgar_tucker", {"CI": 0.01}, t_end=1.0, n=n, name="short")
    with pytest.raises(ValueError, match=f"curve 'short' has {n - 1} data point\\(s\\) after t = 0 "
                                         f"\\({n} in all\\); a fit needs at least 3"):
        fit_model([c], "folgar_tucker", {"CI": (1e-4, 0.1)})
    with pytest.raises(ValueError, match="min_points must be >= 1"):
        FitSettings(min_points=0)


def test_parameter_at_its_bound_warns_and_is_reported(tmp_path, rng):
    """CI = 0.05 with bounds (1e-4, 0.01): the fit ends on the upper bound, a FitWarning says so."""
    from moldfiber.solvers.calibrate import FitWarning
    c = synthetic("folgar_tucker", {"CI": 0.05}, t_end=10.0, n=21)
    with pytest.warns(FitWarning, match="CI = 0.01 is at its upper bound 0.01"):
        r = fit_model([c], "folgar_tucker", {"CI": (1e-4, 0.01)}, settings=FitSettings(popsize=6, n_profile=3))
    assert any("at its upper bound" in w for w in r.warnings)
    assert any("profile interval of CI reaches its upper bound" in w for w in r.warnings)
    files = write_outputs(tmp_path, r, [c])
    from pathlib import Path
    assert json.loads(Path(files["json"]).read_text())["warnings"] == r.warnings


def test_well_determined_fit_has_no_warnings(rng):
    import warnings
    c = synthetic("folgar_tucker", {"CI": 0.01}, t_end=10.0, n=21)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        r = fit_model([c], "folgar_tucker", {"CI": (1e-4, 0.1)}, settings=FitSettings(popsize=6, n_profile=3))
    assert r.warnings == [] and r.params["CI"] == pytest.approx(0.01, rel=1e-3)


@pytest.mark.parametrize("model", ["iard_rpr", "pard_rpr"])
def test_rpr_alpha_and_ci_are_refitted(model):
    """Noise-free shear data of an RPR model: the retardance alpha and CI are recovered together."""
    spec = MODELS[model]
    true = {p: TYPICAL[p] for p in spec.required}
    true["alpha"] = 0.7
    fixed = {k: v for k, v in true.items() if k not in ("alpha", "CI")}
    c = synthetic(model, true, t_end=20.0, n=41)
    r = fit_model([c], model, {"CI": (1e-3, 0.05), "alpha": (0.3, 0.95)}, fixed=fixed,
                  settings=FitSettings(popsize=8, uncertainty=None))
    for p in ("CI", "alpha"):
        assert abs(r.params[p] - true[p]) < 1e-3 * true[p], f"{model}: {p} = {r.params[p]}, true {true[p]}"
