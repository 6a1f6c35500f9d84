"""Orientation models: invariants, reduction to Jeffery, kernel twins, flow type, flow-dependent blend.

Tiers: invariants (every model of the registry, looped, so a new entry is
tested automatically: symmetric traceless rates, zero interaction gives
Jeffery); kernel twins (numba field kernel against the plain numpy twin, and
the Manas-Zloczower kernel against its twin, on seeded random fields);
analytic values of Mz; the flow-dependent model against its two branches.
"""

import numpy as np
import pytest
from conftest import (planar_elongation, random_orientation, random_velocity_gradient, rigid_rotation,
                      simple_shear, typical_params, uniaxial_elongation)

from moldfiber.io.materials import orientation_sets
from moldfiber.physics.closures import CLOSURES, fourth_order
from moldfiber.physics.kinetics import MODEL_NAMES, rate
from moldfiber.physics.models import MODELS
from moldfiber.physics.flowtype import manas_zloczower
from moldfiber.physics.flowtype import manas_zloczower_numpy
from moldfiber.physics.closures import NOT_TRACE_PRESERVING
from moldfiber.physics.models import C_PRINCIPAL

SHEAR = {"CI": 0.012, "omega": 0.65, "kappa": 0.28}   # PBT-GF30, seed Table 7
ELONG = {"CI": 0.0019}
FLOWDEP = {"shear": SHEAR, "elongation": ELONG}


def params_for(model, **override):
    if model == "flow_dependent":
        sets = orientation_sets("pbt_gf30")
        return {"shear": sets["shear"], "elongation": sets["elongation"], **override}  # xi: the default 1
    return typical_params(MODELS[model], **override)


def zero_interaction(model):
    """Parameters with no fiber interaction: CI = 0, b's = 0, U0 = 0, kappa = 1, no RPR (alpha = 0)."""
    if model == "flow_dependent":
        return {"shear": {"CI": 0.0, "omega": 0.65, "kappa": 1.0}, "elongation": {"CI": 0.0}}
    spec = MODELS[model]
    over = {k: 0.0 for k in ("CI", "b1", "b2", "b3", "b4", "b5", "U0", "alpha") if k in (*spec.required, *spec.optional)}
    if "kappa" in spec.required:
        over["kappa"] = 1.0
    return typical_params(spec, **over)


def mixed_gradients(rng, n):
    """Random velocity gradients spanning Mz from 0 (rotation) to 1 (elongation), with L = 0 rows."""
    L = random_velocity_gradient(rng, n)
    D = 0.5 * (L + np.swapaxes(L, -1, -2))
    W = 0.5 * (L - np.swapaxes(L, -1, -2))
    s = rng.uniform(0.0, 3.0, size=(n, 1, 1))
    L = D + s * W
    L[:3] = 0.0
    L[3] = rigid_rotation()
    L[4] = planar_elongation()
    L[5] = simple_shear()
    return L


@pytest.mark.parametrize("closure", list(CLOSURES))
@pytest.mark.parametrize("model", MODEL_NAMES)
def test_rate_symmetric_traceless(rng, model, closure):
    A = random_orientation(rng, 200)
    L = mixed_gradients(rng, 200)
    r = rate(A, L, model=model, closure=closure, **params_for(model))
    assert r.shape == A.shape
    assert np.array_equal(r, np.swapaxes(r, -1, -2)), f"{model}/{closure}: rate not symmetric"
    tr = np.max(np.abs(np.trace(r, axis1=-2, axis2=-1)))
    if closure in NOT_TRACE_PRESERVING:  # its stated defect, asserted
        assert tr > 1e-3, f"{closure} keeps the trace after all: update NOT_TRACE_PRESERVING"
    else:
        assert tr < 1e-13, f"{model}/{closure}: max |tr dA/dt| = {tr:.3e}"
    assert np.all(r[:3] == 0.0), f"{model}/{closure}: nonzero rate without flow (L = 0)"


@pytest.mark.parametrize("closure", list(CLOSURES))
@pytest.mark.parametrize("model", MODEL_NAMES)
def test_zero_interaction_is_jeffery(rng, model, closure):
    A = random_orientation(rng, 100, min_gap=1e-3)
    L = mixed_gradients(rng, 100)
    r = rate(A, L, model=model, closure=closure, xi=0.9, **zero_interaction(model))
    ref = rate(A, L, model="jeffery", closure=closure, xi=0.9)
    err = np.max(np.abs(r - ref))
    assert err < 1e-14, f"{model}/{closure} at zero interaction differs from Jeffery by {err:.3e}"
    if model == "jeffery":
        return
    # and the interaction terms are not vacuous
    full = rate(A, L, model=model, closure=closure, xi=0.9, **params_for(model))
    assert np.max(np.abs(full - ref)) > 1e-4


