"""Two-fiber interactions: lubrication approach h(t) and the Coulomb sliding limit."""

import numpy as np
import pytest

from moldfiber.solvers.dem import FiberSpec, InteractionParams, OutputControl, StepControl, Unbounded, simulate
from moldfiber.solvers.dem.hydro import drag_coefficients

# parallel kernels on small inputs slow down many-fold on the shared cores (conftest)
pytestmark = pytest.mark.usefixtures("one_numba_thread")

MU = 1.0  # Pa s
FIBER = FiberSpec(length=2e-4, diameter=1e-5, aspect_model="geometric")
STILL = Unbounded(L=np.zeros((3, 3)))


def _crossed(angle, gap):
    """Fiber 0 along x at the origin, fiber 1 at height d + gap crossing it at ``angle``."""
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, FIBER.diameter + gap]])
    p = np.array([[1.0, 0.0, 0.0], [np.cos(angle), np.sin(angle), 0.0]])
    return x, p


def _t_of_h(h, h0, F, K, zperp, dlub):
    """Analytic time to reach gap h under +-F (N) along the common normal: from
    ``dh/dt = -2F/(zperp + 2 K (1/h - 1/dlub))`` with both fibers free."""
    return ((zperp - 2 * K / dlub) * (h0 - h) + 2 * K * np.log(h0 / h)) / (2 * F)


def _pushed_together(angle):
    """Crossed fibers at 0.8 delta_lub pushed together by +-F = 1 nN for the analytic time to reach
    4 delta_sur: (ip, resolved ip, h0, F, K, zperp, t_end, x, p, force)."""
    ip = InteractionParams(friction=0.0)
    r = ip.resolved(FIBER, MU, 1.0)
    h0, F = 0.8 * r.delta_lub, 1e-9
    K = 6 * np.pi * MU * (FIBER.diameter / 2) ** 2 / np.sin(angle)
    zperp = drag_coefficients(FIBER, MU)[1]
    t_end = _t_of_h(4 * r.delta_sur, h0, F, K, zperp, r.delta_lub)
    x, p = _crossed(angle, h0)
    force = np.array([[0.0, 0.0, F], [0.0, 0.0, -F]])
    return ip, r, h0, F, K, zperp, t_end, x, p, force


@pytest.mark.parametrize("angle", [np.pi / 2, np.pi / 6])
def test_crossed_fibers_follow_the_analytic_lubrication_approach(angle):
    ip, r, h0, F, K, zperp, t_end, x, p, force = _pushed_together(angle)
    res = simulate(x, p, fiber=FIBER, flow=STILL, viscosity=MU, t_end=t_end, interactions=ip, external_force=force,
                   control=StepControl(gap_fraction=0.02), output=OutputControl(n_out=41, snapshot_every=1))
    h = np.array([s[1][1, 2] - s[1][0, 2] - FIBER.diameter for s in res.snapshots])
    t_ref = _t_of_h(h[1:], h0, F, K, zperp, r.delta_lub)
    err = np.max(np.abs(t_ref - res.t[1:])) / t_end
    assert err < 0.01, f"h(t) off the analytic lubrication approach by {err:.2%} of the run time"
    # the lubrication really slowed the approach: free drag alone would have closed the gap earlier
    assert t_end > 1.3 * (h0 - 4 * r.delta_sur) * zperp / (2 * F)


def _slide_velocity(ratio, mu_f=0.3):
    kn, Fn = 2e-3, 1e-9
    ip = InteractionParams(friction=mu_f, contact_stiffness=kn)
    r = ip.resolved(FIBER, MU, 1.0)
    h_eq = r.delta_sur - Fn / kn  # equilibrium overlap of the normal spring (mechanical regime)
    assert h_eq < -r.delta_sur
    x, p = _crossed(np.pi / 2, h_eq)
    Ft = ratio * mu_f * Fn
    force = np.array([[-Ft, 0.0, Fn], [Ft, 0.0, -Fn]])
    res = simulate(x, p, fiber=FIBER, flow=STILL, viscosity=MU, t_end=0.2, interactions=ip, external_force=force,
                   output=OutputControl(n_out=3, snapshot_every=1))
    return (res.snapshots[-1][1][1, 0] - res.snapshots[-1][1][0, 0] - 0.0) / 0.2, Ft, Fn


