"""Stokes fast paths against their references: the stored-gradient interpolation against scikit-fem's,
the numba scatter against its numpy twin, the lumped weighted mass against the assembled one."""

import numpy as np
import pytest
from skfem import BilinearForm, MeshTet, MeshTri, asm

from moldfiber.solvers.stokes.flow import StokesSystem, scatter_scaled, scatter_scaled_numpy


@pytest.fixture(params=["tri", "tet"])
def system(request):
    if request.param == "tri":
        m = MeshTri.init_tensor(np.linspace(0, 1e-2, 6), np.linspace(0, 2e-3, 4))
    else:
        m = MeshTet.init_tensor(np.linspace(0, 1e-2, 4), np.linspace(0, 3e-3, 3), np.linspace(0, 2e-3, 3))
    return StokesSystem(m)


def test_velocity_gradient_and_integral_match_skfem(system, rng):
    S = system
    u = rng.standard_normal(S.Nu)
    f = S.ub.interpolate(u)
    ref = np.asarray(f.grad)
    got = S.velocity_gradient(u)
    assert np.max(np.abs(got - ref)) < 1e-10 * np.max(np.abs(ref))
    ref_int = np.einsum("deq,eq->ed", np.asarray(f), np.asarray(S.ub.dx))
    assert np.allclose(S.velocity_integral(u), ref_int, rtol=1e-12, atol=1e-14 * np.abs(ref_int).max())


def test_lumped_weighted_mass_matches_assembly(system, rng):
    S = system
    eta = rng.uniform(10.0, 1000.0, size=S.ub.dx.shape)
    M = asm(BilinearForm(lambda p, q, w: p * q / w["eta"]), S.pb, eta=eta)
    assert np.allclose(S.lumped_weighted_mass(eta), np.asarray(M.sum(axis=1)).ravel(), rtol=1e-12)


def test_scatter_kernel_matches_numpy_twin(rng):
    E, nloc2, n = 50, 16, 120
    inv = rng.integers(0, n, size=(E, nloc2))
    K = rng.standard_normal((E, nloc2))
    s = rng.uniform(0.5, 2.0, E)
    elems = np.sort(rng.choice(E, 30, replace=False))
    assert np.allclose(scatter_scaled(inv, K, s, elems, n), scatter_scaled_numpy(inv, K, s, elems, n),
                       rtol=1e-12, atol=1e-12)


def test_viscous_block_skips_elements_at_zero_viscosity(system):
    S = system
    eta = np.ones(S.ub.dx.shape)
    eta[::2] = 0.0
    A = S.viscous(eta)
    eta_b = np.ones_like(eta)
    eta_b[::2] = 1e-300  # the same, as the full scatter gives it
    assert abs(A - S.viscous(eta_b)).max() < 1e-9 * abs(A).max()
