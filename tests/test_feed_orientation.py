"""Orientation along the feed system, the thermal fill through a feed, and the fountain-flow deposit.

References: the closed-form Newtonian tube (speed, shear rate, flow shares) with the model's own
rate integrated independently (scipy's DOP853 on the numpy twin of the kinetics); the reflection
symmetry of a balanced runner tree; the isothermal fill for a thermal fill with the mold at the
melt temperature; the closed-form flow shares of the Newtonian slit for the fountain deposit.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from test_feed import L_RUN, Q, R, _cavity, _plate, runner_and_plate, two_branch_tree

from moldfiber.physics.kinetics import rate
from moldfiber.physics.rheology import make_viscosity
from moldfiber.solvers.hele_shaw import FillSettings, fill
from moldfiber.solvers.hele_shaw.fluidity import stress_integrals
from moldfiber.solvers.hele_shaw.gapwise import layer_positions
from moldfiber.solvers.hele_shaw.thermal_fill import ThermalProcess
from moldfiber.solvers.transport.feed import FeedOrientation
from moldfiber.solvers.transport.orientation import fountain_layers

MODEL = dict(model="folgar_tucker", closure="ibof", params={"CI": 0.01, "xi": 0.95})
NEWTONIAN = make_viscosity({"law": "newtonian", "mu": 300.0})


def _exact(A0, pieces):
    """A after the simple shears ``pieces`` = [(Lhat (3, 3), strain), ...] (DOP853 on the numpy twin)."""
    A = A0.copy()
    for Lh, s in pieces:
        if s <= 0:
            continue
        sol = solve_ivp(lambda t, y, Lh=Lh: rate(_unit(y), Lh, model=MODEL["model"], closure=MODEL["closure"],
                                                 backend="numpy", **MODEL["params"]).ravel(),
                        (0.0, s), A.ravel(), method="DOP853", rtol=1e-10, atol=1e-12)
        A = sol.y[:, -1].reshape(3, 3)
    return A


def _unit(y):
    """The integrator's state as a symmetric tensor of unit trace (its drift is ~1e-8)."""
    A = y.reshape(3, 3)
    A = 0.5 * (A + A.T)
    return A / np.trace(A)


def _newtonian_radius(zeta):
    """``r / R`` of the layer at ``zeta`` with equal flow shares: slit ``(3z - z^3)/2`` = tube ``2r^2 - r^4``."""
    phi = 0.5 * (3 * np.abs(zeta) - np.abs(zeta) ** 3)
    return np.sqrt(1.0 - np.sqrt(1.0 - phi))


def _linear_pressure(cav, G):
    """Pressure falling by ``G`` Pa/m along the feed's chain from the gate (0 on the plate except the entry)."""
    xyz = cav.xyz
    p = np.zeros(cav.n_nodes)
    nodes = np.unique(cav.lines)
    # the chain's distance to its end node by walking the line elements from the gate
    dist = {int(cav.gate_nodes[0]): 0.0}
    a, b = cav.lines
    for _ in range(a.size):
        for i, j in zip(a, b):
            for u, v in ((i, j), (j, i)):
                if u in dist and v not in dist:
                    dist[int(v)] = dist[u] + float(np.linalg.norm(xyz[v] - xyz[u]))
    total = max(dist.values())
    for k in nodes:
        p[k] = 1.0 + G * (total - dist[int(k)])
    return p


def test_straight_newtonian_tube_against_the_closed_form():
    """Each layer's exit orientation is the model's simple shear over the closed-form strain
    ``2 rho L / (R (1 - rho^2))`` at the radius of equal flow share."""
    cav, entry = runner_and_plate(n_line=20)
    K = 8
    zeta, _ = layer_positions(K)
    tab = stress_integrals(NEWTONIAN.shear_rate)
    feed = FeedOrientation(cav, zeta, tab, inlet=np.eye(3) / 3.0, rtol=1e-9, atol=1e-12, max_strain=50.0,
                           **MODEL)
    assert np.allclose(feed.radii(1e4), _newtonian_radius(zeta), atol=2e-4)   # the tabulated profile
    nodes, A = feed.compute(_linear_pressure(cav, 1e6))
    assert list(nodes) == [entry]
    ex, ez = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
    for k in range(K):
        rho = feed.radii(0.5 * R * 1e6)[k]
        strain = 20 * min(2 * rho * L_RUN / 20 / (R * (1 - rho**2)), feed.max_strain)   # capped per element
        ref = _exact(np.eye(3) / 3.0, [(-np.sign(zeta[k]) * np.outer(ex, ez), strain)])
        assert np.abs(A[0, k] - ref).max() < 2e-6, (k, A[0, k], ref)
    # a Newtonian tube's strain does not depend on the flow rate: the same exit at 100x the gradient
    feed2 = FeedOrientation(cav, zeta, tab, inlet=np.eye(3) / 3.0, rtol=1e-9, atol=1e-12, max_strain=50.0,
                           **MODEL)
    _, A2 = feed2.compute(_linear_pressure(cav, 1e8))
    assert np.abs(A2 - A).max() < 1e-7
    # symmetric about the midplane: A(-zeta) = R A(zeta) R, R = diag(1, 1, -1)
    Rm = np.diag([1.0, 1.0, -1.0])
    assert np.abs(A[0, ::-1] - Rm @ A[0] @ Rm).max() < 1e-9


