"""Integration of dA/dt = f(A, L): reference values, steady states, Jeffery orbits, integrators.

Tiers: analytic benchmarks (the single-fiber Jeffery orbit), reference values
(both agree to 10 digits with two independent codes), physical
invariants (RSC-type steady states do not depend on kappa), and agreement
between the integrators of the registry.
"""

import numpy as np
import pytest
from conftest import planar_elongation, random_orientation, random_unit_vectors, simple_shear
from scipy.integrate import solve_ivp

from moldfiber.solvers.ode import INTEGRATORS, integrate

I3 = np.eye(3) / 3.0
TIGHT = {"rtol": 1e-10, "atol": 1e-12}


# ------------------------------------------------------------ reference values
def test_reference_pard_rsc_shear():
    """pARD-RSC (CI 0.012, omega 0.65, kappa 0.28), xi = 1, IBOF, from I/3, simple shear to strain 100."""
    A = integrate(I3, simple_shear(1.0), 100.0, model="pard_rsc", closure="ibof", xi=1.0,
                  CI=0.012, omega=0.65, kappa=0.28, **TIGHT)
    got = (A[0, 0], A[1, 1], A[2, 2], A[0, 1])
    ref = (0.77708, 0.04781, 0.17511, 0.06424)
    assert np.max(np.abs(np.subtract(got, ref))) < 5e-6, f"A11, A22, A33, A12 = {np.round(got, 6)}"
    assert abs(A[0, 2]) < 1e-12 and abs(A[1, 2]) < 1e-12


def test_reference_folgar_tucker_planar_elongation():
    """Folgar-Tucker CI 0.0019, xi = 1, IBOF, from I/3, L = diag(1, -1, 0) to t = 2."""
    A = integrate(I3, planar_elongation(1.0), 2.0, model="folgar_tucker", closure="ibof", xi=1.0,
                  CI=0.0019, **TIGHT)
    got = np.diag(A)
    ref = (0.86950, 0.00872, 0.12178)
    assert np.max(np.abs(got - ref)) < 5e-6, f"A11, A22, A33 = {np.round(got, 6)}"
    assert np.max(np.abs(A - np.diag(got))) == 0.0


@pytest.mark.parametrize("model, params, kappas, strain", [
    ("rsc", {"CI": 0.01}, (0.1, 1.0), 2000.0),
    ("pard_rsc", {"CI": 0.012, "omega": 0.65}, (0.28, 1.0), 2000.0),
])
def test_rsc_steady_state_independent_of_kappa(model, params, kappas, strain):
    """RSC slows the eigenvalue rates by kappa but keeps the steady state (Wang et al. 2008)."""
    A = [integrate(I3, simple_shear(1.0), strain, model=model, kappa=k, **params, **TIGHT) for k in kappas]
    err = np.max(np.abs(A[0] - A[1]))
    assert err < 1e-6, f"{model}: steady A differs by {err:.3e} between kappa = {kappas}"
    # the transient does depend on kappa (the test is not vacuous)
    early = [integrate(I3, simple_shear(1.0), 10.0, model=model, kappa=k, **params, **TIGHT) for k in kappas]
    assert np.max(np.abs(early[0] - early[1])) > 1e-2


# ------------------------------------------------------ single-fiber Jeffery orbit
def jeffery_orbit(p0, r, G, t):
    """Analytic orientation p(t) of a fiber of aspect ratio r in simple shear u = (G y, 0, 0).

    With p = (sin th cos ph, sin th sin ph, cos th) (th from the vorticity axis z,
    ph from the flow direction x), Jeffery's equation gives
    ``ph' = -G (cos^2 ph + r^2 sin^2 ph)/(r^2 + 1)``, solved by
    ``(cos ph, sin ph) ~ (r cos psi, -sin psi)`` with ``psi = psi0 + G t/(r + 1/r)``,
    and ``d ln tan th/d ph = -xi sin 2ph/(1 - xi cos 2ph)``, so that
    ``tan th sqrt(cos^2 ph + r^2 sin^2 ph)`` is constant (the orbit constant).
    The period of p is T = 2 pi (r + 1/r)/G.
    """
    p0 = p0 * np.sign(p0[2]) if p0[2] != 0 else p0   # p and -p are the same fiber
    ph0 = np.arctan2(p0[1], p0[0])
    th0 = np.arccos(np.clip(p0[2], -1.0, 1.0))
    orbit = np.tan(th0) * np.sqrt(np.cos(ph0) ** 2 + r * r * np.sin(ph0) ** 2)
    psi = np.arctan2(-np.sin(ph0), np.cos(ph0) / r) + G * t / (r + 1.0 / r)
    c, s = r * np.cos(psi), -np.sin(psi)
    n = np.hypot(c, s)
    c, s = c / n, s / n
    th = np.arctan(orbit / np.sqrt(c * c + r * r * s * s))
    return np.stack([np.sin(th) * c, np.sin(th) * s, np.cos(th) * np.ones_like(c)], axis=-1)


