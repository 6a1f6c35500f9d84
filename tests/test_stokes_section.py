"""A thin slot section: Stokes and Hele-Shaw agree on pressure, velocity profile and orientation.

Both fill a 20 mm long, 2 mm thick film-gated slot at 1e-4 m^2/s per width
(Hele-Shaw on a 2 mm wide strip), Newtonian 500 Pa s, the flow-dependent
pARD-RSC model of PBT-GF30 from an isotropic inlet. Away from the gate and
the front (x = 12 mm, 6 gaps from both) the flow is the same parabola, and the
orientation of the shell agrees; the core and the skin are where the 3D
kinematics differ (gate entrance, fountain flow).

The same against a thin plate in 3D (tetrahedra, the melt-only fill): a
film-gated slab of the same length and gap, one element wide between two
symmetry planes (free slip: a strip of an infinitely wide plate), 1e-4 m^2/s
per width; the 3D transport (P1 nodes, 9 across the gap) must give the
Hele-Shaw shell orientation (20 layers).
"""

import numpy as np
import pytest
from skfem import MeshTet

from moldfiber.solvers.hele_shaw import FillSettings, fill, layer_positions
from moldfiber.io.volume_mesh import cavity_from_arrays, load_volume_mesh
from moldfiber.solvers.stokes.fill import StokesSettings, stokes_fill
from moldfiber.post.through_thickness import through_thickness
from moldfiber.solvers.callbacks import StepCallbacks
from moldfiber.solvers.transport.volume import SectionOrientation, VolumeOrientation
from moldfiber.io.mesh import load_mesh
from moldfiber.physics.rheology import make_viscosity
from moldfiber.solvers.transport.run import OrientationRun
from moldfiber.io.materials import orientation_sets

MU, Q, B, SIZE, LENGTH, WIDTH = 500.0, 1.0e-4, 1.0e-3, 2.5e-4, 0.02, 0.002
MODEL = dict(model="flow_dependent", closure="ibof", params=orientation_sets("pbt_gf30"))
X0 = 0.012  # m, the comparison position


@pytest.fixture(scope="module")
def stokes():
    cav = load_volume_mesh("meshes/section.py", dim=2, params=dict(size=SIZE, length=LENGTH))
    steps = []
    ori = SectionOrientation(cav, **MODEL)
    res = stokes_fill(cav, make_viscosity({"law": "newtonian", "mu": MU}), flow_rate=Q,
                      settings=StokesSettings(steps=40), callback=StepCallbacks(ori, steps.append))
    return cav, res, steps, ori


@pytest.fixture(scope="module")
def hele_shaw():
    cav = load_mesh("meshes/strip.py", params=dict(size=SIZE, L=LENGTH, W=WIDTH))
    steps = []
    run = OrientationRun(cav, 20, **MODEL, inlet=np.eye(3) / 3.0)

    def cb(s):
        steps.append(s)
        run(s)

    res = fill(cav, make_viscosity({"law": "newtonian", "mu": MU}), flow_rate=Q * WIDTH, switchover=1.0,
               settings=FillSettings(layers=20, steps=40), callback=cb)
    return cav, res, steps, run


def _at_fraction(steps, V, frac):
    return next(s for s in steps if s.fill @ V >= frac * V.sum())


def _developed_gradients(cs, ss, ch, sh, frac):
    """The Stokes and Hele-Shaw steps at fill fraction ``frac`` and their pressure gradients (Pa/m) in the
    developed region behind the front (0.3-0.7 of the front position; Stokes: the core, |z| < 0.3 b)."""
    s = _at_fraction(ss, cs.nodal_volumes(), frac)
    h = _at_fraction(sh, ch.nodal_volumes(), frac)
    xs, zs = cs.mesh.p[0], cs.mesh.p[-1]   # an x-z section or x-y-z
    xh = ch.mesh.p[0]
    x_f = frac * LENGTH
    sel_s = (np.abs(zs) < 0.3 * B) & (xs > 0.3 * x_f) & (xs < 0.7 * x_f)
    sel_h = (xh > 0.3 * x_f) & (xh < 0.7 * x_f)
    g_s = np.polyfit(xs[sel_s], s.pressure[sel_s], 1)[0]
    g_h = np.polyfit(xh[sel_h], h.pressure[sel_h], 1)[0]
    return s, h, g_s, g_h