def test_bend_rotates_the_shear_with_the_flow():
    """A runner along +y then along +x: the exit is the shear along y followed by the shear along x."""
    pp, tp = _plate(0.0, -0.005, 0.01, 4, 4)
    entry = int(np.argmin(np.hypot(pp[0], pp[1])))
    n1, n2, l1, l2 = 10, 10, 0.05, 0.05
    leg1 = np.vstack([np.full(n1, -l2), np.linspace(-l1, 0.0, n1 + 1)[:-1]])
    leg2 = np.vstack([np.linspace(-l2, 0.0, n2 + 1)[:-1], np.zeros(n2)])
    n0 = pp.shape[1]
    p = np.hstack([pp, leg1, leg2])
    chain = np.arange(n0, n0 + n1 + n2)
    lines = np.vstack([chain, np.append(chain[1:], entry)])
    cav = _cavity(p, tp, lines, "circular", (2 * R,), gate=n0)
    K = 6
    zeta, _ = layer_positions(K)
    feed = FeedOrientation(cav, zeta, stress_integrals(NEWTONIAN.shear_rate), inlet=np.eye(3) / 3.0,
                           rtol=1e-9, atol=1e-12, max_strain=50.0, **MODEL)
    _, A = feed.compute(_linear_pressure(cav, 1e6))
    ex, ey, ez = np.eye(3)
    for k in range(K):
        rho = feed.radii(0.5 * R * 1e6)[k]
        per_m = 2 * rho / (R * (1 - rho**2))
        s = -np.sign(zeta[k])
        ref = _exact(np.eye(3) / 3.0, [(s * np.outer(ey, ez), n1 * min(per_m * l1 / n1, feed.max_strain)),
                                       (s * np.outer(ex, ez), n2 * min(per_m * l2 / n2, feed.max_strain))])
        tol = 2e-6
        assert np.abs(A[0, k] - ref).max() < tol, (k, A[0, k], ref)


def test_balanced_tree_delivers_mirror_images():
    """Two equal branches mirrored about y = 0 deliver mirrored orientations (R A R, R = diag(1, -1, 1))."""
    cav, _ = two_branch_tree()
    zeta, _ = layer_positions(6)
    feed = FeedOrientation(cav, zeta, stress_integrals(NEWTONIAN.shear_rate), inlet=np.eye(3) / 3.0, **MODEL)
    got = []
    res = fill(cav, NEWTONIAN, flow_rate=Q, settings=FillSettings(layers=6), switchover=1.0,
               callback=lambda s: got.append(s.pressure.copy()))
    assert not res.short_shot
    p = got[-1]   # a full feed
    nodes, A = feed.compute(p)
    assert nodes.size == 2
    xy = cav.xyz[nodes]
    i, j = (0, 1) if xy[0, 1] > 0 else (1, 0)
    assert np.allclose(xy[i, :2], xy[j, :2] * [1, -1])
    Rm = np.diag([1.0, -1.0, 1.0])
    assert np.abs(A[i] - Rm @ A[j] @ Rm).max() < 1e-6   # the integrator's rtol (wall layers: large strains)
    assert np.abs(A[i] - np.eye(3) / 3).max() > 0.05   # and the feed did orient the melt


def _pbt():
    """The PBT-GF30 preset's thermal material, its viscosity at 533.15 K and the preset's tables."""
    from moldfiber.io.materials import load_material
    from moldfiber.solvers.hele_shaw.energy import ThermalMaterial

    pbt = load_material("pbt_gf30")
    mat = ThermalMaterial(**{k: pbt["thermal"][k] for k in ("density", "heat_capacity", "conductivity",
                                                              "no_flow_temperature")})
    return mat, make_viscosity(pbt["viscosity"], temperature=533.15), pbt