def _rsc_closure_term(A, L, closure, kappa, xi):
    """-2 xi (1 - kappa) (L4:D - M4:(A4:D)), written out from the eigen-pairs of A."""
    D = 0.5 * (L + np.swapaxes(L, -1, -2))
    lam, R = np.linalg.eigh(A)
    e4 = np.einsum("nik,njk,nlk,nmk->nkijlm", R, R, R, R)
    L4 = np.einsum("nk,nkijlm->nijlm", lam, e4)
    M4 = e4.sum(axis=1)
    A4D = np.einsum("nijkl,nkl->nij", fourth_order(A, closure), D)
    return -2.0 * xi * (1.0 - kappa) * (np.einsum("nijkl,nkl->nij", L4, D)
                                        - np.einsum("nijkl,nkl->nij", M4, A4D))


@pytest.mark.parametrize("model", ["rsc", "ard_rsc", "pard_rsc"])
def test_rsc_without_interaction_keeps_retarded_closure(rng, model):
    """With CI = 0 (b's = 0) but kappa < 1 an RSC model is NOT Jeffery: the retarded
    closure A4 + (1 - kappa)(L4 - M4:A4) remains. Its difference from Jeffery is that term."""
    A = random_orientation(rng, 50, min_gap=0.02)
    L = random_velocity_gradient(rng, 50)
    params = {**zero_interaction(model), "kappa": 0.3}
    diff = rate(A, L, model=model, xi=0.9, **params) - rate(A, L, model="jeffery", xi=0.9)
    ref = _rsc_closure_term(A, L, "ibof", 0.3, 0.9)
    assert np.max(np.abs(ref)) > 1e-2
    assert np.max(np.abs(diff - ref)) < 1e-13


def test_aspect_ratio_sets_xi(rng):
    A = random_orientation(rng, 10)
    L = random_velocity_gradient(rng, 10)
    r = 7.0
    a = rate(A, L, model="folgar_tucker", CI=0.01, aspect_ratio=r)
    b = rate(A, L, model="folgar_tucker", CI=0.01, xi=(r * r - 1) / (r * r + 1))
    assert np.array_equal(a, b)
    assert not np.allclose(a, rate(A, L, model="folgar_tucker", CI=0.01))  # default xi = 1


def test_broadcasting_of_L(rng):
    A = random_orientation(rng, 12).reshape(3, 4, 3, 3)
    L = random_velocity_gradient(rng, 1)[0]
    r = rate(A, L, model="rsc", CI=0.01, kappa=0.3)
    assert r.shape == (3, 4, 3, 3)
    assert np.array_equal(r[2, 1], rate(A[2, 1], L, model="rsc", CI=0.01, kappa=0.3))
    assert np.array_equal(r, rate(A, np.broadcast_to(L, A.shape), model="rsc", CI=0.01, kappa=0.3))


# ---------------------------------------------------------------- kernel twins
TWIN_TOL = 1e-12  # relative to the largest rate component of the field


@pytest.mark.parametrize("closure", list(CLOSURES))
@pytest.mark.parametrize("model", MODEL_NAMES)
def test_numba_numpy_twin(rng, model, closure):
    A = random_orientation(rng, 300, min_gap=1e-3)
    L = 50.0 * mixed_gradients(rng, 300)
    p = params_for(model, xi=0.93)
    fast = rate(A, L, model=model, closure=closure, **p)
    slow = rate(A, L, model=model, closure=closure, backend="numpy", **p)
    err = np.max(np.abs(fast - slow)) / np.max(np.abs(slow))
    assert err < TWIN_TOL, f"{model}/{closure}: numba vs numpy relative deviation {err:.3e}"


def test_twin_at_degenerate_orientations():
    """Repeated eigenvalues (I/3, aligned, uniaxial, planar): finite, symmetric, traceless rates.

    Where eigenvalues repeat, the eigenvectors inside the repeated eigenspace are
    an arbitrary choice, and the principal-frame diffusion C = CI R diag(D) R^T
    (pard, pard_rsc, mrd, mrd_ard, flow_dependent) and the RPR term (iard_rpr,
    pard_rpr) depend on it: numpy's eigh and the Jacobi kernel order e2, e3 of
    diag(1, 0, 0) differently. So the two backends are only compared for the
    models without a principal-frame C or RPR.
    """
    A = np.array([np.eye(3) / 3.0, np.diag([1.0, 0, 0]), np.diag([0.5, 0.25, 0.25]), np.diag([0.5, 0.5, 0])])
    compared = 0
    for L in (simple_shear(), planar_elongation(), uniaxial_elongation()):
        for model in MODEL_NAMES:
            p = params_for(model)
            fast = rate(A, L, model=model, **p)
            assert np.all(np.isfinite(fast)), model
            assert np.array_equal(fast, np.swapaxes(fast, -1, -2)), model
            assert np.max(np.abs(np.trace(fast, axis1=-2, axis2=-1))) < 1e-14, model
            if model == "flow_dependent" or MODELS[model].ckind == C_PRINCIPAL or MODELS[model].rpr:
                continue
            slow = rate(A, L, model=model, backend="numpy", **p)
            assert np.max(np.abs(fast - slow)) < 1e-13, model
            compared += 1
    assert compared >= 12


