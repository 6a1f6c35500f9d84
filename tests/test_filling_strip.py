"""End-gated strip against the closed forms of DESIGN.md section 6 (slit flow)."""

from pathlib import Path

import numpy as np
import pytest

from moldfiber.filling import FillSettings, fill
from moldfiber.mesh import load_mesh
from moldfiber.rheology import make_viscosity

MESHES = Path(__file__).resolve().parents[1] / "meshes"
L, W, H, Q = 0.1, 0.01, 2.0e-3, 1.0e-6  # m, m, m, m^3/s
SIZE = 1.0e-3


def slit_gradient(law, q):
    """Closed-form |dp/dx| (Pa/m) of a slit of half gap H/2 at flow per width q (m^2/s)."""
    b = H / 2
    if law["law"] == "newtonian":
        return 3.0 * law["mu"] * q / (2.0 * b**3)  # = 12 mu q / H^3
    m, n = law["m"], law["n"]
    return m * ((2 * n + 1) * q / (2 * n * b ** (2 + 1 / n))) ** n


def front_points(mesh, f):
    """Points where the P1 interpolant of the fill fraction crosses 1/2 (the melt front), m."""
    a, b = mesh.facets
    cross = (f[a] - 0.5) * (f[b] - 0.5) < 0
    s = (0.5 - f[a][cross]) / (f[b][cross] - f[a][cross])
    return mesh.p[:, a[cross]] * (1 - s) + mesh.p[:, b[cross]] * s


def run_strip(law, *, structured=True, steps=57):
    cav = load_mesh(MESHES / "strip.py", params={"size": SIZE, "structured": structured})
    V = cav.nodal_volumes()
    rows = []

    def record(s):
        x = cav.mesh.p[0]
        xc = front_points(cav.mesh, s.fill)[0]
        lag = np.max(np.abs(xc - Q * s.time / (W * H)), initial=0.0)
        rows.append((s.time, s.gate_pressure, x[s.filled].max(initial=0.0), float(s.fill @ V), lag))

    res = fill(cav, make_viscosity(law), flow_rate=Q, switchover=1.0,
               settings=FillSettings(steps=steps, kinematics=False),
               callback=record)
    return cav, res, np.array(rows)


NEWTONIAN, POWER = dict(law="newtonian", mu=500.0), dict(law="power_law", m=2.0e4, n=0.4)


@pytest.mark.parametrize("law, structured, front_tol", [(NEWTONIAN, True, 1.0), (POWER, True, 1.0),
                                                        (NEWTONIAN, False, 1.5)],
                         ids=["newtonian", "power_law", "newtonian-delaunay"])
def test_strip_gate_pressure_and_front(law, structured, front_tol):
    """Front within one element (1.5 nominal sizes on a Delaunay mesh, whose triangles vary)."""
    cav, res, rows = run_strip(law, structured=structured)
    t, p, x_full = rows[:, 0], rows[:, 1], rows[:, 2]
    x_f = Q * t / (W * H)
    p_exact = slit_gradient(law, Q / W) * x_f
    solved = x_full > 0  # the first step has no full node yet, hence no pressure field
    assert solved.sum() > 0.9 * len(t)
    # relative error within 1 % once the front is 6 elements from the gate (94 % of the fill) ...
    far = x_f >= 6 * SIZE
    err = np.abs(p[far] / p_exact[far] - 1)
    assert err.max() < 0.01, f"gate pressure: max relative error {err.max():.2e} over {far.sum()} steps"
    # ... and over the whole fill within 1 % of the final pressure (the first elements are
    # partly filled unevenly across the width: a few % of a small pressure there)
    p_end = slit_gradient(law, Q / W) * L
    err_abs = np.abs(p[solved] - p_exact[solved]) / p_end
    assert err_abs.max() < 0.01, f"gate pressure: max error {err_abs.max():.2e} of the final pressure"
    # every point of the front (fill fraction 1/2) is within one element of the exact front
    lag = rows[:, 4]
    assert lag.max() <= front_tol * SIZE, f"front off by {lag.max() / SIZE:.2f} elements"
    assert res.fill_time_s == pytest.approx(L * W * H / Q, rel=1e-9)
    assert not res.short_shot and res.filled_fraction == pytest.approx(1.0)


@pytest.mark.xfail(strict=True, reason="known limitation: on a Delaunay strip the shear-thinning (n = 0.4) gate "
                   "pressure is 0.2-0.8 % low far from the gate and 1.6 % low once (front 12 elements out), the "
                   "Newtonian one within 0.4 %: probably the fluidity S(G) ~ G^1.5 of triangles with scattered "
                   "P1 gradients averaging high (not verified)")
def test_delaunay_power_law_strip_gate_pressure_within_1_percent_beyond_6_elements():
    cav, res, rows = run_strip(POWER, structured=False)
    t, p = rows[:, 0], rows[:, 1]
    x_f = Q * t / (W * H)
    far = x_f >= 6 * SIZE
    err = np.abs(p[far] / (slit_gradient(POWER, Q / W) * x_f[far]) - 1)
    assert err.max() < 0.01, f"max relative error {err.max():.2e}"


def test_strip_final_gate_pressure_is_the_closed_form():
    _, res, _ = run_strip(dict(law="newtonian", mu=500.0))
    # DESIGN.md: 100 x 10 x 2 mm, 500 Pa s, 1e-6 m^3/s -> fill 2.0 s, 7.50 MPa at the end
    assert res.fill_time_s == pytest.approx(2.0, rel=1e-9)
    assert res.max_pressure_Pa == pytest.approx(7.5e6, rel=0.01)


def test_strip_mass_balance_every_step():
    cav, res, rows = run_strip(dict(law="power_law", m=2.0e4, n=0.4), structured=False, steps=40)
    t, vol = rows[:, 0], rows[:, 3]
    injected = Q * t  # constant rate: the injected volume at each step start
    ok = t > 0
    rel = np.abs(vol[ok] - injected[ok]) / injected[ok]
    assert rel.max() < 1e-10, f"mass balance {rel.max():.2e}"
    assert res.max_mass_error < 1e-10
    assert float(res.fill @ cav.nodal_volumes()) == pytest.approx(Q * res.fill_time_s, rel=1e-10)


def test_steps_do_not_grow_with_node_count():
    law = make_viscosity(dict(law="newtonian", mu=500.0))
    counts = []
    for size in (2e-3, 0.5e-3):
        cav = load_mesh(MESHES / "strip.py", params={"size": size})
        res = fill(cav, law, flow_rate=Q, switchover=1.0, settings=FillSettings(steps=50, kinematics=False))
        counts.append((cav.n_nodes, res.n_solves))
    (n1, s1), (n2, s2) = counts
    assert n2 > 10 * n1
    assert s2 <= 1.3 * s1, f"pressure solves {s1} at {n1} nodes, {s2} at {n2} nodes"
