"""Tetrahedral SUPG orientation transport against the ODE along the streamlines of a plug flow."""

import numpy as np
import pytest
from skfem import MeshTet

from moldfiber.solvers.ode import integrate
from moldfiber.solvers.transport.tet import TetTransport
from moldfiber.io.materials import orientation_sets


@pytest.mark.parametrize("model, params", [("folgar_tucker", {"CI": 0.01}), ("flow_dependent",
                                                                           orientation_sets("pbt_gf30"))])
def test_plug_flow_steady_state_matches_streamline_ode(model, params):
    Lx, U, G = 0.01, 0.01, 3.0  # m, m/s, 1/s
    m = MeshTet.init_tensor(np.linspace(0, Lx, 41), np.linspace(0, 0.002, 3), np.linspace(0, 0.002, 3))
    n = m.p.shape[1]
    u = np.zeros((n, 3))
    u[:, 0] = U
    L = np.zeros((n, 3, 3))
    L[:, 0, 2] = G  # simple shear, prescribed (the transport does not check kinematics)
    tr = TetTransport(m.p, m.t, model=model, params=params)
    gate = np.flatnonzero(m.p[0] < 1e-12)
    filled = np.ones(n, dtype=bool)
    for _ in range(60):  # 3 transit times: steady
        tr.step(0.05, u, L, filled, gate=gate)
    x = m.p[0]
    ref = integrate(np.broadcast_to(np.eye(3) / 3, (n, 3, 3)), L, 0.0, model=model, **params)
    for k, xk in enumerate(np.unique(x)):
        sel = x == xk
        ref[sel] = integrate(np.eye(3) / 3, L[0], xk / U, model=model, **params)
    err = np.max(np.abs(tr.A - ref))
    assert err < 0.02, f"{model}: max |A - A_ode| = {err:.3f}"
    assert np.allclose(np.trace(tr.A, axis1=1, axis2=2), 1.0)
    assert np.all(np.linalg.eigvalsh(tr.A) > -1e-10)
