"""Isolated fibers of the DEM against closed-form Jeffery solutions (moldfiber.solvers.dem).

The simulation advances the background motion with ``expm((W + xi D) dt)``;
the references are Jeffery's angle formulas (moldfiber.solvers.dem.jeffery), a
different route to the same solution, and the period formula.
"""

import numpy as np
import pytest

from moldfiber.solvers.dem import (
    FiberSpec,
    InteractionParams,
    OutputControl,
    PlanarElongation,
    SimpleShear,
    StepControl,
    Unbounded,
    simulate,
)
from moldfiber.solvers.dem.jeffery import elongation_orbit, isotropic_average, jeffery_period, shear_orbit

OFF = InteractionParams(enabled=False)


def _shear(G):
    L = np.zeros((3, 3))
    L[0, 1] = G
    return L


def _crossings(t, y):
    """Times where y changes sign (linear interpolation)."""
    k = np.nonzero(np.sign(y[:-1]) != np.sign(y[1:]))[0]
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


@pytest.mark.parametrize("length, model", [(5e-5, "geometric"), (2e-4, "cox")])
def test_jeffery_period_within_2_percent(length, model):
    fiber = FiberSpec(length=length, diameter=1e-5, aspect_model=model)
    G = 2.0
    re = fiber.effective_aspect_ratio
    T = jeffery_period(G, re)
    p0 = np.array([[0.0, 0.8, 0.6]])
    res = simulate([[0.0, 0.0, 0.0]], p0, fiber=fiber, flow=Unbounded(L=_shear(G)), viscosity=10.0, t_end=2.2 * T,
                   interactions=OFF, control=StepControl(max_strain=0.05),
                   output=OutputControl(n_out=4001, snapshot_every=1))
    t = np.array([s[0] for s in res.snapshots])
    py = np.array([s[2][0, 1] for s in res.snapshots])
    tc = _crossings(t, py)
    assert len(tc) >= 4, f"only {len(tc)} sign changes of p_y in 2.2 periods"
    T_sim = 2.0 * np.mean(np.diff(tc))
    assert abs(T_sim / T - 1.0) < 0.02, f"Jeffery period {T_sim:.5g} s vs analytic {T:.5g} s (r_e = {re:.3g})"
    # and the whole orbit against the closed form (p up to sign)
    ref = shear_orbit(p0, G, re, t)[:, 0]
    P = np.array([s[2][0] for s in res.snapshots])
    err = np.abs(np.einsum("ti,tj->tij", P, P) - np.einsum("ti,tj->tij", ref, ref)).max()
    assert err < 1e-8, f"orbit differs from Jeffery's closed form by {err:.2e}"


def test_effective_aspect_ratio_changes_the_period():
    geo = FiberSpec(length=3e-4, diameter=1e-5, aspect_model="geometric")
    cox = FiberSpec(length=3e-4, diameter=1e-5, aspect_model="cox")
    assert cox.effective_aspect_ratio == pytest.approx(1.24 * 30 / np.sqrt(np.log(30)))
    assert abs(jeffery_period(1.0, cox.effective_aspect_ratio) / jeffery_period(1.0, geo.effective_aspect_ratio)
               - 1.0) > 0.2


def test_single_fiber_planar_elongation_alignment_history():
    fiber = FiberSpec(length=1.5e-4, diameter=1e-5)
    e = 0.5
    p0 = np.array([[np.cos(1.2) * 0.9, np.sin(1.2) * 0.9, np.sqrt(1 - 0.81)]])
    res = simulate([[0.0, 0.0, 0.0]], p0, fiber=fiber, flow=Unbounded(L=np.diag([e, -e, 0.0])), viscosity=100.0,
                   t_end=6.0, interactions=OFF, output=OutputControl(n_out=61, snapshot_every=1))
    t = res.t
    P = np.array([s[2][0] for s in res.snapshots])
    tan_phi = P[:, 1] / P[:, 0]
    ref = np.tan(1.2) * np.exp(-2.0 * fiber.xi * e * t)
    assert np.allclose(tan_phi, ref, rtol=1e-8), f"max rel. error {np.max(np.abs(tan_phi / ref - 1)):.2e}"
    # the out-of-plane component decays as the analytic solution says
    assert np.allclose(P, elongation_orbit(p0, e, fiber.xi, t)[:, 0], atol=1e-9)


def _isotropic(rng, n):
    p = rng.normal(size=(n, 3))
    return p / np.linalg.norm(p, axis=1, keepdims=True)


@pytest.mark.parametrize("kind", ["shear", "elongation"])
def test_dilute_ensemble_matches_exact_jeffery_average(kind, rng):
    n = 1500
    fiber = FiberSpec(length=1e-4, diameter=1e-5, aspect_model="cox")
    p0 = _isotropic(rng, n)
    if kind == "shear":
        flow = SimpleShear(rate=1.0, size=(2e-3, 2e-3, 2e-3))
        t_end = 12.0
    else:
        flow = PlanarElongation(rate=1.0, size=(2e-3, 2e-3, 2e-3))
        t_end = 2.0
    x0 = rng.uniform(0.0, 1.0, size=(n, 3)) * np.array(flow.size) + flow.box(0.0)[0]
    res = simulate(x0, p0, fiber=fiber, flow=flow, viscosity=1.0, t_end=t_end, interactions=OFF,
                   control=StepControl(max_strain=0.05), output=OutputControl(n_out=13, snapshot_every=1))
    exact = isotropic_average(kind, flow.rate, fiber.effective_aspect_ratio, res.t)
    for (t, _, p), Ae, As in zip(res.snapshots, exact, res.A):
        pp = np.einsum("ni,nj->nij", p, p)
        sigma = pp.std(axis=0) / np.sqrt(n) + 1e-12
        z = np.abs(As - Ae) / sigma
        assert z.max() < 4.5, f"{kind}, t = {t:.2f} s: A off the exact Jeffery average by {z.max():.1f} sigma"
    assert np.abs(res.A[-1] - res.A[0]).max() > 0.1, "the flow did not change A: the test would be empty"
