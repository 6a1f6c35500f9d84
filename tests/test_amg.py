"""The AMG setup of the Stokes and Hele-Shaw solvers is the same on every run and leaves the
caller's random state alone."""

from contextlib import contextmanager

import numpy as np
import scipy.sparse as sp

from moldfiber.solvers.amg import smoothed_aggregation


def _poisson(n):
    """The 5-point Laplacian on an n x n grid (CSR)."""
    T = sp.diags([-np.ones(n - 1), 2.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1])
    return (sp.kron(sp.eye(n), T) + sp.kron(T, sp.eye(n))).tocsr()


@contextmanager
def _global_generator_restored():
    """These tests draw from numpy's global generator on purpose (conftest fails a test that leaves it
    changed): its state is put back afterwards."""
    state = np.random.get_state()
    try:
        yield
    finally:
        np.random.set_state(state)


def test_two_setups_of_one_matrix_are_identical():
    """Every level's prolongator and operator agree exactly between two setups (pyamg's own setup
    starts its spectral-radius estimate from unseeded random numbers), after unrelated draws."""
    A = _poisson(60)
    ml1 = smoothed_aggregation(A, symmetry="hermitian", max_coarse=500)
    with _global_generator_restored():
        np.random.rand(17)
    ml2 = smoothed_aggregation(A, symmetry="hermitian", max_coarse=500)
    assert len(ml1.levels) == len(ml2.levels) >= 2
    for a, b in zip(ml1.levels[:-1], ml2.levels[:-1]):
        assert (a.P != b.P).nnz == 0 and (a.A != b.A).nnz == 0
    x = ml1.solve(np.ones(A.shape[0]), tol=1e-10)
    assert np.linalg.norm(A @ x - 1.0) < 1e-8 * np.sqrt(A.shape[0])   # a working hierarchy


def test_the_callers_random_state_is_restored():
    """The draws after a setup are the ones the caller's seeded generator gives without it."""
    with _global_generator_restored():
        np.random.seed(123)
        expected = np.random.rand(5)
        np.random.seed(123)
        smoothed_aggregation(_poisson(30), symmetry="hermitian", max_coarse=100)
        got = np.random.rand(5)
    np.testing.assert_array_equal(got, expected)
