"""Symmetric 3x3 helpers: Jacobi eigen-solver twin, packing round trip, realizability projection.

Tiers: kernel twin (numba ``eigh_sym`` against ``numpy.linalg.eigh``,
including exactly repeated eigenvalues, where RSC, pARD and MRD need a valid
orthonormal basis), round trips, invariants of the projection.
"""

import numpy as np
import pytest
from conftest import random_orientation, random_rotation

from moldfiber.physics.tensors import eigh_sym, pack6, unpack6
from moldfiber.physics.realizability import check_orientation_tensor, project_realizable

EIG_TOL = 1e-14  # absolute, for tensors of norm <= 1

DEGENERATE = {
    "isotropic I/3": np.eye(3) / 3.0,
    "aligned e1 e1": np.diag([1.0, 0.0, 0.0]),
    "uniaxial diag(0.5, 0.25, 0.25)": np.diag([0.5, 0.25, 0.25]),
    "planar diag(0.5, 0.5, 0)": np.diag([0.5, 0.5, 0.0]),
    "uniaxial, smallest first diag(0.25, 0.25, 0.5)": np.diag([0.25, 0.25, 0.5]),
    "zero matrix": np.zeros((3, 3)),
}


def check_decomposition(A, lam, R, what):
    ref = np.linalg.eigvalsh(A)[..., ::-1]
    err = np.max(np.abs(lam - ref))
    assert err < EIG_TOL, f"{what}: eigenvalues deviate from numpy by {err:.3e}"
    assert np.all(np.diff(lam, axis=-1) <= 0.0), f"{what}: eigenvalues not sorted descending"
    RtR = np.swapaxes(R, -1, -2) @ R
    err = np.max(np.abs(RtR - np.eye(3)))
    assert err < EIG_TOL, f"{what}: eigenvectors not orthonormal, max |R^T R - I| = {err:.3e}"
    back = np.einsum("...ik,...k,...jk->...ij", R, lam, R)
    err = np.max(np.abs(back - A))
    assert err < EIG_TOL, f"{what}: max |R diag(lam) R^T - A| = {err:.3e}"


def test_eigh_random_against_numpy(rng):
    A = random_orientation(rng, 2000)
    lam, R = eigh_sym(A)
    check_decomposition(A, lam, R, "random A")
    # eigenvectors equal numpy's up to sign where the eigenvalues are distinct
    lam_np, R_np = np.linalg.eigh(A)
    R_np = R_np[..., ::-1]
    gap = np.min(np.abs(np.diff(lam_np, axis=-1)), axis=-1)
    ok = gap > 1e-3
    overlap = np.abs(np.einsum("nik,nik->nk", R[ok], R_np[ok]))
    assert np.max(np.abs(overlap - 1.0)) < 1e-10


@pytest.mark.parametrize("name", list(DEGENERATE))
def test_eigh_repeated_eigenvalues(name):
    A = DEGENERATE[name]
    lam, R = eigh_sym(A)
    check_decomposition(A, lam, R, name)


@pytest.mark.parametrize("name", list(DEGENERATE))
def test_eigh_repeated_eigenvalues_rotated(rng, name):
    """The degenerate cases in random frames: Q diag Q^T is full, its eigenvalues still repeat."""
    Q = random_rotation(rng, 200)
    A = Q @ DEGENERATE[name] @ np.swapaxes(Q, -1, -2)
    A = 0.5 * (A + np.swapaxes(A, -1, -2))
    lam, R = eigh_sym(A)
    assert np.all(np.isfinite(R))
    check_decomposition(A, lam, R, f"rotated {name}")


