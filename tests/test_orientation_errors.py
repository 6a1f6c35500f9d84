"""Bad input gives a ValueError whose message names what is wrong.

Every case goes through the public functions ``rate`` and ``integrate``
(and ``manas_zloczower``), as a user would call them.
"""

import numpy as np
import pytest
from conftest import simple_shear

from moldfiber.io.materials import with_orientation_sets
from moldfiber.solvers.ode import integrate
from moldfiber.physics.flowtype import manas_zloczower
from moldfiber.physics.kinetics import rate

A_ISO = np.eye(3) / 3.0
L_SHEAR = simple_shear(1.0)
PARD_RSC = {"model": "pard_rsc", "CI": 0.012, "omega": 0.65, "kappa": 0.28}
FLOWDEP = {"shear": {"CI": 0.012, "omega": 0.65, "kappa": 0.28}, "elongation": {"CI": 0.0019}}

def _named(msg, name):
    """The expected message for the tensor argument called ``name`` (A in rate, A0 in integrate)."""
    return msg.replace("{A}", name)


A_BAD = {
    "non-symmetric": (np.array([[0.5, 0.1, 0.0], [0.0, 0.3, 0.0], [0.0, 0.0, 0.2]]), r"{A} is not symmetric"),
    "trace not 1": (np.diag([0.5, 0.3, 0.3]), r"trace of {A} is not 1"),
    "shape (3,)": (np.ones(3) / 3.0, r"{A} must have shape \(\.\.\., 3, 3\), got \(3,\)"),
    "shape (2, 2)": (np.eye(2) / 2.0, r"{A} must have shape \(\.\.\., 3, 3\), got \(2, 2\)"),
    "shape (4, 3)": (np.ones((4, 3)) / 3.0, r"{A} must have shape .*got \(4, 3\)"),
    "NaN": (np.where(np.eye(3) > 0, np.nan, 0.0), r"{A} contains NaN"),
    "inf": (np.diag([np.inf, 0.0, 0.0]), r"{A} contains NaN or inf"),
    "eigenvalue -0.1": (np.diag([0.6, 0.5, -0.1]), r"{A} is not realizable: 1 tensor\(s\) .*smallest -0\.1"),
    "off-diagonal non-realizable": (np.array([[0.5, 0.6, 0.0], [0.6, 0.5, 0.0], [0.0, 0.0, 0.0]]),
                                     r"{A} is not realizable"),
}


def test_non_realizable_in_a_field_names_its_index(rng):
    A = np.broadcast_to(A_ISO, (4, 5, 3, 3)).copy()
    A[2, 3] = np.diag([0.6, 0.5, -0.1])
    with pytest.raises(ValueError, match=r"smallest -0\.1 at index \(2, 3\)"):
        rate(A, L_SHEAR, **PARD_RSC)


def test_realizable_boundary_accepted():
    """Unidirectional and planar tensors (zero eigenvalues, round-off below zero) are realizable."""
    p = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    for A in (np.outer(p, p), np.diag([0.5, 0.5, 0.0]), np.diag([1.0, 0.0, 0.0])):
        assert np.all(np.isfinite(rate(A, L_SHEAR, **PARD_RSC)))
        integrate(A, L_SHEAR, 0.1, **PARD_RSC)


@pytest.mark.parametrize("dtype", [np.float32, np.float16])
def test_low_precision_input_computed_in_float64(rng, dtype):
    """A float32 tensor fails a float64 trace tolerance by round-off only: accepted, computed in float64."""
    from conftest import random_orientation
    A = random_orientation(rng, 20)
    Alow = A.astype(dtype)
    assert np.abs(np.trace(Alow.astype(float), axis1=1, axis2=2) - 1.0).max() > 1e-8  # the probe
    r = rate(Alow, L_SHEAR, **PARD_RSC)
    assert r.dtype == np.float64
    ref = rate(Alow.astype(float) / np.trace(Alow.astype(float), axis1=1, axis2=2)[:, None, None],
               L_SHEAR, **PARD_RSC)
    assert np.abs(r - ref).max() < 20 * np.finfo(dtype).eps
    out = integrate(Alow, L_SHEAR, 0.5, **PARD_RSC)
    assert out.dtype == np.float64
    assert np.abs(np.trace(out, axis1=1, axis2=2) - 1.0).max() < 1e-12


def test_low_precision_tolerance_still_catches_real_errors():
    with pytest.raises(ValueError, match="trace of A is not 1"):
        rate(np.diag([0.5, 0.3, 0.3]).astype(np.float32), L_SHEAR, **PARD_RSC)
    with pytest.raises(ValueError, match="A is not realizable"):
        rate(np.diag([0.6, 0.5, -0.1]).astype(np.float32), L_SHEAR, **PARD_RSC)


