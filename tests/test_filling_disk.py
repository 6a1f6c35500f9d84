"""Center-gated disk against the closed forms of DESIGN.md section 6 (radial Hele-Shaw flow)."""

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from moldfiber.solvers.hele_shaw import FillSettings, fill
from moldfiber.solvers.hele_shaw.gapwise import layer_kinematics
from moldfiber.solvers.hele_shaw.fluidity import stress_integrals
from moldfiber.io.mesh import load_mesh
from moldfiber.physics.flowtype import manas_zloczower
from moldfiber.physics.rheology import make_viscosity

MESHES = Path(__file__).resolve().parents[1] / "meshes"
R, R0, B, Q, MU = 0.05, 0.002, 1.0e-3, 1.0e-5, 500.0  # m, m, m (half gap), m^3/s, Pa s
DEFAULT_SIZE = 1.5e-3
NEWTONIAN = dict(law="newtonian", mu=MU)


def front_radius(mesh, f):
    """Mean radius of the points where the P1 fill fraction crosses 1/2, m (NaN if none)."""
    a, b = mesh.facets
    cross = (f[a] - 0.5) * (f[b] - 0.5) < 0
    if not np.any(cross):
        return np.nan
    s = (0.5 - f[a][cross]) / (f[b][cross] - f[a][cross])
    pts = mesh.p[:, a[cross]] * (1 - s) + mesh.p[:, b[cross]] * s
    return float(np.hypot(*pts).mean())


def exact_front(t):
    return np.sqrt(R0**2 + Q * t / (2 * np.pi * B))


def exact_gate_pressure(rf):
    return 3 * MU * Q / (4 * np.pi * B**3) * np.log(rf / R0)


@lru_cache(maxsize=None)
def run_disk(size, layers=0, probe_radius=0.04):
    """Fill the disk; return histories and the kinematics of the first step with the front past probe_radius."""
    cav = load_mesh(MESHES / "disk.py", params={"size": size})
    rows, snap = [], {}

    def record(s):
        rf = front_radius(cav.mesh, s.fill)
        rows.append((s.time, s.gate_pressure, rf))
        if layers and not snap and rf > probe_radius:
            snap.update(step=s)

    st = FillSettings(layers=max(layers, 1), kinematics=bool(layers))
    res = fill(cav, make_viscosity(NEWTONIAN), flow_rate=Q, settings=st, callback=record)
    return cav, res, np.array(rows), snap.get("step")


def history_errors(size):
    """Max relative errors of gate pressure and front radius, front 1 mm from the gate to 1 mm from the rim.

    Beyond that the front meets the rim, which the closed form does not know,
    and the fill switches to pressure control at 99 % (``switchover``).
    """
    _, _, rows = run_disk(size)[:3]
    t, p, rf = rows.T
    ra = exact_front(t)
    win = (ra >= R0 + 1.0e-3) & (ra <= R - 1.0e-3)
    e_p = np.abs(p[win] / exact_gate_pressure(ra[win]) - 1).max()
    e_r = np.abs(rf[win] / ra[win] - 1).max()
    return e_p, e_r


def test_disk_histories_within_2_percent_at_the_default_mesh():
    e_p, e_r = history_errors(DEFAULT_SIZE)
    assert e_p < 0.02, f"gate pressure history: max relative error {e_p:.2e}"
    assert e_r < 0.02, f"front radius history: max relative error {e_r:.2e}"


def test_disk_fill_time_and_mass():
    cav, res, _, _ = run_disk(DEFAULT_SIZE)
    vol = cav.nodal_volumes().sum()  # polygonal disk volume
    # the last 1 % fills under pressure control at the switchover pressure: a little slower
    assert vol / Q <= res.fill_time_s < 1.001 * vol / Q
    assert res.max_mass_error < 1e-10
    assert res.n_steps < 200


def _order(sizes, errors):
    return np.polyfit(np.log(sizes), np.log(errors), 1)[0]


def test_disk_error_falls_under_refinement():
    sizes = [2 * DEFAULT_SIZE, DEFAULT_SIZE]
    errs = np.array([history_errors(h) for h in sizes])
    for k, name in enumerate(["gate pressure", "front radius"]):
        order = _order(sizes, errs[:, k])
        msg = f"{name}: errors {errs[:, k]} at sizes {sizes}, observed order {order:.2f}"
        assert errs[1, k] < errs[0, k], msg
        assert order > 0.5, msg


@pytest.mark.slow
def test_disk_error_falls_under_refinement_three_levels():
    sizes = [2 * DEFAULT_SIZE, DEFAULT_SIZE, DEFAULT_SIZE / 2]
    errs = np.array([history_errors(h) for h in sizes])
    for k, name in enumerate(["gate pressure", "front radius"]):
        order = _order(sizes, errs[:, k])
        assert np.all(np.diff(errs[:, k]) < 0) and order > 0.5, f"{name}: {errs[:, k]}, order {order:.2f}"