# ------------------------------------------------------------------- flow type
@pytest.mark.parametrize("name, L, expected", [
    ("planar elongation", planar_elongation(3.0), 1.0),
    ("uniaxial elongation", uniaxial_elongation(0.2), 1.0),
    ("simple shear", simple_shear(5.0), 0.5),
    ("rigid rotation", rigid_rotation(2.0), 0.0),
    ("no flow", np.zeros((3, 3)), 0.5),
])
def test_mz_values(name, L, expected):
    mz = manas_zloczower(L)
    assert mz.shape == () and np.isfinite(mz)
    assert abs(mz - expected) < 1e-15, f"{name}: Mz = {mz}"
    assert manas_zloczower(L, clip=True) == max(expected, 0.5)


def test_mz_twin_and_range(rng):
    L = 1e3 * mixed_gradients(rng, 1000)
    for clip in (False, True):
        mz = manas_zloczower(L, clip=clip)
        assert np.max(np.abs(mz - manas_zloczower_numpy(L, clip=clip))) < 1e-15
        assert mz.min() >= (0.5 if clip else 0.0) and mz.max() <= 1.0
    mz = manas_zloczower(L)
    assert mz.min() < 0.3 and mz.max() > 0.9  # the field does span the range


def shear_plus_elongation(G, e):
    """L = simple shear G + planar elongation e, and its Mz in closed form.

    |D|^2 = G^2/2 + 2 e^2 (the two parts of D are orthogonal), |W| = G/sqrt(2).
    """
    L = simple_shear(G) + planar_elongation(e)
    nd = np.sqrt(G * G / 2.0 + 2.0 * e * e)
    return L, nd / (nd + G / np.sqrt(2.0))


def test_mz_of_mixed_flow():
    for G, e in ((1.0, 0.0), (1.0, 0.3), (2.0, 1.0), (0.0, 1.0)):
        L, mz = shear_plus_elongation(G, e)
        assert abs(manas_zloczower(L) - mz) < 1e-15


# ------------------------------------------------------------- flow-dependent
def test_flow_dependent_is_shear_model_in_shear(rng):
    A = random_orientation(rng, 50)
    L = simple_shear(3.0)
    fd = rate(A, L, model="flow_dependent", **FLOWDEP)
    ref = rate(A, L, model="pard_rsc", **SHEAR)
    assert np.max(np.abs(fd - ref)) < 1e-14
    assert np.max(np.abs(ref - rate(A, L, model="folgar_tucker", **ELONG))) > 1e-3


def test_flow_dependent_is_elongation_model_in_elongation(rng):
    A = random_orientation(rng, 50)
    for L in (planar_elongation(2.0), uniaxial_elongation(2.0)):
        fd = rate(A, L, model="flow_dependent", **FLOWDEP)
        ref = rate(A, L, model="folgar_tucker", **ELONG)
        assert np.max(np.abs(fd - ref)) < 1e-14
        assert np.max(np.abs(ref - rate(A, L, model="pard_rsc", **SHEAR))) > 1e-3


def test_flow_dependent_below_half_is_shear_model(rng):
    """Rotation-dominated flow (Mz < 0.5) is clipped to Mz = 0.5: the shear branch only."""
    A = random_orientation(rng, 50)
    L = simple_shear(1.0) + 0.5 * rigid_rotation(1.0)
    assert manas_zloczower(L) < 0.45
    fd = rate(A, L, model="flow_dependent", **FLOWDEP)
    assert np.max(np.abs(fd - rate(A, L, model="pard_rsc", **SHEAR))) < 1e-14


@pytest.mark.parametrize("G, e", [(1.0, 0.1), (1.0, 0.5), (1.0, 2.0), (0.3, 5.0)])
def test_flow_dependent_blends_linearly(rng, G, e):
    """rate = 2 (Mz - 0.5) f_e + 2 (1 - Mz) f_s, both branches evaluated at the same L."""
    A = random_orientation(rng, 50)
    L, mz = shear_plus_elongation(G, e)
    assert 0.5 < mz < 1.0
    fd = rate(A, L, model="flow_dependent", **FLOWDEP)
    f_s = rate(A, L, model="pard_rsc", **SHEAR)
    f_e = rate(A, L, model="folgar_tucker", **ELONG)
    ref = 2.0 * (mz - 0.5) * f_e + 2.0 * (1.0 - mz) * f_s
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(fd - ref)) < 1e-12 * scale
    assert np.max(np.abs(f_e - f_s)) > 1e-3 * scale  # the two branches do differ


def test_material_preset_equals_its_parameters(rng):
    A = random_orientation(rng, 30)
    L = mixed_gradients(rng, 30)
    a = rate(A, L, model="flow_dependent", **orientation_sets("pbt_gf30"))
    b = rate(A, L, model="flow_dependent", xi=1.0, shear={"CI": 0.012, "kappa": 0.28, "D1": 1.0, "D2": 0.65,
                                                          "D3": 0.35}, elongation={"CI": 0.0019})
    assert np.array_equal(a, b)