def test_compiled_check_agrees_with_numpy_twin(rng):
    """The one-pass compiled check flags the same tensors as the numpy eigenvalue check."""
    from moldfiber.physics.realizability import _defects
    from conftest import random_orientation
    A = random_orientation(rng, 400)
    lam, R = np.linalg.eigh(A)
    lam = lam + rng.uniform(-0.05, 0.01, size=lam.shape) * (rng.random((400, 1)) < 0.5)
    lam /= lam.sum(axis=1, keepdims=True)
    B = np.einsum("nik,nk,njk->nij", R, lam, R)
    expect = np.linalg.eigvalsh(B)[:, 0] < -1e-8
    got = np.array([_defects(np.ascontiguousarray(b[None]), 1e-8)[3] > 0 for b in B])
    assert expect.any() and (~expect).any()
    assert np.array_equal(got, expect)


@pytest.mark.parametrize("case", list(A_BAD))
def test_bad_orientation_tensor(case):
    A, msg = A_BAD[case]
    with pytest.raises(ValueError, match=_named(msg, "A")):
        rate(A, L_SHEAR, **PARD_RSC)


@pytest.mark.parametrize("case", list(A_BAD))
def test_bad_initial_orientation(case):
    A, msg = A_BAD[case]
    with pytest.raises(ValueError, match=_named(msg, "A0")):
        integrate(A, L_SHEAR, 1.0, **PARD_RSC)


L_BAD = {
    "shape (3,)": (np.ones(3), r"velocity gradient L must have shape \(\.\.\., 3, 3\), got \(3,\)"),
    "shape (2, 2)": (np.eye(2), r"velocity gradient L must have shape .*got \(2, 2\)"),
    "NaN": (np.full((3, 3), np.nan), r"velocity gradient L contains NaN"),
}


@pytest.mark.parametrize("case", list(L_BAD))
def test_bad_velocity_gradient(case):
    L, msg = L_BAD[case]
    with pytest.raises(ValueError, match=msg):
        rate(A_ISO, L, **PARD_RSC)
    with pytest.raises(ValueError, match=msg):
        integrate(A_ISO, L, 1.0, **PARD_RSC)
    with pytest.raises(ValueError, match=msg):
        manas_zloczower(L)


def test_bad_callable_velocity_gradient():
    with pytest.raises(ValueError, match=r"velocity gradient L must have shape"):
        integrate(A_ISO, lambda t: np.eye(2), 1.0, **PARD_RSC)


def test_incompatible_batch_shapes():
    with pytest.raises(ValueError):
        rate(np.stack([A_ISO] * 3), np.stack([L_SHEAR] * 2), **PARD_RSC)


PARAM_BAD = {
    "negative CI": ({"model": "folgar_tucker", "CI": -0.01}, r"interaction coefficient CI must be >= 0, got -0.01"),
    "kappa 0": ({**PARD_RSC, "kappa": 0.0}, r"kappa must lie in \(0, 1\], got 0"),
    "kappa 1.5": ({"model": "rsc", "CI": 0.01, "kappa": 1.5}, r"kappa must lie in \(0, 1\], got 1.5"),
    "omega -0.1": ({**PARD_RSC, "omega": -0.1}, r"omega must lie in \[0, 1\], got -0.1"),
    "omega 1.2": ({**PARD_RSC, "omega": 1.2}, r"omega must lie in \[0, 1\], got 1.2"),
    "negative D2": ({"model": "mrd", "CI": 0.01, "D1": 1.0, "D2": -0.5, "D3": 0.2}, r"D2 must be >= 0"),
    "xi 2": ({"model": "jeffery", "xi": 2.0}, r"shape factor xi must lie in \[-1, 1\], got 2"),
    "aspect ratio 0": ({"model": "jeffery", "aspect_ratio": 0.0}, r"aspect_ratio must be > 0"),
    "xi and aspect ratio": ({"model": "jeffery", "xi": 1.0, "aspect_ratio": 10.0},
                            r"either xi or aspect_ratio, not both"),
    "CI not a number": ({"model": "folgar_tucker", "CI": "small"}, r"parameter CI must be a number, got 'small'"),
    "CI NaN": ({"model": "folgar_tucker", "CI": float("nan")}, r"parameter CI must be finite"),
    "unknown model": ({"model": "folgar"}, r"unknown orientation model 'folgar'; valid models: jeffery, "
                                           r"folgar_tucker, .*flow_dependent"),
    "misspelt Ci": ({"model": "folgar_tucker", "Ci": 0.01}, r"unknown parameter\(s\) Ci; valid parameters: .*CI"),
    "parameter of another model": ({"model": "folgar_tucker", "CI": 0.01, "kappa": 0.5},
                                   r"model 'folgar_tucker': unknown parameter\(s\) kappa"),
    "missing CI": ({"model": "rsc", "kappa": 0.5}, r"model 'rsc': missing parameter\(s\) CI"),
    "missing kappa and omega": ({"model": "pard_rsc", "CI": 0.01}, r"missing parameter\(s\) omega, kappa"),
    "flow_dependent material name": ({"model": "flow_dependent", "material": "pbt_gf30"},
                                     r"a material preset is read by the caller.*orientation_sets"),
    "flow_dependent missing elongation": ({"model": "flow_dependent", "shear": FLOWDEP["shear"]},
                                          r"missing elongation parameters"),
    "flow_dependent misspelt branch key": (
        {"model": "flow_dependent", "shear": {**FLOWDEP["shear"], "Ci": 0.1}, "elongation": {"CI": 0.0019}},
        r"shear branch: unknown parameter\(s\) Ci"),
    "flow_dependent shear kappa 0": (
        {"model": "flow_dependent", "shear": {**FLOWDEP["shear"], "kappa": 0.0}, "elongation": {"CI": 0.0019}},
        r"shear branch: strain reduction factor kappa must lie in \(0, 1\]"),
    "flow_dependent omega and D": (
        {"model": "flow_dependent", "shear": {**FLOWDEP["shear"], "D2": 0.6}, "elongation": {"CI": 0.0019}},
        r"either omega or D1, D2, D3, not both"),
    "flow_dependent unknown top-level": ({"model": "flow_dependent", "CI": 0.01, **FLOWDEP},
                                         r"model 'flow_dependent': unknown parameter\(s\) CI"),
}