def test_pressure_agrees(stokes, hele_shaw):
    cs, rs, ss, _ = stokes
    ch, rh, sh, _ = hele_shaw
    for frac in (0.4, 0.8):
        s, h, g_s, g_h = _developed_gradients(cs, ss, ch, sh, frac)
        assert abs(g_s / g_h - 1) < 0.01, f"fill {frac}: dp/dx Stokes {g_s:.4g}, Hele-Shaw {g_h:.4g} Pa/m"
        # gate pressures: Stokes adds the gate entrance and the front region (under a gap length of slot)
        dp = s.gate_pressure - h.gate_pressure
        assert 0 < dp < 12 * MU * Q / (2 * B) ** 2, f"fill {frac}: gate pressure {s.gate_pressure:.4g} vs " \
                                                      f"{h.gate_pressure:.4g} Pa"


def test_gapwise_velocity_profile_agrees(stokes, hele_shaw):
    cs, _, ss, _ = stokes
    ch, _, sh, _ = hele_shaw
    s = _at_fraction(ss, cs.nodal_volumes(), 0.7)
    h = _at_fraction(sh, ch.nodal_volumes(), 0.7)
    x0 = 0.35 * LENGTH
    xs, zs = cs.mesh.p
    col = np.abs(xs - x0) < 0.6 * SIZE  # the Stokes nodes of one column, pointwise
    u_s = s.u[col, 0, 0]
    xh, yh = ch.mesh.p
    i = np.argmin(np.abs(xh - x0) + np.abs(yh - 0.5 * WIDTH))
    zeta, _ = layer_positions(20)
    zh = np.concatenate([[-1.0], zeta, [1.0]]) * B  # no slip at the walls
    u_h = np.interp(zs[col], zh, np.concatenate([[0.0], h.u[i, :, 0], [0.0]]))
    err = np.max(np.abs(u_s - u_h)) / u_h.max()
    assert err < 0.02, f"u(z) Stokes vs Hele-Shaw: {err:.3f} of the centre velocity"


def test_orientation_agrees_away_from_gate_and_front(stokes, hele_shaw):
    cs, _, _, ori = stokes
    ch, _, _, run = hele_shaw
    zc, A_s = through_thickness(cs, ori.A, X0, half_width=0.6 * SIZE, bins=10)
    xh, yh = ch.mesh.p
    i = np.argmin(np.abs(xh - X0) + np.abs(yh - 0.5 * WIDTH))
    zeta, _ = layer_positions(20)
    A_h = run.full_A()[i]
    A_hi = np.stack([[np.interp(zc, 0.5 * zeta, A_h[:, a, b]) for b in range(3)] for a in range(3)], -1)
    A_hi = A_hi.transpose(1, 0, 2)
    # symmetric, trace 1, realizable
    assert np.allclose(ori.A.trace(axis1=1, axis2=2), 1.0, atol=1e-8)
    assert np.all(np.linalg.eigvalsh(ori.A) > -1e-8)
    shell = (np.abs(zc) > 0.2) & (np.abs(zc) < 0.45)
    d11 = np.abs(A_s[shell, 0, 0] - A_hi[shell, 0, 0])
    assert d11.max() < 0.03, f"shell A11 Stokes {A_s[shell, 0, 0]} vs Hele-Shaw {A_hi[shell, 0, 0]}"
    # both see a shell aligned with the flow and a less aligned core
    core = np.abs(zc) < 0.1
    assert np.all(A_s[shell, 0, 0] > A_s[core, 0, 0].max())


HX, W3 = 5.0e-4, 5.0e-4  # 3D element length and slab width, m


