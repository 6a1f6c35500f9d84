"""Stokes fill of a 2 mm slot section (x-z): mass balance, front advance, pressure, fountain flow, Mz.

References: the film-gated strip (DESIGN.md section 6: ``x_f = q t / H``,
``p_gate = 12 mu q x_f / H^3`` per unit width), exact volume conservation, and
the seed paper's Figure 14b (Mz close to 0.5 at the walls, larger in the core).
"""

import numpy as np
import pytest

from moldfiber.io.volume_mesh import load_volume_mesh
from moldfiber.solvers.stokes.fill import StokesSettings, stokes_fill
from moldfiber.solvers.callbacks import StepCallbacks
from moldfiber.solvers.stokes.record import AtFill
from moldfiber.physics.rheology import make_viscosity

MU, Q, B, SIZE = 500.0, 1.0e-4, 1.0e-3, 2.5e-4  # Pa s, m^2/s per width, half gap m, element size m
H = 2 * B


@pytest.fixture(scope="module")
def run():
    cav = load_volume_mesh("meshes/section.py", dim=2, params=dict(size=SIZE, length=0.02))
    steps = []
    rec = AtFill(cav.n_nodes)
    res = stokes_fill(cav, make_viscosity({"law": "newtonian", "mu": MU}), flow_rate=Q,
                      settings=StokesSettings(steps=40), callback=StepCallbacks(rec, steps.append))
    return cav, res, steps, rec


def test_mass_and_front_advance_with_injected_volume(run):
    cav, res, steps, _ = run
    V = cav.nodal_volumes()
    assert not res.short_shot
    assert res.max_mass_error < 1e-12, f"mass error {res.max_mass_error:.2e}"
    assert res.fill_time_s == pytest.approx(V.sum() / Q, rel=1e-9)
    x, z = cav.mesh.p
    core = np.abs(z) < 0.2 * B
    errs = []
    for s in steps[5:-3]:
        x_f = Q * s.time / H  # analytic front position (flat front, film gate)
        x_full = x[core & s.filled].max()
        errs.append(x_full - x_f)
    errs = np.array(errs)
    assert np.max(np.abs(errs)) < 2 * SIZE, f"front off the injected volume by up to {np.abs(errs).max():.2e} m"


def test_gate_pressure_rises_at_the_hele_shaw_rate(run):
    _, res, steps, _ = run
    t = np.array([s.time for s in steps])
    p = np.array([s.gate_pressure for s in steps])
    sel = (t > 0.25 * res.fill_time_s) & (t < 0.9 * res.fill_time_s)
    slope = np.polyfit(t[sel], p[sel], 1)[0]
    ref = 12 * MU * Q / H ** 3 * (Q / H)  # dp/dt = 12 mu q / H^3 * dx_f/dt
    assert abs(slope / ref - 1) < 0.03, f"dp/dt {slope:.4g} Pa/s, Hele-Shaw {ref:.4g} Pa/s"
    # the offset (gate entrance + front) is below what one gap length of slot flow costs
    offset = np.mean(p[sel] - 12 * MU * Q * (Q * t[sel] / H) / H ** 3)
    assert 0 < offset < 12 * MU * Q * H / H ** 3, f"entrance/front pressure {offset:.3g} Pa"


def test_fountain_flow_at_the_front(run):
    cav, res, steps, _ = run
    s = next(s for s in steps if s.fill @ cav.nodal_volumes() > 0.5 * cav.nodal_volumes().sum())
    x, z = cav.mesh.p
    x_f = Q * s.time / H
    U = Q / H
    u, w = s.u[:, 0, 0], s.u[:, 0, 2]
    assert np.all(s.u[:, 0, 1] == 0.0) and np.all(s.L[:, 0, 1, :] == 0.0)  # plane strain
    mid = (np.abs(z) > 0.2 * B) & (np.abs(z) < 0.8 * B)
    front = mid & (s.fill > 0) & (x > x_f - H) & (x < x_f + 0.5 * H)
    behind = (x > x_f - 4 * H) & (x < x_f - 2 * H)
    out = np.mean(w[front] * np.sign(z[front])) / U  # core -> walls
    assert out > 0.03, f"transverse velocity towards the walls at the front {out:.3f} U"
    assert np.max(np.abs(w[behind])) < 0.01 * U
    core = behind & (np.abs(z) < 0.1 * B)
    assert np.mean(u[core]) / U == pytest.approx(1.5, abs=0.03)  # developed parabola behind the front
    # in the front's frame the core melt runs into the front and slows down there
    at = (np.abs(z) < 0.1 * B) & (np.abs(x - x_f) < 0.5 * SIZE + 0.25 * H)
    assert np.mean(u[at]) / U < 1.4


def test_mz_at_fill_half_at_walls_higher_in_core(run):
    cav, _, _, rec = run
    x, z = cav.mesh.p
    mz = np.maximum(rec.mz, 0.5)  # clipped as the flow-dependent model uses it (seed eq. 44)
    near = np.abs(x - 0.010) < 1e-3  # position 1
    wall = near & (np.abs(z) > 0.6 * B)
    core = near & (np.abs(z) < 0.2 * B)
    assert np.all(np.isfinite(rec.mz[near]))
    assert np.mean(mz[wall]) == pytest.approx(0.5, abs=0.02)
    assert np.mean(mz[core]) > 0.55, f"core Mz {np.mean(mz[core]):.3f}"


def test_bad_input_is_named(tmp_path):
    with pytest.raises(ValueError, match="flow rate must be positive"):
        cav = load_volume_mesh("meshes/section.py", dim=2, params=dict(size=5e-4, length=0.004))
        stokes_fill(cav, make_viscosity({"law": "newtonian", "mu": MU}), flow_rate=-1.0)
    with pytest.raises(ValueError, match="does not exist"):
        load_volume_mesh(tmp_path / "nope.py", dim=2)
    with pytest.raises(ValueError, match="dim must be"):
        load_volume_mesh("meshes/section.py", dim=1)