def test_sliding_starts_at_the_coulomb_limit():
    zpar, zperp = drag_coefficients(FIBER, MU)[:2]
    mob = 1 / zpar + 1 / zperp  # relative mobility: fiber 1 moves across its axis, fiber 0 along its own
    free = 0.3 * 1e-9 * mob     # sliding speed scale mu_f Fn mob
    for ratio in (0.5, 0.95):
        v, Ft, Fn = _slide_velocity(ratio)
        assert abs(v) < 0.02 * free, f"F_t/(mu F_n) = {ratio}: slides at {v:.3e} m/s (stick expected)"
    for ratio in (1.2, 2.0):
        v, Ft, Fn = _slide_velocity(ratio)
        ref = (Ft - 0.3 * Fn) * mob
        assert v == pytest.approx(ref, rel=0.03), f"F_t/(mu F_n) = {ratio}: {v:.4e} vs Coulomb {ref:.4e} m/s"


def test_nearly_parallel_fibers_pressed_together_settle_parallel_at_the_spring_gap():
    """Two fibers 0.01 rad apart in the plane of their axes (tilted by -+0.005 rad from x), pressed
    together by +-F along y at the centres. Static balance with a contact at each end of the overlap: forces
    ``2 k_n (delta_sur - h) = F`` and torques ``k_n (delta_sur - h_1) = k_n (delta_sur - h_2)``,
    so both end gaps settle at ``h = delta_sur - F / (2 k_n)`` and the fibers turn parallel.
    (With one contact at the closest point they pivot about it and pass through each other.)"""
    kn = 1.0
    ip = InteractionParams(friction=0.0, contact_stiffness=kn)
    r = ip.resolved(FIBER, MU, 1.0)
    F = kn * r.delta_sur  # expected gap: delta_sur / 2
    eps, d, hl = 0.01, FIBER.diameter, FIBER.length / 2
    x = np.array([[0.0, 0.0, 0.0], [0.0, d + 0.1 * d, 0.0]])
    p = np.array([[np.cos(eps / 2), -np.sin(eps / 2), 0.0], [np.cos(eps / 2), np.sin(eps / 2), 0.0]])
    force = np.array([[0.0, F, 0.0], [0.0, -F, 0.0]])
    res = simulate(x, p, fiber=FIBER, flow=STILL, viscosity=MU, t_end=1.5, interactions=ip, external_force=force,
                   output=OutputControl(n_out=11))
    xe, pe = res.x, res.p
    gaps = []
    for s in (-hl, hl):  # gap at each end of fiber 0, measured to fiber 1's axis
        q = xe[0] + s * pe[0] - xe[1]
        gaps.append(np.linalg.norm(q - (q @ pe[1]) * pe[1]) - d)
    expected = r.delta_sur - F / (2 * kn)
    assert np.allclose(gaps, expected, atol=0.02 * r.delta_sur), (np.array(gaps) / r.delta_sur, expected / r.delta_sur)
    assert np.linalg.norm(np.cross(pe[0], pe[1])) < 1e-3 * eps
    assert np.all(res.min_gap[1:] > 0.0)


