"""Non-isothermal fill and packing of the end-gated strip against conservation laws and analytic solutions.

* energy balance of a whole fill: heat to the walls + change of stored heat = viscous dissipation +
  enthalpy brought in at the gate (to round-off: the scheme is conservative, overflow included);
* with the mold at the melt temperature the thermal fluidity reproduces the isothermal fill;
* frozen-layer growth during the fill against the stagnant conduction estimate of the no-flow isotherm
  (an upper bound: the flow keeps bringing hot melt), and in the expected order along the strip;
* packing: the pressure of a compressible Newtonian melt in the strip held at the gate against the
  series solution of the diffusion equation ``C dp/dt = d/dx (S dp/dx)``, and the packed mass against
  the mass that came in through the gate; cooling PBT-GF30 takes melt in until its gate freezes.
"""

import numpy as np
import pytest
from scipy.special import erfinv

from moldfiber.solvers.hele_shaw import FillSettings, fill
from moldfiber.solvers.hele_shaw.energy import ThermalMaterial
from moldfiber.solvers.hele_shaw.packing import PackingSettings
from moldfiber.solvers.hele_shaw.thermal_fill import ThermalProcess
from moldfiber.io.materials import load_material
from moldfiber.io.mesh import load_mesh
from moldfiber.physics.pvt import Tait, make_tait
from moldfiber.physics.rheology import make_viscosity

L, W, H = 0.1, 0.01, 2.0e-3
PBT = load_material("pbt_gf30")
MAT = ThermalMaterial(**{k: PBT["thermal"][k] for k in ("density", "heat_capacity", "conductivity",
                                                          "no_flow_temperature")})


@pytest.fixture(scope="module")
def strip():
    return load_mesh("meshes/strip.py", params=dict(size=1e-3, L=L, W=W))


@pytest.fixture(scope="module")
def pbt():
    return make_viscosity(PBT["viscosity"], temperature=533.15)


@pytest.fixture(scope="module")
def thermal_fill(strip, pbt):
    proc = ThermalProcess(material=MAT, melt_temperature=533.15, mold_temperature=353.15)
    return fill(strip, pbt, flow_rate=2e-6, settings=FillSettings(layers=20), thermal=proc)


def test_energy_balance_of_a_whole_fill(thermal_fill):
    b = thermal_fill.thermal.end_of_fill
    print(b)
    assert b["wall_J"] > 0.1 * b["inflow_J"] and b["dissipation_J"] > 0 and b["stored_change_J"] > 0
    # conservative scheme: the residual is round-off (measured 3e-15 relative)
    assert abs(b["relative_residual"]) < 1e-9, b


def test_mold_at_melt_temperature_reproduces_the_isothermal_fill(strip, pbt):
    iso = fill(strip, pbt, flow_rate=2e-6, settings=FillSettings(layers=20))
    hot = ThermalProcess(material=MAT, melt_temperature=533.15, mold_temperature=533.15, viscous_heating=False)
    th = fill(strip, pbt, flow_rate=2e-6, settings=FillSettings(layers=20), thermal=hot)
    assert th.fill_time_s == pytest.approx(iso.fill_time_s, rel=1e-3)
    # the thermal fluidity integrates the gap on the 20 layers (2-point Gauss), the isothermal one
    # from tabulated stress integrals: they agree to ~1e-3
    assert th.max_pressure_Pa == pytest.approx(iso.max_pressure_Pa, rel=5e-3)
    assert np.abs(th.thermal.T - 533.15).max() < 1e-9
    b = th.thermal.end_of_fill
    assert abs(b["residual_J"]) < 1e-6 and abs(b["inflow_J"]) < 1e-6   # J: nothing to exchange