MATERIAL_BAD = {
    "material and shear": ({"material": "pbt_gf30", **FLOWDEP},
                           r"either material or shear/elongation parameters, not both"),
    "unknown material": ({"material": "pa66_gf50"}, r"unknown material preset 'pa66_gf50'; valid presets: .*pbt_gf30"),
}


@pytest.mark.parametrize("case", list(MATERIAL_BAD))
def test_bad_material_parameters(case):
    params, msg = MATERIAL_BAD[case]
    with pytest.raises(ValueError, match=msg):
        with_orientation_sets(params)


@pytest.mark.parametrize("case", list(PARAM_BAD))
def test_bad_model_parameters(case):
    params, msg = PARAM_BAD[case]
    with pytest.raises(ValueError, match=msg):
        rate(A_ISO, L_SHEAR, **params)
    with pytest.raises(ValueError, match=msg):
        integrate(A_ISO, L_SHEAR, 1.0, **params)


def test_unknown_closure():
    with pytest.raises(ValueError, match=r"unknown closure 'IBOF2'; valid closures: linear, quadratic, hybrid, "
                                         r"ibof, orf, orw3"):
        rate(A_ISO, L_SHEAR, closure="IBOF2", **PARD_RSC)
    with pytest.raises(ValueError, match=r"unknown closure 'exakt'"):
        integrate(A_ISO, L_SHEAR, 1.0, closure="exakt", **PARD_RSC)


def test_closure_names_are_case_insensitive():
    assert np.array_equal(rate(A_ISO, L_SHEAR, closure="IBOF", **PARD_RSC),
                          rate(A_ISO, L_SHEAR, closure="ibof", **PARD_RSC))


def test_unknown_backend():
    with pytest.raises(ValueError, match=r"unknown backend 'cuda'; valid backends: numba, numpy"):
        rate(A_ISO, L_SHEAR, backend="cuda", **PARD_RSC)


@pytest.mark.parametrize("kwargs, msg", [
    ({"method": "euler"}, r"unknown integrator 'euler'; valid integrators: dopri5, rk4, lsoda"),
    ({"method": "rk4"}, r"method 'rk4' needs n_steps >= 1"),
    ({"method": "rk4", "n_steps": 0}, r"method 'rk4' needs n_steps >= 1"),
    ({"rtol": 0.0}, r"rtol and atol must be > 0"),
    ({"atol": -1.0}, r"rtol and atol must be > 0"),
])
def test_bad_integrator_options(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        integrate(A_ISO, L_SHEAR, 1.0, **PARD_RSC, **kwargs)


@pytest.mark.parametrize("t_end", [-1.0, np.nan, np.inf])
def test_bad_end_time(t_end):
    with pytest.raises(ValueError, match=r"t_end must be a finite time >= 0 s"):
        integrate(A_ISO, L_SHEAR, t_end, **PARD_RSC)
