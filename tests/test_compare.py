"""Reference profiles, eigenvalue RMSD and the Table-8 model comparison (no simulation: synthetic files).

The fake runner writes ``profile_<pos>.csv`` files whose eigenvalues are the
reference's plus a known offset, so every RMSD of the table is known in
closed form: an offset ``(d, -d, 0)`` gives ``d sqrt(2/3)``.
"""

import json
import math

import numpy as np
import pytest

from conftest import random_orientation, random_rotation, random_velocity_gradient
from moldfiber import cli
from moldfiber.pipeline.compare import TABLE8_COLUMNS, comparison_models, model_comparison, pard_rsc_params
from moldfiber.post.rmsd import compare_results, eigenvalue_rmsd
from moldfiber.io.reference import (
    TRACE_TOL,
    read_orientation_profile,
    read_reference,
    write_orientation_profile,
)
from moldfiber.io.materials import orientation_sets

CASE = "cases/plate.toml"
POSITIONS = ("pos1", "pos2", "pos3")


@pytest.fixture(autouse=True)
def _repo_root(monkeypatch, request):
    monkeypatch.chdir(request.config.rootpath)


def write(tmp_path, text, name="ref.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def profile(tmp_path, name, z, **kw):
    """Write a profile file and read it back."""
    return read_orientation_profile(write_orientation_profile(tmp_path / name, z, **kw))


def linear_eigenvalues(z, d=0.0):
    """Eigenvalues linear in z/h (so linear interpolation is exact), lambda1 raised by d, lambda2 lowered by d."""
    z = np.asarray(z)
    return np.stack([0.6 + 0.2 * z + d, 0.3 - 0.2 * z - d, np.full_like(z, 0.1)], axis=1)


def tensors_with(lam, R):
    """(n, 3, 3) tensors R diag(lam) R^T."""
    return np.einsum("nij,nj,nkj->nik", R, lam, R)


# ----------------------------------------------------------------------------- RMSD


def test_identical_profiles_have_zero_rmsd(tmp_path, rng):
    A = random_orientation(rng, 12)
    z = np.linspace(-0.45, 0.45, 12)
    p = read_orientation_profile(write_orientation_profile(tmp_path / "a.csv", z, components=A))
    assert eigenvalue_rmsd(p, p) == 0.0


def test_rmsd_against_hand_computed_value(tmp_path):
    sim = write(tmp_path, "z_over_h,lambda1,lambda2,lambda3\n-0.5,0.8,0.15,0.05\n0,0.4,0.4,0.2\n0.5,0.8,0.15,0.05\n",
                "sim.csv")
    ref = write(tmp_path, "z_over_h,lambda1,lambda2,lambda3\n-0.25,0.5,0.3,0.2\n0.25,0.5,0.3,0.2\n")
    # at z = +-0.25 the simulation interpolates to (0.6, 0.275, 0.125): differences 0.1, -0.025, -0.075,
    # squares 0.01 + 0.000625 + 0.005625 = 0.01625 at each of the 2 points -> mean over 6 = 0.01625 / 3
    expected = math.sqrt(0.01625 / 3)  # 0.0735980...
    got = eigenvalue_rmsd(read_orientation_profile(sim), read_orientation_profile(ref))
    assert got == pytest.approx(expected, rel=1e-12)
    assert got == pytest.approx(0.0735980072, abs=1e-9)


def test_interpolation_onto_reference_positions(tmp_path):
    zs = np.linspace(-0.4, 0.4, 9)
    sim = profile(tmp_path, "s.csv", zs, eigenvalues=linear_eigenvalues(zs))
    zr = np.array([-0.37, -0.11, 0.02, 0.29])  # between the simulated nodes: linear interpolation is exact
    ref = profile(tmp_path, "r.csv", zr, eigenvalues=linear_eigenvalues(zr))
    assert eigenvalue_rmsd(sim, ref) < 1e-12
    # reference points outside the simulated range (+-0.5, here far off) are left out, not extrapolated
    zw = np.array([-0.5, -0.37, 0.29, 0.5])
    lam = linear_eigenvalues(zw)
    lam[[0, -1]] = (0.34, 0.33, 0.33)
    wide = read_orientation_profile(write_orientation_profile(tmp_path / "w.csv", zw, eigenvalues=lam))
    assert eigenvalue_rmsd(sim, wide) < 1e-12
    far = read_orientation_profile(write(tmp_path, "z_over_h,lambda1,lambda2,lambda3\n0.45,.5,.3,.2\n0.5,.5,.3,.2\n"))
    with pytest.raises(ValueError, match="lies within the simulated range"):
        eigenvalue_rmsd(sim, far)


def test_eigenvalue_and_component_forms_give_the_same_rmsd(tmp_path, rng):
    z = np.linspace(-0.45, 0.45, 10)
    sim = profile(tmp_path, "s.csv", z, components=random_orientation(rng, 10))
    A = random_orientation(rng, 10)
    lam = np.linalg.eigvalsh(A)[:, ::-1]
    by_comp = read_orientation_profile(write_orientation_profile(tmp_path / "c.csv", z[::2], components=A[::2]))
    # eigenvalues written in scrambled order: the reader sorts them
    rows = "".join(f"{zi:.17g},{l[2]:.17g},{l[0]:.17g},{l[1]:.17g}\n" for zi, l in zip(z[::2], lam[::2]))
    by_eig = write(tmp_path, "z_over_h,lambda3,lambda1,lambda2\n" + rows, "e.csv")
    by_eig = read_orientation_profile(by_eig)
    assert by_eig.components is None and by_comp.components is not None
    assert eigenvalue_rmsd(sim, by_comp) == pytest.approx(eigenvalue_rmsd(sim, by_eig), abs=1e-9)  # 10-digit file
    assert eigenvalue_rmsd(sim, by_comp) > 0.01


def test_rotation_leaves_rmsd_unchanged_but_not_the_diagonal_difference(tmp_path, rng):
    z = np.linspace(-0.45, 0.45, 10)
    A, Aref = random_orientation(rng, 10, min_gap=0.05), random_orientation(rng, 10)
    R = random_rotation(rng, 1)[0]
    Arot = R @ A @ R.T
    sim = read_orientation_profile(write_orientation_profile(tmp_path / "s.csv", z, components=A))
    rot = read_orientation_profile(write_orientation_profile(tmp_path / "t.csv", z, components=Arot))
    ref = read_orientation_profile(write_orientation_profile(tmp_path / "r.csv", z, components=Aref))
    assert eigenvalue_rmsd(rot, ref) == pytest.approx(eigenvalue_rmsd(sim, ref), abs=1e-9)

    def diag_rmsd(a, b):
        return np.sqrt(np.mean((a.components[:, :3] - b.components[:, :3]) ** 2))

    assert abs(diag_rmsd(rot, ref) - diag_rmsd(sim, ref)) > 1e-3


# ----------------------------------------------------------------------------- reader

H = "z_over_h,lambda1,lambda2,lambda3\n"
ROW = "0.0,0.6,0.3,0.1\n"
BAD = {
    "empty": ("# only a comment\n", r"no header row"),
    "no header": ("-0.1,0.6,0.3,0.1\n0.1,0.6,0.3,0.1\n", r"line 1: no header row"),
    "unknown column": ("z_over_h,lambda1,lambda2,lambda4\n" + ROW * 2, r"line 1, column 4: unknown column 'lambda4'"),
    "duplicate column": ("z_over_h,lambda1,lambda1,lambda3\n" + ROW * 2, r"column 3: duplicate column 'lambda1'"),
    "no position column": ("lambda1,lambda2,lambda3\n0.6,0.3,0.1\n0.6,0.3,0.1\n", r"line 1: no position column"),
    "two position columns": ("z_over_h,z_mm,lambda1,lambda2,lambda3\n", r"either 'z_over_h' or 'z_mm'"),
    "neither": ("z_over_h\n0.1\n0.2\n", r"neither the components .* nor the eigenvalues"),
    "incomplete": ("z_over_h,lambda1,lambda2\n0.1,0.6,0.4\n0.2,0.6,0.4\n", r"incomplete column set.*lambda3"),
    "non-numeric": (H + "-0.1,0.6,0.3,0.1\n0.1,abc,0.3,0.1\n", r"line 3, column 2 \(lambda1\): 'abc' is not a finite"),
    "nan": (H + "-0.1,0.6,0.3,0.1\n0.1,nan,0.3,0.1\n", r"line 3, column 2 \(lambda1\): 'nan' is not a finite"),
    "short row": (H + "-0.1,0.6,0.3,0.1\n0.1,0.6,0.3\n", r"line 3: expected 4 values"),
    "outside": (H + "-0.1,0.6,0.3,0.1\n0.6,0.6,0.3,0.1\n", r"line 3: position z/h = 0.6 is outside \[-0.5, 0.5\]"),
    "z_mm outside": ("# thickness_mm: 2\nz_mm,lambda1,lambda2,lambda3\n0,0.6,0.3,0.1\n1.2,0.6,0.3,0.1\n",
                     r"line 4: position z/h = 0.6 is outside .*z_mm = 1.2"),
    "z_mm without thickness": ("z_mm,lambda1,lambda2,lambda3\n0,0.6,0.3,0.1\n0.5,0.6,0.3,0.1\n", r"thickness_mm"),
    "not monotonic": (H + "-0.2,0.6,0.3,0.1\n0.0,0.6,0.3,0.1\n-0.1,0.6,0.3,0.1\n",
                      r"line 4: positions must be strictly monotonic"),
    "repeated position": (H + "0.1,0.6,0.3,0.1\n0.1,0.6,0.3,0.1\n", r"line 3: positions must be strictly monotonic"),
    "trace": (H + "-0.1,0.6,0.3,0.1\n0.1,0.6,0.3,0.2\n", rf"line 3: lambda1 \+ lambda2 \+ lambda3 = 1.1000, "
                                                        rf"expected 1 within {TRACE_TOL}"),
    "trace of components": ("z_over_h,a11,a22,a33,a12,a13,a23\n-0.1,0.6,0.3,0.1,0,0,0\n0.1,0.5,0.3,0.1,0,0,0\n",
                            r"line 3: a11 \+ a22 \+ a33 = 0.9000"),
    "eigenvalue range": (H + "-0.1,0.6,0.3,0.1\n0.1,1.05,-0.03,-0.02\n",
                         r"line 3: eigenvalues .* outside \[-0.01, 1.01\]"),
    "component eigenvalues": ("z_over_h,a11,a22,a33,a12,a13,a23\n-0.1,0.6,0.3,0.1,0,0,0\n0.1,0.5,0.5,0,0.6,0,0\n",
                              r"line 3: eigenvalues of the components .* outside"),
    "components disagree": ("z_over_h,a11,a22,a33,a12,a13,a23,lambda1,lambda2,lambda3\n"
                            "-0.1,0.6,0.3,0.1,0,0,0,0.6,0.3,0.1\n0.1,0.6,0.3,0.1,0,0,0,0.5,0.4,0.1\n",
                            r"line 3: lambda columns .* disagree"),
    "one row": (H + ROW, r"1 data row\(s\): a profile needs at least 2 rows"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_reader_rejects_malformed_files(tmp_path, case):
    text, match = BAD[case]
    path = write(tmp_path, text, "bad_file.csv")
    with pytest.raises(ValueError, match=match) as err:
        read_orientation_profile(path)
    assert str(path) in str(err.value)


def test_reader_z_mm_descending_and_metadata(tmp_path):
    path = write(tmp_path, "# position: pos2\n# source: test\n# thickness_mm: 2.0\n# a free comment\n"
                 "z_mm,lambda1,lambda2,lambda3\n0.9,0.7,0.2,0.1\n0.0,0.5,0.4,0.1\n-0.9,0.7,0.2,0.1\n")
    p = read_orientation_profile(path)
    assert p.z_over_h.tolist() == [-0.45, 0.0, 0.45]
    assert p.position == "pos2" and p.metadata["source"] == "test" and p.metadata["comment"] == "a free comment"
    with pytest.raises(ValueError):
        p.eigenvalues[0, 0] = 1.0  # read-only arrays: a profile is a value


def test_write_read_round_trip_run_format(tmp_path, rng):
    z = np.linspace(-0.475, 0.475, 20)
    A = random_orientation(rng, 20)
    path = write_orientation_profile(tmp_path / "profile_pos1.csv", z, components=A, metadata={"probe": "pos1"})
    assert path.read_text().splitlines()[1] == "z_over_h,a11,a22,a33,a12,a13,a23,lambda1,lambda2,lambda3"
    p = read_orientation_profile(path)
    assert p.position == "pos1"
    np.testing.assert_allclose(p.tensors(), A, atol=1e-9)
    np.testing.assert_allclose(p.eigenvalues, np.linalg.eigvalsh(A)[:, ::-1], atol=1e-9)


def test_reads_the_run_profile_writer(tmp_path, rng):
    """The run's own ``profile_<probe>.csv`` writer (``moldfiber.io.orientation_output``) is read as is."""
    out = pytest.importorskip("moldfiber.io.orientation_output")
    zeta = np.linspace(-0.95, 0.95, 20)
    A = random_orientation(rng, 40).reshape(2, 20, 3, 3)
    written = out.write_profiles(tmp_path, {"pos1": 1}, zeta, A, time=0.63)
    p = read_orientation_profile(written["pos1"][0])
    assert p.position == "pos1"
    np.testing.assert_allclose(p.z_over_h, zeta / 2, atol=1e-12)
    np.testing.assert_allclose(p.tensors(), A[1], atol=1e-9)


def test_read_reference_folder_and_file(tmp_path):
    folder = tmp_path / "ref"
    for pos in ("pos10", "pos2", "pos1"):
        write_orientation_profile(folder / f"{pos}.csv", [-0.2, 0.2], eigenvalues=linear_eigenvalues([-0.2, 0.2]))
    assert list(read_reference(folder)) == ["pos1", "pos2", "pos10"]
    assert list(read_reference("cases/reference/example_plate_pos1.csv")) == ["pos1"]
    write_orientation_profile(folder / "pos3.csv", [-0.2, 0.2], eigenvalues=linear_eigenvalues([-0.2, 0.2]),
                              metadata={"position": "pos4"})
    with pytest.raises(ValueError, match="pos3.csv.*disagrees with the file name"):
        read_reference(folder)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no <position>.csv"):
        read_reference(tmp_path / "empty")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_reference(tmp_path / "missing")


def test_example_reference_is_labelled_synthetic():
    p = read_orientation_profile("cases/reference/example_plate_pos1.csv")
    assert "SYNTHETIC" in p.metadata["comment"] and "NOT MEASURED" in p.metadata["comment"]


# ----------------------------------------------------------------------------- results and Table 8

ZREF = np.linspace(-0.45, 0.45, 10)
ZSIM = np.linspace(-0.475, 0.475, 20)  # 20 layer centres


def make_reference(folder):
    for pos in POSITIONS:
        write_orientation_profile(folder / f"{pos}.csv", ZREF, eigenvalues=linear_eigenvalues(ZREF),
                                  metadata={"source": "synthetic test data"})
    return folder


def offset(m, p):
    """Eigenvalue offset of model index m at position index p in the fake runs."""
    return 0.01 * (m + 1) + 0.002 * p


def write_fake_run(out_dir, m, rng):
    for p, pos in enumerate(POSITIONS):
        lam = linear_eigenvalues(ZSIM) + np.array([1.0, -1.0, 0.0]) * offset(m, p)
        A = tensors_with(lam, random_rotation(rng, len(ZSIM)))  # random axes: the RMSD must not care
        write_orientation_profile(out_dir / f"profile_{pos}.csv", ZSIM, components=A, metadata={"probe": pos})


def test_compare_results_and_missing_profile(tmp_path, rng):
    ref = make_reference(tmp_path / "ref")
    write_fake_run(tmp_path / "run", 0, rng)
    res = compare_results(tmp_path / "run", ref)
    expected = [offset(0, p) * math.sqrt(2 / 3) for p in range(3)]
    assert list(res) == [*POSITIONS, "mean"]
    np.testing.assert_allclose([res[p] for p in POSITIONS], expected, atol=1e-9)
    assert res["mean"] == pytest.approx(np.mean(expected))
    (tmp_path / "run" / "profile_pos2.csv").unlink()
    with pytest.raises(ValueError, match=r"'pos2'.*no simulated profile.*profile_pos1.csv, profile_pos3.csv"):
        compare_results(tmp_path / "run", ref)


def test_comparison_parameter_sets_resolve_and_match_the_material():
    from moldfiber.physics.kinetics import resolve

    models = comparison_models("pbt_gf30")
    assert list(models) == list(TABLE8_COLUMNS)
    assert models["RSC"]["model"] == "rsc" and models["RSC"]["params"] == {"CI": 0.012, "kappa": 0.28, "xi": 1.0}
    assert models["MRD"]["params"] == {"CI": 0.012, "D1": 1.0, "D2": 0.8, "D3": 0.15, "xi": 1.0}
    assert models["Shear"]["model"] == "pard_rsc"
    assert models["Shear"]["params"] == {"CI": 0.012, "omega": 0.65, "kappa": 0.28, "xi": 1.0}
    assert models["Elongation"]["model"] == "rsc"  # pARD-RSC with D = (1, 1, 1): see pard_rsc_params
    assert models["Elongation"]["params"] == {"CI": 0.0019, "kappa": 1.0, "xi": 1.0}
    assert models["Flow-Dependent"]["model"] == "flow_dependent"
    for m in models.values():
        resolve(m["model"], "ibof", **m["params"])  # every set is valid for the registry


@pytest.mark.parametrize("label,branch", [("Shear", "shear"), ("Elongation", "elongation")])
def test_pard_rsc_mapping_is_exact(rng, label, branch):
    """The mapped registry model has the rate of pARD-RSC with the material's D1-D3 (flow-dependent, both branches
    equal: the Mz blend is then exactly that branch)."""
    from moldfiber.io.materials import load_material
    from moldfiber.physics.kinetics import rate

    ori = load_material("pbt_gf30")["orientation"]
    model, params = pard_rsc_params(ori[branch], xi=ori["xi"])
    A, L = random_orientation(rng, 20, min_gap=0.02), random_velocity_gradient(rng, 20)
    got = rate(A, L, model=model, backend="numpy", **params)
    ref = rate(A, L, model="flow_dependent", backend="numpy", xi=ori["xi"], shear=ori[branch], elongation=ori[branch])
    assert np.max(np.abs(got - ref)) < 1e-12 * np.max(np.abs(ref))
    with pytest.raises(ValueError, match="neither isotropic nor"):
        pard_rsc_params({"CI": 0.01, "kappa": 0.5, "D1": 1.0, "D2": 0.5, "D3": 0.2})


class FakeRunner:
    """Records each case it is given and writes synthetic profiles (model-dependent offsets)."""

    def __init__(self, rng):
        self.rng, self.calls = rng, []

    def __call__(self, case, out_dir, *, progress=True):
        m = list(TABLE8_COLUMNS.values()).index(out_dir.name)
        self.calls.append((out_dir.name, case.orientation, progress))
        write_fake_run(out_dir, m, self.rng)
        return {"wall_time_s": 0.0}


def test_model_comparison_writes_table8(tmp_path, rng):
    runner = FakeRunner(rng)
    res = model_comparison(CASE, make_reference(tmp_path / "ref"), tmp_path / "out", runner=runner)
    labels = list(TABLE8_COLUMNS)
    lines = (tmp_path / "out" / "table8.csv").read_text().splitlines()
    assert lines[0] == "position," + ",".join(labels)
    assert [ln.split(",")[0] for ln in lines[1:]] == [*POSITIONS, "averaged"]
    for p, ln in enumerate(lines[1:4]):
        vals = [float(v) for v in ln.split(",")[1:]]
        np.testing.assert_allclose(vals, [offset(m, p) * math.sqrt(2 / 3) for m in range(5)], atol=5e-4)
    md = (tmp_path / "out" / "table8.md").read_text()
    assert "| Geometry | Position | RSC | MRD | Shear | Elongation | Flow-Dependent |" in md
    assert "| plate | pos1 |" in md and "|  | averaged |" in md
    # every model got its own name and parameters; closure and inlet of the case are kept
    got = {d: (o.model, o.params, o.closure, o.inlet) for d, o, _ in runner.calls}
    assert got == {
        "rsc": ("rsc", {"CI": 0.012, "kappa": 0.28, "xi": 1.0}, "ibof", "isotropic"),
        "mrd": ("mrd", {"CI": 0.012, "D1": 1.0, "D2": 0.8, "D3": 0.15, "xi": 1.0}, "ibof", "isotropic"),
        "pard_rsc_shear": ("pard_rsc", {"CI": 0.012, "omega": 0.65, "kappa": 0.28, "xi": 1.0}, "ibof", "isotropic"),
        "pard_rsc_elongation": ("rsc", {"CI": 0.0019, "kappa": 1.0, "xi": 1.0}, "ibof", "isotropic"),
        "flow_dependent": ("flow_dependent", orientation_sets("pbt_gf30"), "ibof", "isotropic"),
    }
    assert all(progress is False for *_, progress in runner.calls)
    assert set(res["models"]) == set(labels) and all(m["wall_time_s"] >= 0 for m in res["models"].values())
    saved = json.loads((tmp_path / "out" / "model_comparison.json").read_text())
    assert saved["positions"] == list(POSITIONS)


# ----------------------------------------------------------------------------- command line


def test_cli_compare(tmp_path, rng, capsys):
    ref = make_reference(tmp_path / "ref")
    write_fake_run(tmp_path / "run", 1, rng)
    assert cli.main(["compare", str(tmp_path / "run"), str(ref)]) == 0
    out = capsys.readouterr().out
    assert "pos1" in out and "pos3" in out and "mean" in out and "10/10" in out
    saved = json.loads((tmp_path / "run" / "compare.json").read_text())
    assert saved["positions"]["pos2"]["rmsd"] == pytest.approx(offset(1, 1) * math.sqrt(2 / 3), abs=1e-9)
    assert cli.main(["compare", str(tmp_path / "run"), str(tmp_path / "nope.csv")]) == 2
    assert "nope.csv does not exist" in capsys.readouterr().err
    assert cli.main(["compare", "--models", CASE, str(ref)]) == 2
    assert "needs --out" in capsys.readouterr().err


def test_cli_compare_models(tmp_path, rng, capsys, monkeypatch):
    monkeypatch.setattr("moldfiber.pipeline.case.run_case", FakeRunner(rng))
    ref = make_reference(tmp_path / "ref")
    assert cli.main(["compare", "--models", CASE, str(ref), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "| Geometry | Position | RSC |" in out and "averaged" in out
    assert (tmp_path / "out" / "table8.csv").is_file()
