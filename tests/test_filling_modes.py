"""Process control on the strip: gate pressure, flow-rate profile, pressure limit, short shots."""

from pathlib import Path

import numpy as np
import pytest

from moldfiber.solvers.hele_shaw import FillSettings, fill
from moldfiber.io.mesh import load_mesh
from moldfiber.physics.rheology import make_viscosity

MESHES = Path(__file__).resolve().parents[1] / "meshes"
L, W, H, MU = 0.1, 0.01, 2.0e-3, 500.0
NEWT = make_viscosity(dict(law="newtonian", mu=MU))
FAST = FillSettings(kinematics=False, steps=60)


@pytest.fixture(scope="module")
def strip():
    return load_mesh(MESHES / "strip.py", params={"size": 1e-3})


def test_pressure_controlled_front(strip):
    """x_f^2 - x_0^2 = H^2 P t / (6 mu): the slit filled at constant gate pressure.

    The step rate is the midpoint rate extrapolated from the last two solves (ln Q linear in
    volume). Measured at the default settings: 0.14 % (the start-of-step rate gave 1.7 %).
    """
    P = 5e6
    V = strip.nodal_volumes()
    rows = []
    res = fill(strip, NEWT, gate_pressure=P, settings=FillSettings(kinematics=False), callback=lambda s: rows.append((s.time, float(s.fill @ V))))
    t, vol = np.array(rows).T
    x_v = vol / (W * H)  # front position from the filled volume
    x0 = x_v[0]  # the gate control volumes, full at t = 0
    exact = np.sqrt(x0**2 + H**2 * P * t / (6 * MU))
    far = exact > 0.02
    err = np.abs(x_v[far] / exact[far] - 1).max()
    assert err < 0.005, f"front under pressure control: max relative error {err:.2e}"
    t_fill = (L**2 - x0**2) * 6 * MU / (H**2 * P)
    assert res.fill_time_s == pytest.approx(t_fill, rel=0.005)
    np.testing.assert_allclose(res.gate_pressure_Pa[1:], P)


def test_flow_rate_profile_is_integrated_exactly(strip):
    prof = [(0.0, 1e-6), (1.0, 2e-6)]
    rows = []
    res = fill(strip, NEWT, profile=prof, switchover=1.0, settings=FAST,
               callback=lambda s: rows.append((s.time, s.gate_pressure, s.flow_rate)))
    assert res.fill_time_s == pytest.approx(1.5, rel=1e-9)  # 2 cm^3: 1 at 1e-6 for 1 s, 1 at 2e-6
    t, p, q = np.array(rows).T
    x_f = np.where(t < 1.0, 1e-6 * t, 1e-6 + 2e-6 * (t - 1.0)) / (W * H)
    ok = x_f > 6e-3
    np.testing.assert_allclose(p[ok], 12 * MU * q[ok] * x_f[ok] / (W * H**3), rtol=0.01)
    assert set(np.round(q / 1e-6, 12)) == {1.0, 2.0}


def test_pressure_limit_switches_to_pressure_control(strip):
    P = 3e6  # reached at x_f = 40 mm (t = 0.8 s) at 1e-6 m^3/s
    res = fill(strip, NEWT, flow_rate=1e-6, max_pressure=P, switchover=1.0, settings=FAST)
    x1 = P * W * H**3 / (12 * MU * 1e-6)
    t_exact = x1 * W * H / 1e-6 + (L**2 - x1**2) * 6 * MU / (H**2 * P)
    assert res.fill_time_s == pytest.approx(t_exact, rel=0.02)
    assert max(res.gate_pressure_Pa) <= P * 1.0001


def test_end_time_gives_a_reported_short_shot(strip):
    res = fill(strip, NEWT, flow_rate=1e-6, end_time=0.5, settings=FAST)
    assert res.short_shot and np.isnan(res.fill_time_s)
    assert res.filled_fraction == pytest.approx(0.25, rel=1e-9)
    assert res.unfilled_regions == ["cavity"]


TWO_PARTS = '''
import gmsh

def build(*, size=0.005):
    occ = gmsh.model.occ
    a = occ.addRectangle(0, 0, 0, 0.05, 0.02)
    b = occ.addRectangle(0.06, 0, 0, 0.05, 0.02)
    occ.synchronize()
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.model.addPhysicalGroup(2, [a], name="fed")
    gmsh.model.addPhysicalGroup(2, [b], name="island")
    left = [c for _, c in gmsh.model.getEntitiesInBoundingBox(-1e-6, -1, -1, 1e-6, 1, 1, dim=1)]
    gmsh.model.addPhysicalGroup(1, left, name="gate")
    return {"fed": 2e-3, "island": 2e-3}
'''


def test_region_not_connected_to_the_gate_is_a_short_shot(tmp_path):
    path = tmp_path / "two.py"
    path.write_text(TWO_PARTS)
    cav = load_mesh(path)
    res = fill(cav, NEWT, flow_rate=1e-6, settings=FAST)
    assert res.short_shot and res.unfilled_regions == ["island"]
    assert res.filled_fraction == pytest.approx(0.5, rel=1e-9)


def test_bad_process_arguments(strip):
    with pytest.raises(ValueError, match="exactly one"):
        fill(strip, NEWT, flow_rate=1e-6, gate_pressure=1e6)
    with pytest.raises(ValueError, match="positive"):
        fill(strip, NEWT, gate_pressure=-1.0)
    with pytest.raises(ValueError, match="profile"):
        fill(strip, NEWT, profile=[(0.5, 1e-6)])


def test_amg_and_direct_solves_fill_alike():
    """The AMG-CG pressure solves (``auto`` above 40k unknowns, rtol 1e-6) against SuperLU on the
    plate with a shear-thinning melt: same steps, fill times and gate pressures to 1e-5."""
    from moldfiber.io.materials import load_material

    plate = load_mesh(MESHES / "plate.py", params={"size": 2e-3})
    visc = make_viscosity(load_material("pbt_gf30")["viscosity"], temperature=533.15)
    runs = {m: fill(plate, visc, flow_rate=2.05e-5, settings=FillSettings(kinematics=False, linear_solver=m))
            for m in ("direct", "amg")}
    d, a = runs["direct"], runs["amg"]
    assert a.n_steps == d.n_steps and a.fill_time_s == pytest.approx(d.fill_time_s, rel=1e-6)
    np.testing.assert_allclose(a.gate_pressure_Pa, d.gate_pressure_Pa, rtol=1e-5)
    np.testing.assert_allclose(a.fill_time, d.fill_time, rtol=0, atol=1e-5 * d.fill_time_s)
