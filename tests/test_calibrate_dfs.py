"""RSC + IBOF fitted to the public direct-fiber-simulation shear data (Meyer et al. 2020).

The data stay in ``../shared/reference/dfs_shear_meyer2020`` beside the
repository (or ``$MOLDFIBER_DFS_DATA``): the ``dfs_data`` fixture; the tests
skip when the folder is absent. The
authors fitted the mean of the five seeds with a local least-squares
method (fiberoripy ``examples/fitting``): kappa 0.950548 / 0.817659 and CI
0.001714 / 0.004632 at 1 % / 10 %. Least squares on all five seeds has
the same minimiser as on their mean (equal time grids).

Convention: the fiberoripy ``rsc_ode`` of that fit scaled the diffusion by
``G = |D|_F = sqrt(D:D)``; moldfiber (DESIGN.md section 3) and today's
fiberoripy use ``gamma_dot = sqrt(2 D:D)``, larger by sqrt(2) in shear. The
published CI in moldfiber's convention is therefore CI / sqrt(2) (0.001212,
0.003275). kappa must come within 0.03 of the published value, CI of the
same order (a factor of 3) and, converted, within 5 %.
"""

from pathlib import Path

import numpy as np
import pytest

from moldfiber.io.materials import read_toml
from moldfiber.pipeline.calibrate import DataConfig, load_curves

from moldfiber.solvers.calibrate import (
    MEYER2020_XI,
    FitSettings,
    fit_model,
    load_meyer2020,
    zhang_aspect_ratio,
)

PUBLISHED = {1: {"CI": 0.001714, "kappa": 0.950548}, 10: {"CI": 0.004632, "kappa": 0.817659}}
FIT = {"CI": (1e-5, 0.1), "kappa": (0.05, 1.0)}

def test_shape_factor_is_the_authors():
    """Zhang's equivalent aspect ratio of the bead chain r_p = 4.431135 (fiberoripy's fit script)."""
    assert zhang_aspect_ratio(4.431135) == pytest.approx(3.700737, abs=1e-6)
    assert MEYER2020_XI == pytest.approx(0.863903, abs=1e-6)


def test_missing_data_folder_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="volfrac10 does not exist .*dfs_shear_meyer2020 folder"):
        load_meyer2020(10, tmp_path)


@pytest.mark.parametrize("volfrac", [1, 10])
def test_rsc_ibof_fit_matches_published(volfrac, dfs_data):
    curves = load_meyer2020(volfrac, dfs_data)
    assert len(curves) == 5 and np.allclose(curves[0].A0, np.diag([1.0, 0.0, 0.0]), atol=1e-12)
    r = fit_model(curves, "rsc", FIT, fixed={"xi": MEYER2020_XI}, closure="ibof",
                  settings=FitSettings(seed=0, uncertainty=None))
    pub = PUBLISHED[volfrac]
    assert abs(r.params["kappa"] - pub["kappa"]) < 0.03, f"kappa {r.params['kappa']:.4f}, published {pub['kappa']}"
    ratio = r.params["CI"] / pub["CI"]
    assert 1 / 3 < ratio < 3, f"CI {r.params['CI']:.3g}, published {pub['CI']}: not the same order"
    converted = pub["CI"] / np.sqrt(2.0)  # G = |D|_F in the authors' fit, sqrt(2 D:D) here
    assert abs(r.params["CI"] / converted - 1) < 0.05, f"CI {r.params['CI']:.5g}, published / sqrt(2) {converted:.5g}"
    assert r.rms < 0.1


@pytest.mark.slow
@pytest.mark.parametrize("volfrac", [1, 10])
def test_seed_spread_covers_kappa(volfrac, dfs_data):
    """Each seed fitted alone: the published kappa lies within 2 standard deviations of the seeds;
    the profile interval of the joint fit is finite (the data determine both parameters)."""
    r = fit_model(load_meyer2020(volfrac, dfs_data), "rsc", FIT, fixed={"xi": MEYER2020_XI},
                  settings=FitSettings(per_curve=True, seed=0))
    u, pub = r.uncertainty, PUBLISHED[volfrac]
    for p in FIT:
        assert u[p]["lower"] < r.params[p] < u[p]["upper"] and not u[p]["lower_at_bound"] and not u[p]["upper_at_bound"]
    assert abs(u["kappa"]["curve_mean"] - pub["kappa"]) < 2 * u["kappa"]["curve_std"]
    assert u["CI"]["curve_std"] > 0 and len(r.per_curve) == 5



def test_calibration_cases_find_their_data(dfs_data):
    """The shipped DFS calibration files name their data folder (``dfs_dir``, relative to the file)."""
    cases = sorted((Path(__file__).resolve().parents[1] / "cases" / "calibration").glob("dfs_rsc_*.toml"))
    assert len(cases) == 2
    for f in cases:
        data = DataConfig(**read_toml(f, "calibration file")["data"])
        if not (f.parent / data.dfs_dir).is_dir():
            pytest.skip(f"{f.name}: data folder {f.parent / data.dfs_dir} absent (a checkout outside the layout)")
        assert len(load_curves(data, f.parent)) == 5


def test_dfs_data_without_a_folder_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.delenv("MOLDFIBER_DFS_DATA", raising=False)
    with pytest.raises(ValueError, match="dfs_meyer2020 needs the data folder: dfs_dir"):
        load_curves(DataConfig(dfs_meyer2020=10), tmp_path)