def _isotherm_depth(T, zeta, T_nf):
    """Depth of the no-flow isotherm from the bottom wall, m-free (zeta units), interpolated between
    the layer centres of the lower half (0 if the first layer is molten... wall at T_mold)."""
    K = zeta.size
    Tl = np.r_[-np.inf, T[: K // 2]]
    d = np.r_[0.0, 1 + zeta[: K // 2]]
    Tl[0] = T_nf - 1.0 if T[0] >= T_nf else Tl[1]   # the wall is at the mold temperature, below T_nf
    return float(np.interp(T_nf, Tl, d)) if T[0] < T_nf else 0.0


def test_frozen_layer_grows_with_contact_time_and_stays_below_the_stagnant_estimate(strip, pbt):
    """The stagnant estimate ``s = 2 sqrt(alpha t) erfinv((T_nf - T_w)/(T_a - T_w))`` (contact time t
    since the melt arrived at T_a) bounds the flow-fed skin from above; at the station filled last the
    skin is thinner than mid-strip."""
    from moldfiber.solvers.hele_shaw.gapwise import layer_positions

    proc = ThermalProcess(material=MAT, melt_temperature=533.15, mold_temperature=353.15)
    x = strip.mesh.p[0]
    probe = np.flatnonzero(np.abs(x - 0.05) < 1e-9)
    zeta, _ = layer_positions(20)
    history = []
    stations = {xq: np.flatnonzero(np.abs(x - xq) < 1e-9) for xq in (0.01, 0.03, 0.05, 0.07, 0.09)}
    arrival = {}   # station -> (time, mean temperature) when the melt reaches it (fountain flow: uniform)

    def on_step(s):
        if s.filled[probe].all():
            history.append((s.time, _isotherm_depth(s.temperature[probe].mean(axis=0), zeta,
                                                    MAT.no_flow_temperature)))
        for xq, nodes in stations.items():
            if xq not in arrival and (s.fill[nodes] > 0).all():
                arrival[xq] = (s.time, float(s.temperature[nodes].mean()))

    res = fill(strip, pbt, flow_rate=2e-6, settings=FillSettings(layers=20), thermal=proc, callback=on_step)
    st = res.thermal
    T_nf, Tw, T0 = MAT.no_flow_temperature, 353.15, 533.15
    depth = {}
    print({k: round(v[1], 1) for k, v in arrival.items()})
    for xq, nodes in stations.items():
        t_arr, T_arr = arrival[xq]   # the melt arrives cooled by its way from the gate
        assert T_arr <= T0 + 1e-9
        contact = res.fill_time_s - t_arr
        s_est = 2 * np.sqrt(MAT.diffusivity * contact) * erfinv((T_nf - Tw) / (T_arr - Tw)) / (H / 2)
        depth[xq] = _isotherm_depth(st.T[nodes].mean(axis=0), zeta, T_nf)
        print(f"x = {xq}: skin {depth[xq]:.3f} b, stagnant estimate {s_est:.3f} b")
        assert 0 < depth[xq] <= s_est, (xq, depth[xq], s_est)
        for i in nodes:   # the frozen mask agrees with the isotherm, node by node (the nodes of a
            # station differ: alternating diagonals, control volumes of two sizes)
            frozen = st.frozen()[i][: 10]
            assert np.all((1 + zeta[:10])[frozen] <= _isotherm_depth(st.T[i], zeta, T_nf) + 1e-12), (xq, i)
    assert depth[0.09] < depth[0.05]
    t, d = np.array(history).T
    # the skin at x = 5 cm grows while the melt flows past (late in the fill the narrowed channel's
    # shear heating at the frozen front holds it back a little: measured 0.348 b -> 0.328 b)
    half = d.size // 2
    assert np.all(np.diff(d[:half]) >= -1e-3), d
    assert d.max() > 3 * d[0] and d[-1] > 0.85 * d.max(), d


def _strip_tait(b3m):
    return Tait(b5=300.0, b6=0.0, b1m=7.5e-4, b2m=0.0, b3m=b3m, b4m=0.0, b1s=7.0e-4, b2s=0.0, b3s=b3m, b4s=0.0,
                b7=0.0, b8=0.0, b9=0.0)


def test_packing_pressure_diffuses_like_the_series_solution():
    """Newtonian, isothermal (mold at the melt temperature), constant compressibility kappa: with
    ``u = p - p_h``, ``u_t = D u_xx``, ``D = H^2 / (12 mu kappa)``, ``u(0) = 0``, ``u_x(L) = 0``, from the
    pressure of the last fill step."""
    mu, Q = 5.0e4, 1.0e-7
    visc = make_viscosity({"law": "newtonian", "mu": mu})
    mat = ThermalMaterial(density=1340.0, heat_capacity=1700.0, conductivity=0.27, no_flow_temperature=300.0)
    proc = ThermalProcess(material=mat, melt_temperature=533.15, mold_temperature=533.15, viscous_heating=False)
    tait = _strip_tait(1e10)
    strip = load_mesh("meshes/strip.py", params=dict(size=2e-3, L=L, W=W))   # 2 mm: seconds per run
    p_h = 1.5 * 12 * mu * Q * L / (W * H**3)   # 1.5 x the end-of-fill gate pressure
    kap = float(tait.compressibility(533.15, p_h))
    D = H**2 / (12 * mu * kap)
    x = strip.mesh.p[0]
    ends = {"end": x > L - 1e-9, "mid": np.abs(x - L / 2) < 1e-9}

    def series(xq, t, p0):
        """From the pressure ``p0`` (n,) the packing started with (the last fill step's)."""
        xs = np.unique(np.round(x, 9))
        u0 = np.array([p0[np.abs(x - xi) < 1e-9].mean() for xi in xs]) - p_h
        u = 0.0
        for n in range(100):
            lam = (2 * n + 1) * np.pi / (2 * L)
            c = 2 / L * np.trapezoid(u0 * np.sin(lam * xs), xs)
            u += c * np.sin(lam * xq) * np.exp(-lam**2 * D * t)
        return p_h + u

    errs = []
    for steps in (100, 200):
        rec, last_fill = [], []
        pk = PackingSettings(pressure_profile=((0.0, p_h), (0.01, p_h)), pvt=tait, steps=steps)
        res = fill(strip, visc, flow_rate=Q, switchover=1.0, settings=FillSettings(layers=10, steps=20),
                   thermal=proc, packing=pk,
                   callback=lambda s: rec.append((s.time + s.dt, s.pressure.copy())) if s.phase == "pack"
                   else last_fill.append(s.pressure.copy()))
        rec = [(t - res.fill_time_s, p) for t, p in rec]   # backward Euler: the pressure at the step end
        err = 0.0
        for tq in (0.002, 0.005, 0.01):
            t, p = min(rec, key=lambda r: abs(r[0] - tq))
            assert abs(t - tq) < 1e-9
            for name, sel in ends.items():
                xq = L if name == "end" else L / 2
                err = max(err, abs(p[sel].mean() / series(xq, t, last_fill[-1]) - 1))
        errs.append(err)
        # packed mass = mass through the gate (the linearised pvT: to 0.1 %)
        h = res.packing
        dm = h["full_cavity_mass_kg"][-1] - h["mass0_kg"]   # isothermal: what the compressed cavity holds
        m_in = np.sum(np.array(h["gate_flow_m3s"]) * np.diff(np.r_[res.fill_time_s, h["time_s"]])) \
            * float(tait.density(533.15, p_h))
        assert dm == pytest.approx(m_in, rel=2e-3)
        assert h["mass_kg"][-1] - h["mass0_kg"] == pytest.approx(m_in, rel=1e-12)
    print("packing pressure errors (100, 200 steps):", errs)
    # measured 1.0 % / 0.8 % (the same on 1 mm and 2 mm meshes): the error falls with the time step; the
    # series takes kappa constant, while the Tait kappa varies by 1.1 % over the pressures reached
    assert errs[1] < 0.01 and errs[1] < errs[0], errs


def test_cooling_melt_is_packed_in_until_the_gate_freezes(strip, pbt):
    proc = ThermalProcess(material=MAT, melt_temperature=533.15, mold_temperature=353.15)
    pk = PackingSettings(pressure_profile=((0.0, 4e7), (1.0, 4e7), (30.0, 2e7)), pvt=make_tait(PBT["pvt"]), steps=60)
    phases = []
    res = fill(strip, pbt, flow_rate=4e-6, settings=FillSettings(layers=20, steps=50), thermal=proc, packing=pk,
               callback=lambda s: phases.append((s.phase, bool(s.frozen is not None and s.frozen.any()))))
    h = res.packing
    assert h["gate_frozen_at_s"] is not None and h["gate_frozen_at_s"] < res.fill_time_s + 30, h["end_reason"]
    q = np.array(h["gate_flow_m3s"])
    # melt comes in while the gate is open (a little flows back as the holding pressure falls), and the
    # freezing gate stops it
    assert np.all(q[:3] > 0) and abs(q[-1]) < 0.05 * q[0], q
    # the cooling melt's contraction is fed, not all of it (the frozen parts shrink)
    assert h["mass_kg"][-1] > 1.02 * h["mass0_kg"] and h["full_cavity_mass_kg"][-1] > h["mass_kg"][-1]
    assert 0 < h["volumetric_shrinkage"] < 0.1
    assert [p for p, _ in phases].count("pack") == h["n_steps"] and phases[-1] == ("pack", True)
    assert np.all(np.isfinite(res.thermal.T)) and res.thermal.T.min() >= 353.15 - 1e-9


def test_tait_derivatives_and_densities():
    t = make_tait(PBT["pvt"])
    # typical data of the material file: melt 1340 kg/m^3 at 260 C, solid 1530 kg/m^3 at 23 C
    assert t.density(533.15, 0.0) == pytest.approx(1340.0, rel=5e-3)
    assert t.density(296.15, 0.0) == pytest.approx(1530.0, rel=5e-3)
    for T, p in ((533.15, 0.0), (533.15, 5e7), (400.0, 2e7)):
        v = t.specific_volume
        kap = -(v(T, p + 1e3) - v(T, p - 1e3)) / 2e3 / v(T, p)
        alp = (v(T + 1e-3, p) - v(T - 1e-3, p)) / 2e-3 / v(T, p)
        assert t.compressibility(T, p) == pytest.approx(kap, rel=1e-5)
        assert t.expansivity(T, p) == pytest.approx(alp, rel=1e-4)
    with pytest.raises(ValueError, match="missing"):
        make_tait({"b5": 480.0}, "file.toml")


def test_frozen_nodes_make_no_melt_when_the_holding_pressure_drops(strip, pbt):
    """A node frozen through the gap stores no melt, so none flows out of it: when the holding pressure
    drops while the strip freezes, the melt leaving through the gate is at most what the decompression of
    the whole cavity releases, ``kappa V dp`` (the cooling melt's contraction only draws more in)."""
    proc = ThermalProcess(material=MAT, melt_temperature=533.15, mold_temperature=353.15)
    tait = make_tait(PBT["pvt"])
    p_hi, p_lo = 4e7, 5e6
    pk = PackingSettings(pressure_profile=((0.0, p_hi), (1.5, p_hi), (2.0, p_lo), (4.0, p_lo)), pvt=tait,
                         steps=40, gate_freeze_fraction=1.0)
    res = fill(strip, pbt, flow_rate=4e-6, settings=FillSettings(layers=20, steps=50), thermal=proc, packing=pk)
    h = res.packing
    q = np.array(h["gate_flow_m3s"])
    t = np.array(h["time_s"]) - res.fill_time_s
    dt = np.diff(np.r_[0.0, t])
    assert np.max(h["unbalanced_flow_m3s"]) <= 1e-9 * np.max(np.abs(q)), h["unbalanced_flow_m3s"]
    volume = float(strip.nodal_volumes().sum())
    kappa = float(tait.compressibility(533.15, p_lo))   # the largest of the melt's compressibilities here
    out = float(np.sum(np.where(q < 0, -q * dt, 0.0)))
    assert out <= kappa * volume * (p_hi - p_lo), (out, kappa * volume * (p_hi - p_lo))
