"""End-gated strip against the closed forms of DESIGN.md section 6 (slit flow)."""

from pathlib import Path

import numpy as np
import pytest

from moldfiber.solvers.hele_shaw import FillSettings, fill
from moldfiber.io.mesh import load_mesh
from moldfiber.physics.rheology import make_viscosity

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


def run_strip(law, *, structured=True, steps=57, arrangement="Right"):
    params = {"size": SIZE, "structured": structured}
    if structured:
        params["arrangement"] = arrangement
    cav = load_mesh(MESHES / "strip.py", params=params)
    V = cav.nodal_volumes()
    rows = []

    def record(s):
        x = cav.mesh.p
        xc = front_points(cav.mesh, s.fill)[0]
        lag = np.max(np.abs(xc - Q * s.time / (W * H)), initial=0.0)
        rows.append((s.time, s.gate_pressure, x[0][s.filled].max(initial=0.0), float(s.fill @ V), lag))

    res = fill(cav, make_viscosity(law), flow_rate=Q, switchover=1.0,
               settings=FillSettings(steps=steps, kinematics=False),
               callback=record)
    return cav, res, np.array(rows)


NEWTONIAN, POWER = dict(law="newtonian", mu=500.0), dict(law="power_law", m=2.0e4, n=0.4)


def gate_errors(law, rows):
    """Relative gate-pressure error per step, the closed-form front x_f (m) and the front lag (m)."""
    t, p = rows[:, 0], rows[:, 1]
    x_f = Q * t / (W * H)
    return p / (slit_gradient(law, Q / W) * x_f) - 1, x_f, rows[:, 4]


@pytest.mark.parametrize("law", [NEWTONIAN, POWER], ids=["newtonian", "power_law"])
def test_strip_gate_pressure_and_front_over_the_whole_fill(law):
    """Structured strip (every inner control volume h^2): every step within 1 %, the front within one element.

    The gate's control volumes are the first shot (x_f = h/2), so the first step already has a
    pressure field; 57 steps (1.75 elements a step) keep the steps off the element columns.
    """
    cav, res, rows = run_strip(law)
    err, x_f, lag = gate_errors(law, rows)
    assert x_f[0] == pytest.approx(SIZE / 2, rel=1e-9)
    worst = np.argmax(np.abs(err))
    assert np.abs(err).max() < 0.01, (f"gate pressure: max relative error {err[worst]:+.2e} at x_f = "
                                      f"{x_f[worst] / SIZE:.2f} elements, over {len(err)} steps")
    # columns fill alike and the front factor is exact in 1D: round-off (measured 3e-13 Newtonian, 8e-12
    # power law; 0.58 % at 1.5 elements when a column was left 1e-10 short of full and kept p = 0)
    assert np.abs(err).max() < 1e-6, f"not exact: {err[worst]:+.2e} at {x_f[worst] / SIZE:.2f} elements"
    assert lag.max() <= SIZE, f"front off by {lag.max() / SIZE:.2f} elements"
    assert res.fill_time_s == pytest.approx(L * W * H / Q, rel=1e-9)
    assert not res.short_shot and res.filled_fraction == pytest.approx(1.0)


@pytest.mark.parametrize("law", [NEWTONIAN, POWER], ids=["newtonian", "power_law"])
def test_delaunay_strip_gate_pressure_and_front(law):
    """Delaunay strip at the default 100 steps: within 1 % once the front is 6 elements out.

    Control volumes of many shapes make the front ragged within an element: the first 6
    elements are within 3 % (measured 2.6 % Newtonian, 2.9 % power law, at 0.4-1.3
    elements), i.e. within 1 % of the final pressure. The error beyond 6 elements comes from
    the explicit front step: 2.4 / 1.7 / 0.33 / 0.19 % (Newtonian) at 40 / 50 / 100 / 150 steps.
    """
    cav, res, rows = run_strip(law, structured=False, steps=FillSettings().steps)
    err, x_f, lag = gate_errors(law, rows)
    far = x_f >= 6 * SIZE
    assert np.abs(err[far]).max() < 0.01, f"gate pressure beyond 6 elements: max error {np.abs(err[far]).max():.2e}"
    assert np.abs(err).max() < 0.03, f"gate pressure: max relative error {np.abs(err).max():.2e}"
    assert lag.max() <= 1.5 * SIZE, f"front off by {lag.max() / SIZE:.2f} nominal elements"
    assert res.fill_time_s == pytest.approx(L * W * H / Q, rel=1e-9)


def test_alternating_diagonals_strip_within_1_percent_of_the_final_pressure():
    """Alternating diagonals (control volumes of 2/3 and 4/3 h^2 side by side): the front is ragged.

    Measured at 57 steps: up to 3.6 % (Newtonian) and 2.9 % (power law) near the gate, 1.5 / 0.24 %
    beyond 6 elements; always within 0.2 % of the final pressure (benchmarks/strip_accuracy.py).
    """
    for law in (NEWTONIAN, POWER):
        cav, res, rows = run_strip(law, arrangement="Alternate")
        err, x_f, lag = gate_errors(law, rows)
        scaled = np.abs(err) * x_f / L  # error relative to the final pressure
        assert scaled.max() < 0.01, f"{law['law']}: {scaled.max():.2e} of the final pressure"
        assert np.abs(err[x_f >= 6 * SIZE]).max() < 0.02
        assert lag.max() <= SIZE


def test_strip_final_gate_pressure_is_the_closed_form():
    _, res, _ = run_strip(dict(law="newtonian", mu=500.0))
    # DESIGN.md: 100 x 10 x 2 mm, 500 Pa s, 1e-6 m^3/s -> fill 2.0 s, 7.50 MPa at the end. The history
    # holds each step's start (the last at 98 % of the fill); Newtonian at a set rate it is linear in
    # time, and its fit reaches 7.50 MPa at the end of fill
    assert res.fill_time_s == pytest.approx(2.0, rel=1e-9)
    slope, offset = np.polyfit(res.time_s, res.gate_pressure_Pa, 1)
    assert slope * res.fill_time_s + offset == pytest.approx(7.5e6, rel=1e-3)
    assert res.max_pressure_Pa == pytest.approx(7.5e6 * res.time_s[-1] / res.fill_time_s, rel=1e-3)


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
