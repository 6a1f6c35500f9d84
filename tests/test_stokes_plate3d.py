"""A thin plate in 3D: Stokes (tetrahedra) and Hele-Shaw agree on pressure, u(z) and orientation.

A film-gated slab, 20 mm long and 2 mm thick, one element wide between two symmetry
planes (free slip: a strip of an infinitely wide plate), filled at 1e-4 m^2/s per
width; Hele-Shaw fills a 2 mm wide strip at the same rate per width. Newtonian
500 Pa s, the flow-dependent pARD-RSC model of PBT-GF30 from an isotropic inlet.
Away from the gate and the front both are the same parabola; the 3D transport
(P1 nodes, 9 across the gap) must give the Hele-Shaw shell orientation (20 layers).
"""

import numpy as np
import pytest
from skfem import MeshTet

from moldfiber.filling import FillSettings, fill, layer_positions
from moldfiber.filling.stokes.cavity import cavity_from_arrays
from moldfiber.filling.stokes.fill import StokesSettings, stokes_fill
from moldfiber.filling.stokes.orientation import VolumeOrientation, through_thickness
from moldfiber.mesh import load_mesh
from moldfiber.rheology import make_viscosity
from moldfiber.transport.run import OrientationRun

MU, Q, B, LENGTH, WIDTH = 500.0, 1.0e-4, 1.0e-3, 0.02, 0.002  # Pa s, m^2/s, half gap, m, m
HX, W3 = 5.0e-4, 5.0e-4  # 3D element length and slab width, m
MODEL = dict(model="flow_dependent", closure="ibof", params={"material": "pbt_gf30"})
X0 = 0.012  # m, the comparison position (6 gaps from the gate and from the end)


@pytest.fixture(scope="module")
def stokes():
    m = MeshTet.init_tensor(np.linspace(0, LENGTH, int(round(LENGTH / HX)) + 1), np.array([0.0, W3]),
                            np.linspace(-B, B, 9))
    gate = m.facets[:, m.facets_satisfying(lambda x: x[0] < 1e-12)]
    sym = m.facets[:, m.facets_satisfying(lambda x: (x[1] < 1e-12) | (x[1] > W3 - 1e-12), boundaries_only=True)]
    cav = cavity_from_arrays(m.p, m.t, gate=gate, symmetry=sym, source="slab")
    steps = []
    ori = VolumeOrientation(cav, **MODEL, then=steps.append)
    res = stokes_fill(cav, make_viscosity({"law": "newtonian", "mu": MU}), flow_rate=Q * W3,
                      settings=StokesSettings(steps=40), callback=ori)
    return cav, res, steps, ori


@pytest.fixture(scope="module")
def hele_shaw():
    cav = load_mesh("meshes/strip.py", params=dict(size=2.5e-4, L=LENGTH, W=WIDTH))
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


def test_mass_and_fill_time(stokes):
    cav, res, _, _ = stokes
    assert not res.short_shot and res.max_mass_error < 1e-12
    assert res.fill_time_s == pytest.approx(LENGTH * 2 * B / Q, rel=1e-9)


def test_pressure_gradient_agrees(stokes, hele_shaw):
    cs, _, ss, _ = stokes
    ch, _, sh, _ = hele_shaw
    for frac in (0.4, 0.8):
        s = _at_fraction(ss, cs.nodal_volumes(), frac)
        h = _at_fraction(sh, ch.nodal_volumes(), frac)
        xs, _, zs = cs.mesh.p
        xh = ch.mesh.p[0]
        x_f = frac * LENGTH
        sel_s = (np.abs(zs) < 0.3 * B) & (xs > 0.3 * x_f) & (xs < 0.7 * x_f)
        sel_h = (xh > 0.3 * x_f) & (xh < 0.7 * x_f)
        g_s = np.polyfit(xs[sel_s], s.pressure[sel_s], 1)[0]
        g_h = np.polyfit(xh[sel_h], h.pressure[sel_h], 1)[0]
        assert abs(g_s / g_h - 1) < 0.01, f"fill {frac}: dp/dx Stokes 3D {g_s:.4g}, Hele-Shaw {g_h:.4g} Pa/m"
        assert g_h == pytest.approx(-12 * MU * Q / (2 * B) ** 3, rel=0.01)


def test_gapwise_velocity_profile_agrees(stokes, hele_shaw):
    cs, _, ss, _ = stokes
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


def test_orientation_agrees_away_from_gate_and_front(stokes, hele_shaw):
    cs, _, _, ori = stokes
    ch, _, _, run = hele_shaw
    zc, A_s = through_thickness(cs, ori.A, (X0, 0.5 * W3), half_width=0.6 * HX, bins=8)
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