def single_fiber_ode(p0, xi, L, t_eval):
    """Independent reference: p' = W p + xi (D p - (p.D.p) p) with scipy at tight tolerance."""
    D, W = 0.5 * (L + L.T), 0.5 * (L - L.T)

    def f(t, p):
        return W @ p + xi * (D @ p - (p @ D @ p) * p)

    sol = solve_ivp(f, (0.0, t_eval[-1]), p0, method="DOP853", t_eval=t_eval, rtol=1e-12, atol=1e-14)
    assert sol.success
    return sol.y.T


R_ASPECT, G = 5.0, 2.0
XI = (R_ASPECT ** 2 - 1.0) / (R_ASPECT ** 2 + 1.0)
PERIOD = 2.0 * np.pi * (R_ASPECT + 1.0 / R_ASPECT) / G


def test_analytic_orbit_matches_single_fiber_ode(rng):
    """The closed-form orbit and a direct integration of the fiber equation agree, with period T."""
    p0s = random_unit_vectors(rng, 5)
    t = np.linspace(0.0, PERIOD, 9)
    for p0 in p0s:
        num = single_fiber_ode(p0, XI, simple_shear(G), t)
        ana = jeffery_orbit(p0, R_ASPECT, G, t)
        # compare the fibers, not the signs of the vectors
        err = np.max(np.abs(np.einsum("ni,nj->nij", num, num) - np.einsum("ni,nj->nij", ana, ana)))
        assert err < 1e-9, f"analytic orbit vs ODE: {err:.3e}"
        assert np.max(np.abs(num[-1] - p0)) < 1e-9, "p(T) != p(0) at T = 2 pi (r + 1/r)/G"
        # half a period turns the in-plane part over: p(T/2) = (-p1, -p2, p3)
        assert np.max(np.abs(num[4] - p0 * np.array([-1.0, -1.0, 1.0]))) < 1e-9


@pytest.mark.filterwarnings("ignore:.*projected back to realizable:RuntimeWarning")
def test_single_fiber_follows_jeffery_orbit(rng):
    """A = p p under Jeffery with the quadratic closure (exact for a single fiber) stays p p,
    p following the analytic orbit; A returns to A(0) after one period.

    A = p p sits on the edge of realizability (two zero eigenvalues): integration
    error of order atol can push one below -1e-10, which the projection repairs
    (a few projections are expected here and allowed).
    """
    p0 = random_unit_vectors(rng, 6)
    A0 = np.einsum("ni,nj->nij", p0, p0)
    for frac in (0.1, 0.25, 0.5, 0.8, 1.0):
        t = frac * PERIOD
        A, info = integrate(A0, simple_shear(G), t, model="jeffery", closure="quadratic",
                            aspect_ratio=R_ASPECT, return_info=True, **TIGHT)
        p = np.array([jeffery_orbit(q, R_ASPECT, G, t) for q in p0])
        err = np.max(np.abs(A - np.einsum("ni,nj->nij", p, p)))
        assert err < 1e-7, f"A(t = {frac} T) deviates from the analytic orbit by {err:.3e}"
        assert info["projections"] <= 5 * len(p0)
    assert np.max(np.abs(A - A0)) < 1e-7


# ----------------------------------------------------------------- integrators
CASE = {"model": "pard_rsc", "closure": "ibof", "CI": 0.012, "omega": 0.65, "kappa": 0.28}


def test_integrators_agree(rng):
    A0 = random_orientation(rng, 4)
    L = np.array([[0.1, 1.0, 0.0], [0.0, -0.2, 0.3], [0.0, 0.0, 0.1]])
    ref = integrate(A0, L, 30.0, rtol=1e-11, atol=1e-13, **CASE)
    assert np.max(np.abs(ref - A0)) > 0.05
    rk4 = integrate(A0, L, 30.0, method="rk4", n_steps=3000, **CASE)
    lsoda = integrate(A0, L, 30.0, method="lsoda", rtol=1e-10, atol=1e-12, **CASE)
    assert np.max(np.abs(rk4 - ref)) < 1e-8, "rk4 (3000 steps) vs dopri5"
    assert np.max(np.abs(lsoda - ref)) < 1e-7, "lsoda vs dopri5"


def test_rk4_converges_at_fourth_order(rng):
    A0 = random_orientation(rng, 3)
    L = simple_shear(1.0) + 0.2 * planar_elongation(1.0)
    ref = integrate(A0, L, 10.0, rtol=1e-12, atol=1e-14, **CASE)
    errs = [np.max(np.abs(integrate(A0, L, 10.0, method="rk4", n_steps=n, **CASE) - ref)) for n in (50, 100, 200)]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > 3.6), f"rk4 observed orders {rates} (errors {errs})"


