"""Orientation in a thermal fill: frozen in the skin, and a skin that differs from the isothermal run.

In the isothermal generalized Hele-Shaw fill the layers next to the walls shear throughout the fill
and align with the flow (A11 -> its steady shear value). With heat transfer the melt arriving at the
cold wall freezes within milliseconds (the fountain flow lays the bulk melt there); its orientation
stops evolving, so the skin keeps the weakly aligned orientation it arrived with: the outer layers'
A11 is lower than in the isothermal run, while the core is not frozen.
"""

import numpy as np
import pytest

from moldfiber.solvers.hele_shaw import FillSettings, fill
from moldfiber.solvers.hele_shaw.energy import ThermalMaterial
from moldfiber.solvers.hele_shaw.thermal_fill import ThermalProcess
from moldfiber.io.materials import load_material
from moldfiber.io.mesh import load_mesh
from moldfiber.physics.rheology import make_viscosity
from moldfiber.solvers.transport.run import OrientationRun
from moldfiber.io.materials import orientation_sets

PBT = load_material("pbt_gf30")
K = 20


def _run(thermal):
    cav = load_mesh("meshes/strip.py", params=dict(size=2e-3, L=0.06, W=0.01))
    visc = make_viscosity(PBT["viscosity"], temperature=533.15)
    run = OrientationRun(cav, K, model="flow_dependent", closure="ibof", params=orientation_sets("pbt_gf30"),
                         inlet=np.eye(3) / 3.0)
    frozen_at = {}

    def on_step(s):
        run(s)
        if s.frozen is not None:   # record A where a node-layer is seen frozen for the first time
            A = run.full_A()
            for i, k in zip(*np.nonzero(s.frozen & s.filled[:, None])):
                frozen_at.setdefault((int(i), int(k)), A[i, k].copy())

    res = fill(cav, visc, flow_rate=3e-6, settings=FillSettings(layers=K, steps=60), thermal=thermal,
               callback=on_step)
    return cav, res, run, frozen_at


@pytest.fixture(scope="module")
def runs():
    mat = ThermalMaterial(**{k: PBT["thermal"][k] for k in ("density", "heat_capacity", "conductivity",
                                                              "no_flow_temperature")})
    proc = ThermalProcess(material=mat, melt_temperature=533.15, mold_temperature=353.15)
    return _run(None), _run(proc)


def test_orientation_does_not_evolve_in_frozen_layers(runs):
    _, (cav, res, run, frozen_at) = runs
    A = run.full_A()
    assert len(frozen_at) > 100
    worst = max(np.abs(A[i, k] - A0).max() for (i, k), A0 in frozen_at.items())
    assert worst == 0.0, worst
    assert run.frozen_node_layers > 0


def test_thermal_skin_is_less_flow_aligned_than_the_isothermal_one(runs):
    (cav, _, iso, _), (_, res, th, _) = runs
    x = cav.mesh.p[0]
    mid = np.flatnonzero(np.abs(x - 0.03) < 1e-9)
    A_iso, A_th = iso.full_A()[mid].mean(axis=0), th.full_A()[mid].mean(axis=0)   # (K, 3, 3)
    frozen = res.thermal.frozen()[mid].all(axis=0)
    skin = [0, K - 1]
    print("A11 iso", A_iso[:, 0, 0].round(3), "\nA11 thermal", A_th[:, 0, 0].round(3), "\nfrozen", frozen)
    assert frozen[skin].all() and not frozen[K // 2]
    assert np.all(A_th[skin, 0, 0] < A_iso[skin, 0, 0] - 0.05), (A_th[skin, 0, 0], A_iso[skin, 0, 0])
    for A in (A_iso, A_th):   # realizable, trace 1, symmetric
        np.testing.assert_allclose(np.trace(A, axis1=1, axis2=2), 1.0, atol=1e-9)
        assert np.linalg.eigvalsh(A).min() > -1e-8


def test_thermal_plate_skin_differs_from_the_isothermal_plate_in_the_expected_direction(tmp_path):
    """cases/plate_thermal.toml (fill, packing, orientation) at the regression mesh of
    tests/plate_regression.py, against the isothermal plate's profiles there (the stored regression
    reference, which tests/test_plate_regression.py holds equal to the isothermal run): at the three
    positions the outermost layers are less flow-aligned (lower A11), the frozen skin."""
    import dataclasses

    from plate_regression import REFERENCE, ROOT, SIZE, read_reference

    from moldfiber.pipeline.case import load_case, run_case
    from moldfiber.io.orientation_output import read_profile

    case = load_case(ROOT / "cases" / "plate_thermal.toml")
    case = dataclasses.replace(
        case, mesh=dataclasses.replace(case.mesh, params={**case.mesh.params, "size": SIZE}),
        output=dataclasses.replace(case.output, frames=0, orientation_frames=0),
        packing=dataclasses.replace(case.packing, steps=5))   # coarse packing steps: seconds, not minutes
    s = run_case(case, tmp_path, progress=False)
    iso = read_reference(REFERENCE)
    assert s["packing"]["n_steps"] >= 1
    for p in ("pos1", "pos2", "pos3"):
        th = read_profile(tmp_path / f"profile_{p}.csv")
        np.testing.assert_allclose(th["z_over_h"], iso[p]["z_over_h"], atol=1e-9)
        outer = [0, -1]
        print(p, "A11 thermal", th["a11"].round(3), "\n   isothermal", iso[p]["a11"].round(3))
        assert np.all(th["a11"][outer] < iso[p]["a11"][outer] - 0.05), (p, th["a11"][outer], iso[p]["a11"][outer])
        assert s["thermal"]["probes"][p]["frozen_gap_fraction"] > 0
