"""Orientation output: wedge extrusion, ParaView tensor order, .vtu/.pvd round trip, profile CSV/PNG."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from moldfiber.io.orientation_output import (
    PROFILE_COLUMNS,
    SYM6_ORDER,
    OrientationWriter,
    extrude_layers,
    orientation_point_data,
    profile_table,
    read_profile,
    read_profile_header,
    write_profiles,
)

K = 4
B = 1.0e-3  # half gap, m
EIG = np.array([0.7, 0.2, 0.1])


def chebyshev(K):
    return -np.cos(np.pi * (np.arange(K) + 0.5) / K)


@pytest.fixture
def mesh():
    """2 x 2 squares of 10 mm, each split into two triangles; one triangle given clockwise."""
    x = np.linspace(0.0, 0.02, 3)
    X, Y = np.meshgrid(x, x, indexing="xy")
    points = np.column_stack([X.ravel(), Y.ravel()])
    tri = []
    for j in range(2):
        for i in range(2):
            a, b, c, d = 3 * j + i, 3 * j + i + 1, 3 * (j + 1) + i, 3 * (j + 1) + i + 1
            tri += [[a, b, d], [a, d, c]]
    tri = np.array(tri)
    tri[3] = tri[3][::-1]
    return points, tri, np.full(len(points), B), chebyshev(K)


def rotated_A(theta, tilt=0.0):
    """diag(EIG) rotated by theta about z (after tilting by ``tilt`` about y): (..., 3, 3)."""
    c, s = np.cos(theta), np.sin(theta)
    Rz = np.zeros(theta.shape + (3, 3))
    Rz[..., 0, 0], Rz[..., 0, 1], Rz[..., 1, 0], Rz[..., 1, 1], Rz[..., 2, 2] = c, -s, s, c, 1.0
    ct, st = np.cos(tilt), np.sin(tilt)
    Ry = np.array([[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
    R = Rz @ Ry
    return R @ np.diag(EIG) @ np.swapaxes(R, -1, -2), R[..., :, 0]


def known_field(n, rng):
    theta = rng.uniform(-np.pi, np.pi, size=(n, K))
    return rotated_A(theta, tilt=0.3)


def test_extrusion_ordering_and_wedge_volumes(mesh):
    pv = pytest.importorskip("pyvista")
    points, tri, b, zeta = mesh
    p3, w = extrude_layers(points, tri, b, zeta, z_scale=2.0)
    assert p3.shape == (9 * K, 3) and w.shape == (8 * (K - 1), 6)
    np.testing.assert_allclose(p3[5 * K + 2], [*points[5], 2.0 * B * zeta[2]])
    grid = pv.UnstructuredGrid({pv.CellType.WEDGE: w}, p3)
    vol = grid.compute_cell_sizes(length=False, area=False)["Volume"]
    assert np.all(vol > 0), f"non-positive wedge volumes {vol[vol <= 0]}"
    expected = 0.02**2 * 2.0 * B * (zeta[-1] - zeta[0])
    assert vol.sum() == pytest.approx(expected, rel=1e-10)


def test_paraview_symmetric_tensor_order():
    """VTK reads a 6-component tensor as XX, YY, ZZ, XY, YZ, XZ: check with its own filter."""
    pv = pytest.importorskip("pyvista")
    extract = pytest.importorskip("vtkmodules.vtkFiltersExtraction").vtkExtractTensorComponents
    A = np.array([[0.5, 0.1, 0.2], [0.1, 0.3, 0.05], [0.2, 0.05, 0.2]])
    poly = pv.PolyData(np.zeros((1, 3)))
    poly.point_data["A"] = orientation_point_data(A[None, None])["A"]
    poly.GetPointData().SetActiveTensors("A")
    for i, j in SYM6_ORDER:
        f = extract()
        f.SetInputData(poly)
        f.ExtractScalarsOn()
        f.SetScalarComponents(i, j)
        f.Update()
        assert pv.wrap(f.GetOutput()).point_data.active_scalars[0] == pytest.approx(A[i, j])


def test_point_data_eigen_and_fields(rng):
    n = 5
    A, axis = known_field(n, rng)
    Mz = rng.uniform(size=(n, K))
    u = rng.normal(size=(n, K, 3))
    pd = orientation_point_data(A, Mz=Mz, velocity=u, fill_time=np.arange(n, dtype=float))
    np.testing.assert_allclose(pd["eigenvalues"], np.tile(EIG, (n * K, 1)), atol=1e-12)
    d = pd["principal_direction"]
    np.testing.assert_allclose(np.abs(np.sum(d * axis.reshape(-1, 3), axis=1)), 1.0, atol=1e-12)
    first = d[np.arange(len(d)), np.argmax(np.abs(d) > 1e-8, axis=1)]
    assert np.all(first > 0), "sign convention: first non-zero component positive"
    np.testing.assert_allclose(pd["A12"], A[..., 0, 1].ravel())
    np.testing.assert_allclose(pd["Mz"], Mz.ravel())
    np.testing.assert_allclose(pd["velocity"], u.reshape(-1, 3))
    np.testing.assert_allclose(pd["fill_time"], np.repeat(np.arange(n), K))


def test_writer_round_trip(mesh, rng, tmp_path):
    pv = pytest.importorskip("pyvista")
    points, tri, b, zeta = mesh
    n = len(points)
    A, axis = known_field(n, rng)
    writer = OrientationWriter(tmp_path / "out" / "orient.pvd", points, tri, b, zeta)
    for t in (0.0, 0.5, 1.25):
        last = writer.add(t, A, Mz=np.full((n, K), t), pressure=np.linspace(0.0, 1e6, n))
    final = writer.write_final(tmp_path / "out" / "final.vtu", A, filled=np.ones(n))
    root = ET.parse(tmp_path / "out" / "orient.pvd").getroot()
    sets = root.findall("./Collection/DataSet")
    assert [(float(s.get("timestep")), s.get("file")) for s in sets] == [
        (0.0, "orient_0000.vtu"), (0.5, "orient_0001.vtu"), (1.25, "orient_0002.vtu")]
    assert last.name == "orient_0002.vtu"
    p3, wedges = extrude_layers(points, tri, b, zeta)
    for path in (last, final):
        m = pv.read(path)
        assert set(np.unique(m.celltypes)) == {pv.CellType.WEDGE}
        assert (m.n_points, m.n_cells) == (n * K, len(tri) * (K - 1))
        np.testing.assert_array_equal(m.cell_connectivity.reshape(-1, 6), wedges)
        np.testing.assert_allclose(m.points, p3)
        vol = m.compute_cell_sizes(length=False, area=False)["Volume"]
        assert np.all(vol > 0)
        assert vol.sum() == pytest.approx(0.02**2 * B * (zeta[-1] - zeta[0]), rel=1e-6)
        flat = A.reshape(-1, 3, 3)
        got = m.point_data["A"]
        assert got.shape == (n * K, 6)
        for c, (i, j) in enumerate(SYM6_ORDER):
            np.testing.assert_allclose(got[:, c], flat[:, i, j], atol=1e-7)
        np.testing.assert_allclose(m.point_data["A23"], flat[:, 1, 2], atol=1e-7)
        np.testing.assert_allclose(m.point_data["eigenvalues"], np.tile(EIG, (n * K, 1)), atol=1e-6)
        d = m.point_data["principal_direction"]
        np.testing.assert_allclose(np.abs(np.sum(d * axis.reshape(-1, 3), axis=1)), 1.0, atol=1e-6)
        np.testing.assert_allclose(m.point_data["z_over_h"], np.tile(zeta / 2, n), atol=1e-7)
    assert pv.read(last).point_data["Mz"].max() == pytest.approx(1.25)
    assert np.all(pv.read(final).point_data["filled"] == 1.0)


def test_profiles_round_trip(mesh, rng, tmp_path):
    points, _, _, zeta = mesh
    A, _ = known_field(len(points), rng)
    written = write_profiles(tmp_path / "prof", {"gate": 0, "end_1": 8}, zeta, A, points=points,
                             time=2.5, extra={"case": "unit test"})
    csv, png = written["end_1"]
    assert png.stat().st_size > 1000 and png.read_bytes()[:4] == b"\x89PNG"
    lines = csv.read_text().splitlines()
    assert lines[[ln.startswith("#") for ln in lines].index(False)] == ",".join(PROFILE_COLUMNS)
    back = read_profile(csv)
    assert list(back) == list(PROFILE_COLUMNS)
    ref = profile_table(A[8], zeta)
    for c in PROFILE_COLUMNS:
        np.testing.assert_allclose(back[c], ref[c], rtol=1e-9, atol=1e-12, err_msg=c)
    np.testing.assert_allclose(back["z_over_h"], zeta / 2)
    np.testing.assert_allclose(back["lambda1"], EIG[0])
    head = read_profile_header(csv)
    assert head["probe"] == "end_1" and head["node"] == "8" and head["case"] == "unit test"
    np.testing.assert_allclose([float(v) for v in head["xy_m"].split()], points[8])
    assert float(head["time_s"]) == 2.5 and head["frame"] == "final"


def _iso(n, k=K):
    return np.broadcast_to(np.eye(3) / 3, (n, k, 3, 3)).copy()


@pytest.mark.parametrize("bad, match", [
    (lambda A, z: (A[..., :2], z), r"A must have shape \(N nodes, K layers, 3, 3\) = \(9, 4, 3, 3\)"),
    (lambda A, z: (A * 1.01, z), "trace of A must be 1 within 1e-06"),
    (lambda A, z: (A + np.array([[0, 1e-3, 0], [0, 0, 0], [0, 0, 0]]), z), "A must be symmetric"),
    (lambda A, z: (A, np.array([-1.0, -0.5, 0.5, 0.9])), r"zeta .* open interval \(-1, 1\)"),
    (lambda A, z: (A, z[::-1]), "zeta must be strictly increasing"),
])
def test_bad_input_names_field_and_shape(mesh, tmp_path, bad, match):
    points, tri, b, zeta = mesh
    A, z = bad(_iso(len(points)), zeta)
    with pytest.raises(ValueError, match=match):
        OrientationWriter(tmp_path / "o.pvd", points, tri, b, z).add(0.0, A)


def test_bad_fields_and_mesh(mesh, tmp_path):
    points, tri, b, zeta = mesh
    A = _iso(len(points))
    with pytest.raises(ValueError, match=r"field 'Mz' must have shape \(N,\) = \(9,\), \(N, K\) = \(9, 4\)"):
        orientation_point_data(A, Mz=np.zeros((9, 3)))
    with pytest.raises(ValueError, match="reserved"):
        orientation_point_data(A, eigenvalues=np.zeros(9))
    with pytest.raises(ValueError, match=r"half_gap must have shape \(N,\) = \(9,\)"):
        extrude_layers(points, tri, b[:-1], zeta)
    with pytest.raises(ValueError, match=r"points must have shape \(N, 2\)"):
        extrude_layers(np.zeros((9, 3)), tri, b, zeta)
    with pytest.raises(ValueError, match=r"A_node must have shape \(K, 3, 3\) = \(4, 3, 3\)"):
        profile_table(A[0, :3], zeta)
    with pytest.raises(ValueError, match="probe 'gate': node must be an integer index in 0..8"):
        write_profiles(tmp_path, {"gate": 9}, zeta, A)