def test_thermal_fill_through_a_feed_at_the_melt_temperature():
    """With the mold at the melt temperature a thermal fill through a feed is the isothermal fill, the
    feed's nodes stay at the melt temperature and nothing is exchanged."""
    mat, visc, _ = _pbt()
    cav, _ = runner_and_plate(n_line=10)
    iso = fill(cav, visc, flow_rate=Q, settings=FillSettings(layers=12))
    hot = ThermalProcess(material=mat, melt_temperature=533.15, mold_temperature=533.15, viscous_heating=False)
    th = fill(cav, visc, flow_rate=Q, settings=FillSettings(layers=12), thermal=hot)
    assert th.fill_time_s == pytest.approx(iso.fill_time_s, rel=1e-6)
    assert th.max_pressure_Pa == pytest.approx(iso.max_pressure_Pa, rel=5e-3)
    assert np.abs(th.thermal.T - 533.15).max() < 1e-9
    assert abs(th.thermal.end_of_fill["residual_J"]) < 1e-6


def test_thermal_fill_through_a_feed_conserves_energy():
    """A cold mold: the cavity cools, the feed's nodes stay at the melt temperature, and the cavity's
    energy balance closes (the feed delivers its melt at the melt temperature)."""
    mat, visc, _ = _pbt()
    cav, _ = runner_and_plate(n_line=10)
    cold = ThermalProcess(material=mat, melt_temperature=533.15, mold_temperature=353.15)
    th = fill(cav, visc, flow_rate=Q, settings=FillSettings(layers=12), thermal=cold)
    assert not th.short_shot
    st = th.thermal
    assert np.all(st.T[st.feed_only] == 533.15)
    b = st.end_of_fill
    assert b["wall_J"] > 0 and b["inflow_J"] > 0
    assert abs(b["relative_residual"]) < 1e-8, b   # measured 2.8e-9


def test_fountain_deposit_matches_the_newtonian_flow_shares():
    """Outer layer at ``zeta_w`` takes the core's orientation at ``zeta_c`` with
    ``zeta_c - zeta_c^3 = zeta_w - zeta_w^3`` (equal excess and deficit flux of ``1.5 (1 - z^2)``);
    the deposit error falls with the layer count (linear interpolation between core layers)."""
    errs = []
    for K in (40, 160):
        zeta, width = layer_positions(K)
        speed = 1.5 * (1 - zeta**2)
        A = np.zeros((1, K, 3, 3))
        A[0, :, 0, 0] = np.abs(zeta)          # a11 marks each layer's position
        out = fountain_layers(A, speed[None], zeta, width)[0, :, 0, 0]
        outer = np.abs(zeta) > 1 / np.sqrt(3) + 0.02
        zw = np.abs(zeta[outer])
        c = zw - zw**3
        # the core root of z - z^3 = c in [0, 1/sqrt(3)]
        zc = np.array([min(r.real for r in np.roots([-1, 0, 1, -ci]) if abs(r.imag) < 1e-12 and
                           -1e-12 <= r.real <= 1 / np.sqrt(3) + 1e-12) for ci in c])
        errs.append(np.abs(out[outer] - zc).max())
        core = np.abs(zeta) < 1 / np.sqrt(3) - 0.02
        assert np.array_equal(out[core], np.abs(zeta[core]))   # the core keeps its own
    assert errs[1] < 0.02 and errs[1] < errs[0] / 2, errs


def test_packing_through_a_feed():
    """Packing after a thermal fill through a feed: the holding pressure acts at the cavity's entry node,
    melt flows in as the cavity cools, and the mass bookkeeping closes (the feed's nodes are no part of it)."""
    from moldfiber.physics.pvt import make_tait
    from moldfiber.solvers.hele_shaw.packing import PackingSettings

    mat, visc, pbt = _pbt()
    cav, entry = runner_and_plate(n_line=10)
    cold = ThermalProcess(material=mat, melt_temperature=533.15, mold_temperature=353.15)
    pk = PackingSettings(pvt=make_tait(pbt["pvt"]), pressure_profile=((0.0, 3e7), (2.0, 3e7)), steps=8)
    res = fill(cav, visc, flow_rate=Q, settings=FillSettings(layers=12), thermal=cold, packing=pk)
    h = res.packing
    assert h is not None and h["n_steps"] > 0
    assert h["mass_kg"][-1] > h["mass0_kg"]                         # the holding pressure packed melt in
    assert max(h["unbalanced_flow_m3s"]) < 1e-12                   # no melt made or lost at held nodes
    V_cav = np.bincount(cav.mesh.t.ravel(), weights=np.repeat((cav.element_areas() * cav.thickness / 3)[None], 3, 0)
                        .ravel(), minlength=cav.n_nodes).sum()
    rho_max = float(np.max(make_tait(pbt["pvt"]).density(np.array([353.15]), np.array([3e7]))))
    assert h["mass_kg"][-1] < 1.01 * rho_max * V_cav               # the cavity's mass, not the feed's