@pytest.fixture(scope="module")
def stokes3d():
    m = MeshTet.init_tensor(np.linspace(0, LENGTH, int(round(LENGTH / HX)) + 1), np.array([0.0, W3]),
                            np.linspace(-B, B, 9))
    gate = m.facets[:, m.facets_satisfying(lambda x: x[0] < 1e-12)]
    sym = m.facets[:, m.facets_satisfying(lambda x: (x[1] < 1e-12) | (x[1] > W3 - 1e-12), boundaries_only=True)]
    cav = cavity_from_arrays(m.p, m.t, gate=gate, symmetry=sym, source="slab")
    steps = []
    ori = VolumeOrientation(cav, **MODEL)
    res = stokes_fill(cav, make_viscosity({"law": "newtonian", "mu": MU}), flow_rate=Q * W3,
                      settings=StokesSettings(steps=40), callback=StepCallbacks(ori, steps.append))
    return cav, res, steps, ori


def test_3d_mass_and_fill_time(stokes3d):
    cav, res, _, _ = stokes3d
    assert not res.short_shot and res.max_mass_error < 1e-12
    assert res.fill_time_s == pytest.approx(LENGTH * 2 * B / Q, rel=1e-9)


def test_3d_pressure_gradient_agrees(stokes3d, hele_shaw):
    cs, _, ss, _ = stokes3d
    ch, _, sh, _ = hele_shaw
    for frac in (0.4, 0.8):
        _, _, g_s, g_h = _developed_gradients(cs, ss, ch, sh, frac)
        assert abs(g_s / g_h - 1) < 0.01, f"fill {frac}: dp/dx Stokes 3D {g_s:.4g}, Hele-Shaw {g_h:.4g} Pa/m"
        assert g_h == pytest.approx(-12 * MU * Q / (2 * B) ** 3, rel=0.01)


def test_3d_gapwise_velocity_profile_agrees(stokes3d, hele_shaw):
    cs, _, ss, _ = stokes3d
    ch, _, sh, _ = hele_shaw
    s = _at_fraction(ss, cs.nodal_volumes(), 0.7)
    h = _at_fraction(sh, ch.nodal_volumes(), 0.7)
    x0 = 0.35 * LENGTH
    xs, _, zs = cs.mesh.p
    col = np.abs(xs - x0) < 0.6 * HX
    assert np.max(np.abs(s.u[col, 0, 1])) < 1e-3 * np.max(s.u[col, 0, 0])  # nothing crosses the symmetry planes
    xh, yh = ch.mesh.p
    i = np.argmin(np.abs(xh - x0) + np.abs(yh - 0.5 * WIDTH))
    zeta, _ = layer_positions(20)
    zh = np.concatenate([[-1.0], zeta, [1.0]]) * B
    u_h = np.interp(zs[col], zh, np.concatenate([[0.0], h.u[i, :, 0], [0.0]]))
    err = np.max(np.abs(s.u[col, 0, 0] - u_h)) / u_h.max()
    assert err < 0.02, f"u(z) Stokes 3D vs Hele-Shaw: {err:.3f} of the centre velocity"


def test_3d_orientation_agrees_away_from_gate_and_front(stokes3d, hele_shaw):
    cs, _, _, ori = stokes3d
    ch, _, _, run = hele_shaw
    x, _, z = cs.mesh.p
    col = np.abs(x - X0) < 1e-9  # the nodes of the column at X0 (both symmetry planes), per level
    zl = np.unique(z[col])
    zc = zl / (2 * B)
    A_s = np.stack([ori.A[col & (z == v)].mean(axis=0) for v in zl])
    xh, yh = ch.mesh.p
    i = np.argmin(np.abs(xh - X0) + np.abs(yh - 0.5 * WIDTH))
    zeta, _ = layer_positions(20)
    A_h = run.full_A()[i]
    A11_h = np.interp(zc, 0.5 * zeta, A_h[:, 0, 0])
    assert np.allclose(ori.A.trace(axis1=1, axis2=2), 1.0, atol=1e-8)
    shell = (np.abs(zc) > 0.2) & (np.abs(zc) < 0.45)
    d11 = np.abs(A_s[shell, 0, 0] - A11_h[shell])
    assert d11.max() < 0.05, f"shell A11 Stokes 3D {A_s[shell, 0, 0]} vs Hele-Shaw {A11_h[shell]}"
    core = np.abs(zc) < 0.1
    assert np.all(A_s[shell, 0, 0] > A_s[core, 0, 0].max())
