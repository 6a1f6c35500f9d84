"""Stokes fill in 3D (tetrahedra): a film-gated rectangular duct against the duct solution and mass balance."""

import numpy as np
import pytest
from skfem import MeshTet

from moldfiber.io.volume_mesh import cavity_from_arrays, load_volume_mesh
from moldfiber.solvers.stokes.fill import StokesSettings, stokes_fill
from moldfiber.solvers.callbacks import StepCallbacks
from moldfiber.solvers.transport.volume import VolumeOrientation
from moldfiber.solvers.stokes.analytic import duct_pressure_drop
from moldfiber.physics.rheology import make_viscosity
from moldfiber.io.materials import orientation_sets

L, W, H, MU, Q = 0.012, 0.003, 0.002, 500.0, 1.0e-7  # m, m, m, Pa s, m^3/s


@pytest.fixture(scope="module")
def run():
    m = MeshTet.init_tensor(np.linspace(0, L, 13), np.linspace(0, W, 5), np.linspace(-H / 2, H / 2, 3))
    gate = m.facets[:, m.facets_satisfying(lambda x: x[0] < 1e-12)]
    cav = cavity_from_arrays(m.p, m.t, gate=gate, source="duct")
    steps = []
    ori = VolumeOrientation(cav, model="flow_dependent", params=orientation_sets("pbt_gf30"))
    res = stokes_fill(cav, make_viscosity({"law": "newtonian", "mu": MU}), flow_rate=Q,
                      settings=StokesSettings(steps=20, linear_solver="direct"),
                      callback=StepCallbacks(ori, steps.append))
    return cav, res, steps, ori


def test_mass_balance_and_fill_time(run):
    cav, res, _, _ = run
    assert not res.short_shot
    assert res.max_mass_error < 1e-12
    assert res.fill_time_s == pytest.approx(L * W * H / Q, rel=1e-9)


def test_front_and_pressure_follow_the_duct_solution(run):
    cav, res, steps, _ = run
    x = cav.mesh.p[0]
    dx = L / 12
    t = np.array([s.time for s in steps])
    x_f = Q * t / (W * H)
    front = np.array([x[s.filled].max() if s.filled.any() else 0.0 for s in steps])
    sel = (t > 0.2 * res.fill_time_s) & (t < 0.9 * res.fill_time_s)
    assert np.max(np.abs(front[sel] - x_f[sel])) < 2 * dx
    p = np.array([s.gate_pressure for s in steps])
    slope = np.polyfit(t[sel], p[sel], 1)[0]
    ref = duct_pressure_drop(Q, length=1.0, W=W, H=H, mu=MU) * Q / (W * H)  # (dp/dx) (dx_f/dt), side walls
    assert abs(slope / ref - 1) < 0.05, f"dp/dt {slope:.4g} vs duct {ref:.4g} Pa/s"
    # a 3D field in the part's frame: the flow goes along x, u_x peaks in the middle of the section
    s = steps[len(steps) // 2]
    assert s.u.shape == (cav.n_nodes, 1, 3) and s.L.shape == (cav.n_nodes, 1, 3, 3)
    y, z = cav.mesh.p[1], cav.mesh.p[2]
    mid = s.filled & (x > 0.3 * x_f[len(steps) // 2]) & (x < 0.6 * x_f[len(steps) // 2])
    centre = mid & (np.abs(y - W / 2) < 1e-9) & (np.abs(z) < 1e-9)
    assert np.all(s.u[centre, 0, 0] > 1.5 * Q / (W * H))


def test_orientation_in_3d_shell_aligned_core_less(run):
    cav, _, _, ori = run
    A = ori.A
    assert np.allclose(np.trace(A, axis1=1, axis2=2), 1.0, atol=1e-8)
    assert np.all(np.linalg.eigvalsh(A) > -1e-8)
    x, y, z = cav.mesh.p
    mid = (x > 0.3 * L) & (x < 0.7 * L) & (np.abs(y - W / 2) < 1e-9)
    shell, core = mid & np.isclose(np.abs(z), H / 2), mid & np.isclose(z, 0.0)
    # strongly sheared near the walls (A11 large), weakly in the core
    assert A[shell, 0, 0].mean() > A[core, 0, 0].mean() + 0.1


def test_plate_with_sprue_mesh_loads():
    cav = load_volume_mesh("meshes/plate3d.py", dim=3, params=dict(size=4e-3, Lx=0.04, Ly=0.02))
    assert cav.dim == 3 and set(cav.region_names) == {"plate", "sprue"}
    assert {"pos1", "pos2", "pos3"} <= set(cav.points)
    assert cav.gate_facets.size > 0
    # the gate is the sprue's top: all its nodes at z = h/2 + sprue length
    assert np.allclose(cav.mesh.p[2, cav.gate_nodes()], 1e-3 + 0.01)


@pytest.mark.slow
def test_housing_fill_ends_without_a_round_off_step():
    """The melt-only fill stops at a round-off remainder: the 7.4k-tetrahedron housing took one more solve
    at the fill end with a few open nodes at p = 0, and its gate pressure jumped 38.2 -> 68.1 MPa there
    (about 110 s on 2 cores)."""
    from pathlib import Path

    cav = load_volume_mesh(Path(__file__).resolve().parents[1] / "meshes" / "housing3d.py", dim=3,
                           params={"size": 3.5e-3})
    res = stokes_fill(cav, make_viscosity({"law": "power_law", "m": 2e4, "n": 0.4}), flow_rate=2.05e-5,
                      settings=StokesSettings(steps=40))
    t, p = np.array(res.time_s), np.array(res.gate_pressure_Pa)
    assert not res.short_shot and res.max_mass_error < 1e-12
    assert 1 - t[-1] / res.fill_time_s > 1e-6, "the last step starts at the fill end"
    # the gate pressure rises smoothly to the end (8 % in the last step), no spike
    assert p[-1] < 1.3 * p[-2], p[-3:]
    assert res.max_pressure_Pa == p[-1]
