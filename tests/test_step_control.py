"""Step control around the stiff moments of a fill: the packing start and a fill's vanishing last step.

* Packing: the switch to the holding pressure is a jump, so the first packing step is split into
  geometric sub-steps that add up to the uniform step (the later step times stay on the uniform grid).
* Fill: the last step is not the round-off of the one before (it was 1e-16 s long after a switchover).
* Transport: a step whose strain and Courant number are negligible leaves A as it is without solving;
  a step of ordinary length is solved.
"""

import numpy as np
import pytest

from moldfiber.solvers.hele_shaw.packing import PackingSettings
from moldfiber.physics.pvt import make_tait
from moldfiber.io.materials import orientation_sets


@pytest.fixture(scope="module")
def tait():
    from moldfiber.io.materials import load_material

    return make_tait(load_material("pbt_gf30")["pvt"])


def test_first_packing_step_is_split_geometrically(tait):
    pk = PackingSettings(pressure_profile=((0.0, 5e7), (4.0, 5e7), (5.0, 2e7)), pvt=tait, steps=20)
    dt = 5.0 / 20
    h = pk.step_sizes()
    m = pk.start_substeps
    assert m == 5 and h.size == 20 + m
    assert np.allclose(h[: m + 1], dt * np.array([1 / 32, 1 / 32, 1 / 16, 1 / 8, 1 / 4, 1 / 2]), rtol=0, atol=1e-15)
    assert h[: m + 1].sum() == pytest.approx(dt, rel=1e-14)
    # after the split the step ends fall on the uniform grid k dt
    assert np.allclose(np.cumsum(h)[m:], dt * np.arange(1, 21), rtol=1e-13)
    assert np.sum(h) == pytest.approx(5.0, rel=1e-14)
    off = PackingSettings(pressure_profile=((0.0, 5e7), (4.0, 5e7)), pvt=tait, steps=8, start_substeps=0)
    assert np.array_equal(off.step_sizes(), np.full(8, 0.5))


def test_bad_start_substeps_is_named(tait):
    with pytest.raises(ValueError, match="start_substeps"):
        PackingSettings(pressure_profile=((0.0, 5e7), (4.0, 5e7)), pvt=tait, start_substeps=-1)


def _disk_transport():
    from moldfiber.solvers.transport import OrientationTransport
    from moldfiber.solvers.transport.disk import annulus_sector_mesh, disk_kinematics, gap_layers

    pts, tri, gate = annulus_sector_mesh(2e-3, 10e-3, n_r=8, n_theta=3, angle=np.pi / 8)
    zk = gap_layers(3) * 1e-3
    u, L = disk_kinematics(pts[:, :1], pts[:, 1:2], zk[None, :], Q=1e-5, b=1e-3)
    tr = OrientationTransport(pts, tri, 3, params=orientation_sets("pbt_gf30"))
    return tr, u, L, gate


@pytest.mark.parametrize("dt", [0.0, 1e-17])
def test_negligible_transport_step_is_skipped(dt):
    tr, u, L, gate = _disk_transport()
    filled = np.ones(u.shape[0], dtype=bool)
    tr.step(1e-3, u, L, filled, gate=gate)
    A = tr.A.copy()
    r0 = tr.stats.rate_evaluations
    tr.step(dt, u, L, filled, gate=gate)
    assert tr.stats.tiny_steps_skipped == 1
    assert tr.stats.rate_evaluations == r0
    assert np.array_equal(tr.A, A)
    # the gap-wise shear here reaches ~1e3 1/s: 1e-7 s is not negligible at tol 1e-4 (strain 1e-4 > 1e-10)
    tr.step(1e-7, u, L, filled, gate=gate)
    assert tr.stats.tiny_steps_skipped == 1 and tr.stats.rate_evaluations > r0


@pytest.mark.parametrize("switchover", [1.0, 0.99])
def test_fill_ends_without_a_vanishing_step(switchover):
    """The fill's last step is not the round-off of the one before (a 1e-16 s step that costs a pressure
    solve, the kinematics and a transport step: the disk under pressure control after a 99 % switchover
    had one); the cavity is full and the mass exact to 1e-10."""
    from pathlib import Path

    from moldfiber.solvers.hele_shaw import FillSettings, fill
    from moldfiber.io.mesh import load_mesh
    from moldfiber.physics.rheology import make_viscosity

    cav = load_mesh(Path(__file__).resolve().parents[1] / "meshes" / "disk.py", params={"size": 2e-3})
    dts = []
    res = fill(cav, make_viscosity(dict(law="power_law", m=2.0e4, n=0.4)), flow_rate=2e-5, switchover=switchover,
               settings=FillSettings(kinematics=False), callback=lambda s: dts.append(s.dt))
    assert not res.short_shot and res.filled_fraction == pytest.approx(1.0, abs=1e-12)
    assert min(dts) > 1e-6 * res.fill_time_s, sorted(dts)[:3]
    assert res.max_mass_error < 1e-10
    assert np.all(np.isfinite(res.fill_time)) and np.nanmax(res.fill_time) <= res.fill_time_s * (1 + 1e-12)
