"""The one DOPRI5 kernel: its tableau, and its users agree with each other."""

import numpy as np

from moldfiber.physics.kinetics import resolve
from moldfiber.solvers.calibrate.kernel import dopri_dense
from moldfiber.solvers.dopri import DP_A, DP_C, DP_E, dopri_factor
from moldfiber.solvers.ode import integrate


def test_tableau_is_consistent():
    np.testing.assert_allclose(DP_A.sum(axis=1), DP_C, atol=1e-15)   # row sums are the nodes
    assert abs(DP_A[6].sum() - 1.0) < 1e-15                          # 5th-order weights sum to 1
    assert abs(DP_E.sum()) < 1e-15                                   # two solutions of the same sum
    b4 = np.append(DP_A[6], 0.0) - DP_E                              # the 4th-order weights
    assert abs(b4.sum() - 1.0) < 1e-15


def test_step_factor_is_bounded():
    assert dopri_factor(0.0) == 5.0 and dopri_factor(1e-12) == 5.0
    assert dopri_factor(1.0) == 0.9 and dopri_factor(1e6) == 0.1
    assert 0.1 <= dopri_factor(2.0) < 1.0


def test_dense_kernel_at_the_end_time_is_the_field_kernel(rng):
    """The calibration kernel sampled at t_end and the field integrator run the same steps."""
    n = 50
    p = rng.normal(size=(n, 6, 3))
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    A0 = np.einsum("nki,nkj->nij", p, p) / 6.0
    A0 = 0.5 * (A0 + np.swapaxes(A0, 1, 2))
    L = rng.normal(size=(n, 3, 3))
    L -= np.trace(L, axis1=1, axis2=2)[:, None, None] / 3.0 * np.eye(3)
    params = dict(CI=0.012, omega=0.65, kappa=0.28)
    A, info = integrate(A0, L, 5.0, model="pard_rsc", rtol=1e-7, atol=1e-9, return_info=True, **params)
    assert info["projections"] == 0
    kin = resolve("pard_rsc", "ibof", **params)
    out = np.empty((n, 1, 3, 3))
    stats = np.zeros((n, 4), dtype=np.int64)
    dopri_dense(A0, L, np.repeat(kin.P[None], n, axis=0), kin.closure, kin.flowdep, np.array([5.0]), 1e-7, 1e-9,
                1e-10, 1_000_000, out, stats)
    assert stats[:, 0].sum() == info["steps_total"] and stats[:, 1].sum() == info["rejected_total"]
    np.testing.assert_allclose(out[:, 0], A, rtol=0, atol=1e-15)