@pytest.mark.parametrize("eps", [1e-2, 1e-5, 1e-8, 1e-11])
def test_eigh_nearly_isotropic_is_accurate(rng, eps):
    """A = I/3 + eps B: the eigenvectors are B's, and must stay accurate as eps -> 0.

    The reference is numpy's eigh of the deviator A - I/3 (formed exactly: the
    diagonal subtraction is exact by Sterbenz's lemma), whose eigen-gaps are O(1)
    relative to its size. A solver that rounds at the scale of |A| instead of
    the deviator loses eps_machine/eps digits here, and its rate of pARD-RSC is
    then not smooth in A near I/3 (LSODA stalled from A = I/3 on exactly that).
    """
    B = rng.normal(size=(50, 3, 3))
    B = 0.5 * (B + np.swapaxes(B, -1, -2))
    B -= np.trace(B, axis1=-2, axis2=-1)[:, None, None] * np.eye(3) / 3.0
    A = np.eye(3) / 3.0 + eps * B
    dev = A - np.eye(3) / 3.0
    lam_d, R_ref = np.linalg.eigh(dev)
    R_ref = R_ref[..., ::-1]
    rel_gap = np.min(np.abs(np.diff(lam_d, axis=-1)), axis=-1) / np.max(np.abs(lam_d), axis=-1)
    ok = rel_gap > 1e-2
    lam, R = eigh_sym(A[ok])
    err = np.max(np.abs(np.abs(np.einsum("nik,nik->nk", R, R_ref[ok])) - 1.0))
    assert err < 1e-12, f"eps = {eps:g}: eigenvector error {err:.3e}"
    check_decomposition(A[ok], lam, R, f"I/3 + {eps:g} B")


def test_eigh_batch_shapes(rng):
    A = random_orientation(rng, 24).reshape(2, 3, 4, 3, 3)
    lam, R = eigh_sym(A)
    assert lam.shape == (2, 3, 4, 3) and R.shape == (2, 3, 4, 3, 3)
    lam1, R1 = eigh_sym(A[1, 2, 3])
    assert lam1.shape == (3,) and np.array_equal(lam1, lam[1, 2, 3])


def test_pack_unpack_round_trip(rng):
    A = random_orientation(rng, 10)
    a6 = pack6(A)
    assert a6.shape == (10, 6)
    assert np.array_equal(a6[:, 5], A[:, 0, 1]) and np.array_equal(a6[:, 3], A[:, 1, 2])
    assert np.array_equal(unpack6(a6), A)


def test_projection_leaves_realizable_tensors_alone(rng):
    A = random_orientation(rng, 500)
    P, n = project_realizable(A)
    assert n == 0
    assert np.max(np.abs(P - A)) < 1e-15


def test_projection_repairs_negative_eigenvalues(rng):
    Q = random_rotation(rng, 100)
    lam = np.array([0.7, 0.4, -0.1])
    A = Q @ np.diag(lam) @ np.swapaxes(Q, -1, -2)
    A[:50] = random_orientation(rng, 50)          # half of them realizable already
    with pytest.warns(RuntimeWarning, match="50 orientation tensor"):
        P, n = project_realizable(A)
    assert n == 50
    ev = np.linalg.eigvalsh(P)
    assert ev.min() >= -1e-15 and ev.max() <= 1.0 + 1e-15  # zero up to round-off
    assert np.max(np.abs(np.trace(P, axis1=-2, axis2=-1) - 1.0)) < 1e-15
    # symmetric to round-off (the eigen-reconstruction is not mirrored, 5.6e-17 measured)
    assert np.max(np.abs(P - np.swapaxes(P, -1, -2))) < 1e-15
    # negative eigenvalue set to 0 and the rest rescaled: (0.7, 0.4, 0) / 1.1, same eigenvectors
    ref = Q[50:] @ np.diag([0.7 / 1.1, 0.4 / 1.1, 0.0]) @ np.swapaxes(Q[50:], -1, -2)
    assert np.max(np.abs(P[50:] - ref)) < 1e-14
    assert np.max(np.abs(P[:50] - A[:50])) < 1e-15


def test_check_orientation_tensor_accepts_and_converts():
    A = check_orientation_tensor([[1, 0, 0], [0, 0, 0], [0, 0, 0]])
    assert A.dtype == float and A.shape == (3, 3)