def test_nearly_parallel_fibers_crossing_in_the_middle_stop_at_the_spring_gap():
    """Two fibers crossing at 0.05 rad (below min_sin_angle = 0.1), one above the other in z,
    pressed together by +-F along z at the centres. Their closest points are the centres; the
    overlap's ends are 0.45 d apart sideways, so contacts at the ends alone see gaps > 0.1 d with
    normals nearly in the plane of the axes and let the middle pass through (the Table 6 run's
    overlaps: -0.3 d by strain 0.7). Static balance of the weighted middle contact:
    ``k_n (delta_sur - h) = F``, so the closest gap settles at ``delta_sur - F / k_n``; checked
    by brute-force sampling of the two segments."""
    from moldfiber.solvers.dem.geometry import segment_distance_brute

    kn = 1.0
    ip = InteractionParams(friction=0.0, contact_stiffness=kn)
    r = ip.resolved(FIBER, MU, 1.0)
    F = 0.5 * kn * r.delta_sur  # expected gap: delta_sur / 2
    eps, d, hl = 0.05, FIBER.diameter, FIBER.length / 2
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, d + 0.1 * d]])
    p = np.array([[np.cos(eps / 2), -np.sin(eps / 2), 0.0], [np.cos(eps / 2), np.sin(eps / 2), 0.0]])
    force = np.array([[0.0, 0.0, F], [0.0, 0.0, -F]])
    res = simulate(x, p, fiber=FIBER, flow=STILL, viscosity=MU, t_end=1.5, interactions=ip, external_force=force,
                   output=OutputControl(n_out=31, snapshot_every=1))
    gaps = np.array([segment_distance_brute(xs[0], ps[0], xs[1], ps[1], hl, n=801) - d for _, xs, ps in res.snapshots])
    expected = r.delta_sur - F / kn
    assert np.all(gaps > expected - 0.05 * r.delta_sur), gaps / r.delta_sur
    assert abs(gaps[-1] - expected) < 0.05 * r.delta_sur, (gaps[-1] / r.delta_sur, expected / r.delta_sur)
    assert all(xs[1, 2] > xs[0, 2] for _, xs, _ in res.snapshots)  # fiber 1 stays above
    assert np.all(res.min_gap[1:] > 0.0), res.min_gap / r.delta_sur


def _approach(angle, n_steps, implicit):
    """Crossed fibers pushed together from 0.8 delta_lub for the analytic time to reach 4 delta_sur
    in ``n_steps`` equal steps; returns (t, h) at every step and the analytic h at those times."""
    ip, r, h0, F, K, zperp, t_end, x, p, force = _pushed_together(angle)
    res = simulate(x, p, fiber=FIBER, flow=STILL, viscosity=MU, t_end=t_end, interactions=ip, external_force=force,
                   control=StepControl(gap_fraction=1e3, max_dt=t_end / n_steps, implicit_films=implicit),
                   output=OutputControl(n_out=n_steps + 1, snapshot_every=1))
    assert res.stats["steps"] == n_steps
    h = np.array([s[1][1, 2] - s[1][0, 2] - FIBER.diameter for s in res.snapshots])
    hh = np.geomspace(r.delta_sur, h0, 20001)
    h_ref = np.interp(res.t, _t_of_h(hh, h0, F, K, zperp, r.delta_lub)[::-1], hh[::-1])
    return res.t, h, h_ref


@pytest.mark.parametrize("angle", [np.pi / 2, np.pi / 6])
def test_implicit_films_converge_to_the_analytic_approach_at_first_order(angle):
    """The film resistance at the end-of-step gap (backward Euler in h, ``StepControl.implicit_films``)
    against the analytic h(t) with 16 to 128 equal steps: the error of the final gap (4 delta_sur)
    halves with the step (observed order 0.85-1.15) and the film ends above the exact gap; the
    explicit resistance (at the start-of-step gap) ends below it."""
    errs = []
    for n in (16, 32, 64, 128):
        _, h, h_ref = _approach(angle, n, True)
        assert h[-1] > h_ref[-1], "the implicit film was expected to close slower than the exact one"
        assert np.max(np.abs(h - h_ref)) < 0.03 * h_ref[0]
        errs.append((h[-1] - h_ref[-1]) / h_ref[-1])
    order = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((order > 0.85) & (order < 1.15)), (errs, order)
    assert errs[-1] < 0.03, errs
    _, h, h_ref = _approach(angle, 8, False)
    assert h[-1] < h_ref[-1], "the explicit film was expected to overshoot the exact gap"


