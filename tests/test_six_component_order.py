"""The six-component orders of :mod:`moldfiber.physics.tensors`: every reader and writer round-trips.

A random orientation tensor field (symmetric, trace 1, realizable: the readers check that) is
written and read back by each file format moldfiber has, and the six stored components are
unpacked with the order the format is defined by.
"""

import csv
from types import SimpleNamespace

import meshio
import numpy as np
import pytest

from moldfiber.io.orientation_output import OrientationWriter, read_profile, write_profiles
from moldfiber.io.reference import COMPONENTS, read_orientation_profile, write_orientation_profile
from moldfiber.physics.tensors import (
    COMPONENT_INDEX,
    FILE_NAMES,
    FILE_ORDER,
    PARAVIEW_ORDER,
    VOIGT,
    VOIGT_I,
    VOIGT_J,
    pack6,
    pack_sym,
    unpack6,
    unpack_sym,
)
from moldfiber.post.dem_plots import read_orientation_csv, write_layers_csv, write_orientation_csv
from moldfiber.solvers.calibrate.curves import read_curve_csv

ORDERS = {"VOIGT": VOIGT, "FILE_ORDER": FILE_ORDER, "PARAVIEW_ORDER": PARAVIEW_ORDER}


def random_orientation(rng, n):
    """(n, 3, 3) weighted fiber dyads: symmetric, trace 1, realizable, all six components distinct."""
    p = rng.normal(size=(n, 8, 3))
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    w = rng.random((n, 8))
    w /= w.sum(axis=1, keepdims=True)
    A = np.einsum("nk,nki,nkj->nij", w, p, p)
    return 0.5 * (A + np.swapaxes(A, 1, 2))   # exactly symmetric


@pytest.fixture
def A(rng):
    return random_orientation(rng, 12)


@pytest.mark.parametrize("name", list(ORDERS))
def test_every_order_is_the_upper_triangle_once_and_round_trips(name, A):
    order = ORDERS[name]
    assert sorted(order) == [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)], name
    a6 = pack_sym(A, order)
    assert a6.shape == (12, 6)
    np.testing.assert_array_equal(unpack_sym(a6, order), A)


def test_named_orders_are_the_documented_ones():
    assert VOIGT == ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
    assert FILE_ORDER == ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    assert FILE_NAMES == ("A11", "A22", "A33", "A12", "A13", "A23")
    assert PARAVIEW_ORDER == ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2))
    assert [COMPONENT_INDEX[n] for n in FILE_NAMES] == list(FILE_ORDER)
    assert list(zip(VOIGT_I, VOIGT_J)) == list(VOIGT)
    assert COMPONENTS == tuple(n.lower() for n in FILE_NAMES)


def test_pack6_is_voigt(A):
    np.testing.assert_array_equal(pack6(A), pack_sym(A, VOIGT))
    np.testing.assert_array_equal(unpack6(pack6(A)), A)


def test_reference_profile_csv_round_trips(tmp_path, A):
    z = np.linspace(-0.45, 0.45, len(A))
    path = write_orientation_profile(tmp_path / "profile_p.csv", z, components=A)
    prof = read_orientation_profile(path)
    np.testing.assert_allclose(prof.tensors(), A, atol=1e-9)
    np.testing.assert_allclose(unpack_sym(prof.components, FILE_ORDER), A, atol=1e-9)
    header = next(ln for ln in path.read_text().splitlines() if not ln.startswith("#"))
    assert header.split(",")[1:7] == [n.lower() for n in FILE_NAMES]


def test_orientation_profile_csv_round_trips(tmp_path, A):
    K = 6
    field = A.reshape(2, K, 3, 3)
    zeta = np.linspace(-0.9, 0.9, K)
    written = write_profiles(tmp_path, {"p1": 1}, zeta, field)
    cols = read_profile(written["p1"][0])
    got = unpack_sym(np.column_stack([cols[n.lower()] for n in FILE_NAMES]), FILE_ORDER)
    np.testing.assert_allclose(got, field[1], atol=1e-9)


def test_vtk_point_data_round_trips(tmp_path, A):
    K = 3
    points = np.array([[0.0, 0.0], [1e-2, 0.0], [0.0, 1e-2], [1e-2, 1e-2]])
    tri = np.array([[0, 1, 2], [1, 3, 2]])
    field = A.reshape(4, K, 3, 3)
    wr = OrientationWriter(tmp_path / "o.pvd", points, tri, np.full(4, 1e-3), np.linspace(-0.8, 0.8, K))
    path = wr.write_final(tmp_path / "final.vtu", field)
    m = meshio.read(path)
    flat = field.reshape(-1, 3, 3)
    np.testing.assert_allclose(unpack_sym(m.point_data["A"], PARAVIEW_ORDER), flat, atol=1e-7)
    for name, (i, j) in COMPONENT_INDEX.items():
        np.testing.assert_allclose(m.point_data[name], flat[:, i, j], atol=1e-7)


def test_dem_orientation_csv_round_trips(tmp_path, A):
    n_t, n_layers = 4, 2
    res = SimpleNamespace(t=np.arange(n_t) * 0.1, strain=np.arange(n_t) * 0.5, A=A[:n_t],
                          min_gap=np.full(n_t, 1e-6), A_layers=A[n_t:n_t + n_t * n_layers].reshape(n_t, n_layers, 3, 3))
    header, data = read_orientation_csv(write_orientation_csv(tmp_path / "A.csv", res))
    assert header[2:8] == list(FILE_NAMES)
    np.testing.assert_allclose(unpack_sym(data[:, 2:8], FILE_ORDER), res.A, atol=1e-8)
    with (write_layers_csv(tmp_path / "layers.csv", res)).open() as f:
        rows = list(csv.reader(f))
    assert rows[0][3:9] == list(FILE_NAMES)
    got = unpack_sym(np.array(rows[1:], float)[:, 3:9], FILE_ORDER).reshape(n_t, n_layers, 3, 3)
    np.testing.assert_allclose(got, res.A_layers, atol=1e-8)


def test_calibration_curve_csv_round_trips(tmp_path, A):
    t = np.arange(len(A)) * 0.25
    path = tmp_path / "curve.csv"
    np.savetxt(path, np.column_stack([t, pack_sym(A, FILE_ORDER)]), delimiter=",",
               header=",".join(("t", *FILE_NAMES)), comments="")
    cv = read_curve_csv(path, np.zeros((3, 3)))
    np.testing.assert_allclose(cv.A, A, atol=1e-12)
