"""The case builder and the free-fiber reference of benchmarks/dem_studies.py (no study is run).

The fiber-length study must keep the volume fraction (the seed paper's section 3.2 did), its
periodic x edge must pass the neighbour search's unique-minimum-image rule at every length,
and the interactions' share is measured against the run's own fibers without interactions,
which must follow the analytic planar-elongation orbit ``tan phi = tan phi0 exp(-2 xi e t)``.
"""

import importlib.util
import tomllib
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from moldfiber.solvers.dem.neighbours import find_pairs
from moldfiber.pipeline.dem import load_case

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def studies():
    spec = importlib.util.spec_from_file_location("dem_studies", ROOT / "benchmarks" / "dem_studies.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def length_cases(studies):
    base = tomllib.loads((ROOT / "cases" / "dem" / "study_base.toml").read_text())
    return [(label, cases) for label, cases in studies.studies(base)["length"]]


def test_length_study_keeps_the_volume_fraction_and_the_shape_in_units_of_l(length_cases):
    lengths, vfs, shapes = [], [], []
    for label, cases in length_cases:
        for case in cases:
            c = load_case(case)
            f, rv = c["fiber"], c["rve"]
            size = np.asarray(rv["size"])
            # the fiber count generate_rve places, and the fraction it gives
            n = round(rv["volume_fraction"] * np.prod(size) / (0.25 * np.pi * f.diameter**2 * f.length))
            vf = n * 0.25 * np.pi * f.diameter**2 * f.length / np.prod(size)
            vfs.append(vf)
            assert n >= 100, f"{label}: only {n} fibers"
            shapes.append(size / f.length)
            assert rv["wall_clearance"] == pytest.approx(0.8 * f.length)
            assert rv["method"] == "grow"
        lengths.append(f.length)
    assert lengths == [2.5e-4, 8e-4, 1.5e-3]
    np.testing.assert_allclose(shapes, np.broadcast_to(shapes[0], np.shape(shapes)), rtol=1e-12)
    assert len({round(v, 12) for v in [load_case(c)["rve"]["volume_fraction"] for _, cs in length_cases for c in cs]}) == 1
    np.testing.assert_allclose(vfs, vfs[0], rtol=0.01)   # within 1 % of one another (rounding to whole fibers)
    np.testing.assert_allclose(vfs, load_case(length_cases[0][1][0])["rve"]["volume_fraction"], rtol=0.01)


def test_length_study_x_edge_passes_the_minimum_image_rule(length_cases):
    # the rule of find_pairs: a periodic edge must exceed 2 (l + d + delta_lub + skin)
    for label, cases in length_cases:
        c = load_case(cases[0])
        f = c["fiber"]
        ip = c["interactions"].resolved(f, c["flow"]["viscosity"], c["flow"]["rate"])
        cut = f.diameter + ip.delta_lub + ip.skin
        size = np.asarray(c["rve"]["size"])
        assert size[0] > 2.0 * (f.length + cut), label
        x = np.array([[0.0, 0.0, 0.5 * size[2]], [0.0, 2.0 * f.diameter, 0.5 * size[2]]])
        p = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        lo = np.array([-0.5 * size[0], -0.5 * size[1], 0.0])
        i, j, _ = find_pairs(x, p, 0.5 * f.length, cut, lo, size, np.array([True, False, False]))
        assert len(i) == 1, label   # the crossing pair is found (and no ValueError on the box)
        with pytest.raises(ValueError, match="minimum image"):
            find_pairs(x, p, 0.5 * f.length, cut, lo, size * np.array([0.99 * 2.0 * (f.length + cut) / size[0], 1, 1]),
                       np.array([True, False, False]))


def test_free_fibers_follow_the_analytic_elongation_orbit(studies, length_cases):
    case = length_cases[-1][1][0]
    c = load_case(case)
    rate, xi = case["flow"]["rate"], c["fiber"].xi
    phi0 = np.linspace(0.1, 1.4, 7)
    p0 = np.stack([np.cos(phi0), np.sin(phi0), np.zeros_like(phi0)], axis=1)
    t = np.linspace(0.0, 2.0 / rate, 5)
    res = SimpleNamespace(snapshots=[(0.0, None, p0)], stats=dict(n_fibers=len(p0)), t=t)
    A = studies._free_fibers(case, res)
    phi = np.arctan(np.tan(phi0)[None, :] * np.exp(-2.0 * xi * rate * t)[:, None])
    np.testing.assert_allclose(A[:, 0], np.mean(np.cos(phi) ** 2, axis=1), atol=1e-12)
    np.testing.assert_allclose(A[:, 2], 0.0, atol=1e-15)
    assert 0.99 < xi < 1.0   # l/d = 150: the free fibers of all lengths nearly coincide