def test_fill_time_is_radially_symmetric():
    """The radius the exact front has at each node's fill time: the same all round a ring."""
    cav, res, _, _ = run_disk(DEFAULT_SIZE)
    r = np.hypot(*cav.mesh.p)
    r_fill = exact_front(res.fill_time)
    spread = []
    for lo in np.arange(0.005, 0.045, 0.005):
        ring = (r >= lo) & (r < lo + 0.002)
        spread.append(np.std(r_fill[ring] - r[ring]))
    spread = np.array(spread) / DEFAULT_SIZE
    assert spread.max() < 0.25, f"spread of the fill radius on rings, in elements: {np.round(spread, 3)}"
    inner = (r > 0.005) & (r < 0.045)
    lag = np.abs(r_fill[inner] - r[inner]) / DEFAULT_SIZE
    assert lag.max() < 1.0, f"fill radius off the node radius by {lag.max():.2f} elements"


def disk_kinematics_errors(size):
    """Relative RMS errors of L_rr, L_tt, L_rz against the analytic field, 8 mm < r < 30 mm."""
    cav, _, _, s = run_disk(size, layers=21)
    x, y = cav.mesh.p
    r = np.hypot(x, y)
    sel = (r > 0.008) & (r < 0.030)
    er = np.stack([x, y]) / r
    z = s.z[sel]  # (n, k)
    rr = r[sel][:, None]
    vr = 3 * Q / (8 * np.pi * rr * B) * (1 - (z / B) ** 2)
    dvdz = -3 * Q / (8 * np.pi * rr * B) * 2 * z / B**2
    Lp = s.L[sel]
    e = er[:, sel].T
    t = np.stack([-e[:, 1], e[:, 0]], 1)
    L_rr = np.einsum("na,nkab,nb->nk", e, Lp[:, :, :2, :2], e)
    L_tt = np.einsum("na,nkab,nb->nk", t, Lp[:, :, :2, :2], t)
    L_rz = np.einsum("na,nka->nk", e, Lp[:, :, :2, 2])

    def rel(a, b):
        return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2)))

    return rel(L_rr, -vr / rr), rel(L_tt, vr / rr), rel(L_rz, dvdz), s, sel


def test_disk_kinematics_match_the_analytic_field():
    e_rr, e_tt, e_rz, s, sel = disk_kinematics_errors(DEFAULT_SIZE)
    assert e_rr < 0.05 and e_tt < 0.05, f"in-plane L: rel. RMS errors L_rr {e_rr:.3f}, L_tt {e_tt:.3f}"
    assert e_rz < 0.01, f"L_rz rel. RMS error {e_rz:.4f}"


def test_disk_kinematics_converge_under_refinement():
    sizes = [2 * DEFAULT_SIZE, DEFAULT_SIZE]
    errs = np.array([disk_kinematics_errors(h)[:3] for h in sizes])
    orders = [_order(sizes, errs[:, k]) for k in range(3)]
    msg = f"errors (L_rr, L_tt, L_rz) {errs.tolist()} at sizes {sizes}; observed orders {np.round(orders, 2)}"
    assert np.all(errs[1] < errs[0]), msg
    # measured: errors (0.069, 0.053, 0.011) -> (0.025, 0.024, 0.0048), orders 1.48, 1.15, 1.25
    assert min(orders) > 0.8, msg


def test_L_rz_sign_and_trace():
    cav, _, _, s = run_disk(DEFAULT_SIZE, layers=21)
    x, y = cav.mesh.p
    r = np.hypot(x, y)
    sel = (r > 0.008) & (r < 0.030)
    e = (np.stack([x, y]) / r)[:, sel].T
    L_rz = np.einsum("na,nka->nk", e, s.L[sel][:, :, :2, 2])
    z = s.z[sel]
    assert np.all(L_rz[z > 0] < 0) and np.all(L_rz[z < 0] > 0)
    np.testing.assert_allclose(np.trace(s.L, axis1=-2, axis2=-1), 0.0, atol=1e-9 * np.abs(s.L).max())


def test_mz_is_one_at_the_midplane_and_half_at_the_walls():
    cav, res, _, s = run_disk(DEFAULT_SIZE, layers=21)
    x, y = cav.mesh.p
    r = np.hypot(x, y)
    sel = (r > 0.008) & (r < 0.030)
    mid = 10  # 21 Chebyshev layers: layer 10 sits at z = 0
    assert abs(s.z[sel, mid]).max() < 1e-15
    m = s.mz[sel, mid]  # exact: 1 (pure planar extension); the recovered dq adds a little rotation
    assert np.median(m) > 0.995 and m.min() > 0.9, (np.median(m), m.min())
    # at the walls (|z| = b exactly) the flow is simple shear: Mz = 0.5
    tab = stress_integrals(make_viscosity(NEWTONIAN).shear_rate)
    _, Lw = layer_kinematics(s.grad_p[sel], s.q[sel], s.dq[sel], 0.5 * cav.nodal_thickness()[sel],
                             np.array([-1.0, 1.0]), tab)
    np.testing.assert_allclose(manas_zloczower(Lw), 0.5, atol=1e-12)
    # and in between Mz falls monotonically from the midplane to the wall
    assert np.all(np.diff(s.mz[sel][:, mid:], axis=1) < 1e-9)