def test_callable_velocity_gradient(rng):
    """L(t) switching from shear to elongation: the shared-step DOPRI5 matches two constant-L legs."""
    A0 = random_orientation(rng, 5)
    L1, L2 = simple_shear(1.0), planar_elongation(0.5)
    leg = integrate(integrate(A0, L1, 3.0, **CASE, **TIGHT), L2, 2.0, **CASE, **TIGHT)
    # a smooth switch would blur the comparison; a step at t = 3 is resolved by the error control
    got = integrate(A0, lambda t: L1 if t < 3.0 else L2, 5.0, **CASE, **TIGHT)
    assert np.max(np.abs(got - leg)) < 1e-6
    # and a batched callable L(t), one gradient per point
    Lb = np.stack([L1] * 5)
    got = integrate(A0, lambda t: Lb, 3.0, **CASE, **TIGHT)
    assert np.max(np.abs(got - integrate(A0, L1, 3.0, **CASE, **TIGHT))) < 1e-8


def test_field_batch_equals_single_points(rng):
    A0 = random_orientation(rng, 6).reshape(2, 3, 3, 3)
    L = np.stack([simple_shear(1.0), planar_elongation(1.0), simple_shear(3.0)] * 2).reshape(2, 3, 3, 3)
    A, info = integrate(A0, L, 4.0, return_info=True, **CASE)
    assert A.shape == (2, 3, 3, 3) and info["n_points"] == 6
    for i in range(2):
        for j in range(3):
            assert np.max(np.abs(A[i, j] - integrate(A0[i, j], L[i, j], 4.0, **CASE))) < 1e-14


def test_zero_time_and_info(rng):
    A0 = random_orientation(rng, 3)
    A, info = integrate(A0, simple_shear(), 0.0, return_info=True, **CASE)
    assert np.array_equal(A, A0)
    for method in INTEGRATORS:
        _, info = integrate(A0, simple_shear(), 1.0, method=method, n_steps=10, return_info=True, **CASE)
        assert {"method", "n_points", "steps_total", "projections", "wall_time_s"} <= set(info)
        assert info["method"] == method and info["projections"] == 0


def test_history_equals_segmented_integration(rng):
    from moldfiber.solvers.ode import integrate_history

    A0 = random_orientation(rng, 3)
    times = [0.0, 1.0, 2.5, 6.0]
    H = integrate_history(A0, simple_shear(1.0), times, **CASE, **TIGHT)
    assert H.shape == (4, 3, 3, 3)
    assert np.array_equal(H[0], A0)
    for k, t in enumerate(times):
        # restarting the adaptive steps at each output time changes A only at the tolerance level
        assert np.max(np.abs(H[k] - integrate(A0, simple_shear(1.0), t, **CASE, **TIGHT))) < 1e-8
    with pytest.raises(ValueError, match="increasing times"):
        integrate_history(A0, simple_shear(1.0), [2.0, 1.0], **CASE)


def test_steady_tol_skips_only_steady_points(rng):
    """steady_tol: points with no flow, or at their steady state, take one Euler step;
    the others are integrated as before."""
    L = np.stack([np.zeros((3, 3)), simple_shear(1.0), simple_shear(1.0)])
    steady = integrate(np.eye(3) / 3.0, simple_shear(1.0), 3000.0, **CASE, **TIGHT)
    A0 = np.stack([random_orientation(rng, 1)[0], steady, np.eye(3) / 3.0])
    ref = integrate(A0, L, 10.0, **CASE, **TIGHT)
    A, info = integrate(A0, L, 10.0, steady_tol=1e-9, return_info=True, **CASE, **TIGHT)
    assert info["steady_points"] == 2
    assert np.array_equal(A[0], A0[0])
    assert np.max(np.abs(A - ref)) < 1e-9


@pytest.mark.parametrize("closure", ["orf", "ibof", "hybrid", "orw3", "quadratic"])
def test_strong_alignment_closures_do_not_burn_the_step_budget(closure):
    """Folgar-Tucker (CI 0.0019) in planar elongation to strain 20 with every fitted closure.

    ORF is not realizable near a unidirectional A: its rate pushes an eigenvalue
    below zero at every step. ``dopri5`` must project and go on with a few hundred
    steps (not stop at max_steps) and agree with fixed-step rk4, which reaches
    diag(1, 0, 0).
    """
    import warnings
    kw = {"model": "folgar_tucker", "CI": 0.0019, "xi": 1.0, "closure": closure}
    L = planar_elongation(1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        A, info = integrate(np.eye(3) / 3.0, L, 10.0, max_steps=2000, return_info=True, **kw)
        ref = integrate(np.eye(3) / 3.0, L, 10.0, method="rk4", n_steps=4000, **kw)
    assert info["steps_total"] + info["rejected_total"] < 1000, info
    assert np.abs(A - ref).max() < 1e-4, (closure, np.diag(A), np.diag(ref))
    assert A[0, 0] > 0.98 and np.linalg.eigvalsh(A).min() >= -1e-10
    if closure == "orf":
        assert np.allclose(A, np.diag([1.0, 0.0, 0.0]), atol=1e-8)
        with pytest.warns(RuntimeWarning, match="projected back to realizable .*closure 'orf'"):
            integrate(np.eye(3) / 3.0, L, 10.0, **kw)
