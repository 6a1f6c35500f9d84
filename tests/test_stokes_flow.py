"""Taylor-Hood Stokes against closed-form slot and duct flows (DESIGN.md section 6)."""

import numpy as np
import pytest
from skfem import MeshTet, MeshTri

from moldfiber.solvers.stokes import StokesSystem, picard
from moldfiber.solvers.stokes.analytic import (
    duct_pressure_drop,
    slot_flow_per_width,
    slot_pressure_gradient,
    slot_velocity,
)

B, LX = 1.0e-3, 0.01  # half gap, length, m


def _slot(nx=40, nz=8):
    m = MeshTri.init_tensor(np.linspace(0, LX, nx + 1), np.linspace(-B, B, nz + 1))
    S = StokesSystem(m)
    comp = np.arange(S.Nu) % 2
    inlet = S.ub.get_dofs(lambda X: X[0] < 1e-12).all()
    walls = S.ub.get_dofs(lambda X: np.abs(np.abs(X[1]) - B) < 1e-12).all()
    outlet = S.ub.get_dofs(lambda X: X[0] > LX - 1e-12).all()
    # parallel outflow: tangential velocity 0, normal traction 0 (exact for developed flow)
    D = np.unique(np.concatenate([inlet, walls, outlet[comp[outlet] == 1]]))
    inlet_x = inlet[comp[inlet] == 0]
    return m, S, comp, D, inlet_x


@pytest.mark.parametrize("n", [1.0, 0.6, 0.4])
def test_slot_power_law_matches_closed_form(n):
    m, S, comp, D, inlet_x = _slot()
    mc = 500.0 if n == 1.0 else 2.0e4  # Pa s^n
    q = 1.0e-4  # m^2/s per unit width
    G = slot_pressure_gradient(q, b=B, m=mc, n=n)
    assert slot_flow_per_width(G=G, b=B, m=mc, n=n) == pytest.approx(q, rel=1e-12)
    vals = np.zeros(S.Nu)
    x = S.ub.doflocs
    vals[inlet_x] = slot_velocity(x[1, inlet_x], G=G, b=B, m=mc, n=n)
    sol = picard(S, lambda g: mc * np.maximum(g, 1e-3) ** (n - 1.0), dirichlet=D, values=vals, tol=1e-7,
                 max_iter=200)
    p_in = sol.p[m.p[0] < 1e-12].mean()
    err_p = abs(p_in / (G * LX) - 1.0)
    mid = (np.abs(x[0] - LX / 2) < 1e-9) & (comp == 0)
    u_ref = slot_velocity(x[1, mid], G=G, b=B, m=mc, n=n)
    err_u = np.max(np.abs(sol.u[mid] - u_ref)) / u_ref.max()
    tol = 1e-8 if n == 1.0 else 2e-3  # P2-P1 holds the Newtonian parabola exactly
    assert err_p < tol and err_u < tol, f"n = {n}: pressure drop error {err_p:.2e}, profile error {err_u:.2e}"
    # the transverse velocity vanishes in developed flow
    assert np.max(np.abs(sol.u[comp == 1])) < 1e-3 * u_ref.max()


def _duct(side_walls, method):
    L, W, H, mu = 0.1, 0.01, 0.002, 500.0  # DESIGN.md section 6: 100 x 10 x 2 mm, 500 Pa s
    m = MeshTet.init_tensor(np.linspace(0, L, 6), np.linspace(0, W, 11), np.linspace(0, H, 5))
    S = StokesSystem(m)
    comp = np.arange(S.Nu) % 3
    ends = S.ub.get_dofs(lambda X: (X[0] < 1e-12) | (X[0] > L - 1e-12)).all()
    zw = S.ub.get_dofs(lambda X: (X[2] < 1e-12) | (X[2] > H - 1e-12)).all()
    yw = S.ub.get_dofs(lambda X: (X[1] < 1e-12) | (X[1] > W - 1e-12)).all()
    D = np.unique(np.concatenate([ends[comp[ends] != 0], zw, yw if side_walls else yw[comp[yw] == 1]]))
    p_in = 1.0e6
    load = S.traction_load(m.facets_satisfying(lambda X: X[0] < 1e-12), p_in)
    eta = np.full((m.t.shape[1], S.ub.X.shape[1]), mu)
    sol = S.solve(eta, dirichlet=D, values=np.zeros(S.Nu), load=load, method=method, rtol=1e-6)
    Q = float((np.asarray(S.ub.interpolate(sol.u))[0] * S.ub.dx).sum()) / L
    dp = p_in * 1.0e-6 / Q  # linear: the drop at 1e-6 m^3/s
    return dp, duct_pressure_drop(1.0e-6, length=L, W=W, H=H, mu=mu, side_walls=side_walls), sol


@pytest.mark.parametrize("method", ["gmres", "minres", "direct"])
def test_duct_pressure_drop_with_and_without_side_walls(method):
    dp_walls, ref_walls, sol = _duct(True, method)
    assert ref_walls == pytest.approx(8.58e6, rel=1e-3)
    assert abs(dp_walls / ref_walls - 1) < 5e-3, f"{method}: {dp_walls:.4g} Pa vs {ref_walls:.4g} Pa"
    dp_slip, ref_slip, _ = _duct(False, method)
    assert ref_slip == pytest.approx(7.50e6, rel=1e-12)
    assert abs(dp_slip / ref_slip - 1) < 1e-4, f"{method}: {dp_slip:.4g} Pa vs {ref_slip:.4g} Pa"
    if method != "direct":  # the block preconditioners keep the Krylov solvers short
        assert sol.iterations < (100 if method == "gmres" else 400), f"{method}: {sol.iterations} iterations"


def test_bad_input_is_named():
    m, S, comp, D, _ = _slot(4, 2)
    with pytest.raises(ValueError, match="valid solvers"):
        S.solve(np.ones((m.t.shape[1], S.ub.X.shape[1])), dirichlet=D, values=np.zeros(S.Nu), method="lu")
    from skfem import MeshQuad
    with pytest.raises(ValueError, match="MeshTri"):
        StokesSystem(MeshQuad())