def test_an_implicit_film_cannot_overshoot_in_one_long_step():
    """One step ten film time constants long (tau = K / F): the explicit resistance at the start gap
    would move the fiber through the gap and far beyond (h_1 = h_0 (1 - 10) < 0); the implicit one
    stops at the contact spring, above -delta_sur."""
    ip = InteractionParams(friction=0.0)
    r = ip.resolved(FIBER, MU, 1.0)
    h0, F = 0.2 * r.delta_lub, 1e-9
    K = 6 * np.pi * MU * (FIBER.diameter / 2) ** 2
    x, p = _crossed(np.pi / 2, h0)
    force = np.array([[0.0, 0.0, F], [0.0, 0.0, -F]])
    for implicit, check in ((True, lambda g: g > -r.delta_sur), (False, lambda g: g < -r.delta_sur)):
        res = simulate(x, p, fiber=FIBER, flow=STILL, viscosity=MU, t_end=10 * K / F, interactions=ip,
                       external_force=force,
                       control=StepControl(gap_fraction=1e3, max_move=1e3, max_dt=10 * K / F,
                                           implicit_films=implicit),
                       output=OutputControl(n_out=2, snapshot_every=1))
        h = res.snapshots[-1][1][1, 2] - res.snapshots[-1][1][0, 2] - FIBER.diameter
        assert res.stats["steps"] == 1 and check(h), (implicit, h / r.delta_sur)


def test_a_fast_pair_beyond_the_lubrication_cut_off_cannot_jump_through_in_one_step():
    """Crossed fibers 2 d apart (beyond delta_lub = 0.5 d, no interaction yet) driven together by a
    force that closes 20 d in the one step max_dt allows (no other limit binds: max_move 1e3). The
    gap rule on listed pairs beyond the cut-off shortens the step, the film then takes over and the
    pair settles at the spring gap; without that rule the first step would put one fiber through the
    other."""
    ip = InteractionParams(friction=0.0)
    r = ip.resolved(FIBER, MU, 1.0)
    d = FIBER.diameter
    zperp = drag_coefficients(FIBER, MU)[1]
    F = 1e-9
    t_end = 20 * d * zperp / (2 * F)  # free approach of 20 d
    x, p = _crossed(np.pi / 2, 2 * d)
    force = np.array([[0.0, 0.0, F], [0.0, 0.0, -F]])
    res = simulate(x, p, fiber=FIBER, flow=STILL, viscosity=MU, t_end=t_end, interactions=ip, external_force=force,
                   control=StepControl(max_move=1e3, max_dt=t_end), output=OutputControl(n_out=2, snapshot_every=1))
    h = res.snapshots[-1][1][1, 2] - res.snapshots[-1][1][0, 2] - d
    assert res.stats["limit_far"] >= 1
    assert res.x[1, 2] > res.x[0, 2], "fiber 1 passed through fiber 0"
    assert -r.delta_sur < h < r.delta_sur, h / r.delta_sur


def test_a_fast_fiber_beyond_the_cut_off_from_a_wall_cannot_jump_through_it():
    """The same for a fiber end and a wall: a fiber tilted 0.1 rad out of the z = 0 wall's plane, its
    lower end 2 d above the wall, pushed at -F in z by a force that closes 20 d in one step."""
    from moldfiber.solvers.dem import PlanarElongation

    ip = InteractionParams(friction=0.0, contact_stiffness=16.0)  # the default at 1 1/s; the flow is nearly still
    r = ip.resolved(FIBER, MU, 1.0)
    d, a, hl = FIBER.diameter, FIBER.diameter / 2, FIBER.length / 2
    zperp = drag_coefficients(FIBER, MU)[1]
    F = 1e-9
    t_end = 20 * d * zperp / F
    tilt = 0.1
    p = np.array([[np.cos(tilt), 0.0, np.sin(tilt)]])
    x = np.array([[0.0, 0.0, a + 2 * d + hl * np.sin(tilt)]])
    flow = PlanarElongation(rate=1e-9, size=(6e-4, 1e-3, 5e-4))
    res = simulate(x, p, fiber=FIBER, flow=flow, viscosity=MU, t_end=t_end, interactions=ip,
                   external_force=np.array([[0.0, 0.0, -F]]),
                   control=StepControl(max_move=1e3, max_dt=t_end, max_strain=1.0), output=OutputControl(n_out=2))
    end_gap = (res.x[:, 2] - hl * np.abs(res.p[:, 2]) - a)[0]
    assert res.stats["limit_far"] >= 1
    assert end_gap > -r.delta_sur, end_gap / r.delta_sur
