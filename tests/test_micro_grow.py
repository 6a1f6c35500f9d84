"""Random RVEs by growth migration (``generate_rve(method="grow")``): kernels and packings."""

import numpy as np
import pytest

from moldfiber.solvers.dem import FiberSpec
from moldfiber.solvers.dem.chunks import chunk_pairs
from moldfiber.solvers.dem.correlated import correlated_orientations
from moldfiber.solvers.dem.grow import turn_jammed
from moldfiber.solvers.dem.grow_energy import grow_objective
from moldfiber.solvers.dem.neighbours import find_pairs
from moldfiber.solvers.dem.rve import generate_rve, RVESettings

from gradient_check import assert_gradient
from test_micro_rve import _check_packing

pytestmark = pytest.mark.usefixtures("one_numba_thread")

FIBER = FiberSpec(length=2.5e-4, diameter=1e-5)
A_PLANAR = np.diag([0.45, 0.1, 0.45])


def test_chunk_pairs_match_the_cell_list_of_the_dynamics(rng):
    """The chunked cell list lists the same pairs (and image shifts) as the whole-fiber cell list of
    ``neighbours.find_pairs`` (which takes the chunks itself without a Lees-Edwards offset: a nonzero
    offset selects the whole-fiber cells, and with y not periodic it shifts nothing)."""
    n, hl = 400, 1.0
    size, lo = np.array([5.0, 3.0, 2.5]), np.array([-2.5, -1.5, 0.0])
    per = np.array([True, False, False])
    x = lo + rng.uniform(size=(n, 3)) * size
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    i, j, s = find_pairs(x, p, hl, 0.15, lo, size, per, 1e-3)
    a, b, c = chunk_pairs(x, p, hl, 0.15, lo, size, per)
    assert len(i) > 100  # not empty
    ref = {(u, v): w for u, v, w in zip(i, j, s)}
    assert set(zip(a, b)) == set(ref)
    assert max(np.abs(ref[(u, v)] - w).max() for u, v, w in zip(a, b, c)) == 0.0


@pytest.mark.parametrize("align", [0.0, 2.0])
def test_grow_objective_gradient_matches_finite_differences(rng, align):
    """Five overlap points per pair (closest points and the four ends), walls and the orientation
    penalty, the alignment weight of overlapping pairs): analytic gradient against central differences,
    with a nearly parallel overlapping pair."""
    n, hl, a, sep = 12, 1.0, 0.05, 0.3
    size, lo = np.array([2.2, 0.8, 0.6]), np.array([-1.1, -0.4, -0.3])
    per = np.array([0, 0, 0])
    x = lo + rng.uniform(size=(n, 3)) * size
    q = rng.normal(size=(n, 3))
    q[1] = q[0] + 0.01 * rng.normal(size=3)
    x[1] = x[0] + 0.05 * rng.normal(size=3)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    i, j, s = find_pairs(x, q, hl, 0.5, lo, size, per.astype(bool), 0.0)
    At = np.diag([0.5, 0.2, 0.3])
    gx, gq = np.zeros_like(x), np.zeros_like(q)
    E, worst = grow_objective(x, q, i, j, s, hl, a, sep, lo, size, per, At, 0.3, gx, gq, align)
    assert E > 0 and worst > 0.2  # the parallel pair overlaps deeply: the test is not empty
    g2x, g2q = np.zeros_like(x), np.zeros_like(q)
    E0 = grow_objective(x, q, i, j, s, hl, a, sep, lo, size, per, At, 0.3, g2x, g2q, 0.0)[0]
    assert (E > 1.02 * E0) if align else (E == E0), (E, E0)  # the weight acts on crossing pairs
    assert_gradient(lambda: grow_objective(x, q, i, j, s, hl, a, sep, lo, size, per, At, 0.3, g2x, g2q, align)[0],
                    x, q, gx, gq)


def test_correlated_orientations_hit_the_tensor_and_align_locally(rng):
    """mean(p p) = A to round-off; neighbours (closer than xi/4) are aligned, distant fibers are not."""
    n, size = 1500, np.array([6.0, 6.0, 6.0])
    x = rng.uniform(size=(n, 3)) * size
    p = correlated_orientations(A_PLANAR, x, size, np.array([False, False, False]), 1.0, 0.03, rng)
    assert np.abs(p.T @ p / n - A_PLANAR).max() < 1e-10
    i, j = np.triu_indices(n, 1)
    r = np.linalg.norm(x[i] - x[j], axis=1)
    c2 = np.einsum("ij,ij->i", p[i], p[j]) ** 2
    near, far = c2[r < 0.25].mean(), c2[r > 4.0].mean()
    # uncorrelated planar directions with A = diag(0.45, 0.1, 0.45): mean cos^2 = |A|^2 = 0.415
    assert near > 0.8 and abs(far - np.sum(A_PLANAR**2)) < 0.05, (near, far)


def _parallel_neighbour_share(rve, fiber, cut=1.5, deg=2.0):
    """Share of fiber pairs closer than ``cut`` d (axis distance) that are parallel within ``deg``."""
    i, j, _ = chunk_pairs(rve.x, rve.p, fiber.length / 2, cut * fiber.diameter, rve.lo, rve.size, rve.periodic)
    c = np.abs(np.einsum("ij,ij->i", rve.p[i], rve.p[j]))
    return np.mean(c > np.cos(np.radians(deg)))


def test_grown_rve_18_percent_planar_between_walls_is_random_and_reproducible():
    """18 % at l/d = 25 between walls in y and z (825 fibers; the compression SAM jams at 15-17 %
    here): volume fraction, no axis distance below 1.01 d over all pairs (brute force), ends
    inside the walls, A within 2e-3, the same packing from the same seed; and random: few
    neighbour pairs are parallel (the layered RVE's are, within its layers)."""
    kw = dict(fiber=FIBER, size=(6e-4, 3e-4, 5e-4), volume_fraction=0.18, A=A_PLANAR, periodic=(True, False, False),
              settings=RVESettings(method="grow"))
    rve = generate_rve(seed=2, **kw)
    assert len(rve.x) > 800
    assert rve.volume_fraction == pytest.approx(0.18, rel=2.0 / len(rve.x))
    _check_packing(rve, FIBER, A_PLANAR, 0.01 * FIBER.diameter - 1e-12)
    assert np.allclose(rve.lo, [-3e-4, -1.5e-4, 0.0])
    again = generate_rve(seed=2, **kw)
    assert np.array_equal(rve.x, again.x) and np.array_equal(rve.p, again.p)
    layered = generate_rve(fiber=FIBER, size=(6e-4, 6e-4, 5e-4), volume_fraction=0.08, A=A_PLANAR,
                           periodic=(True, False, False), seed=4,
                           settings=RVESettings(method="layers"))
    share, share_layers = _parallel_neighbour_share(rve, FIBER), _parallel_neighbour_share(layered, FIBER)
    assert share < 0.3 and share_layers > 0.6, (share, share_layers)


def test_grow_names_the_jam():
    """A capped run fails with a message that says how far it got and what to change."""
    with pytest.raises(RuntimeError, match=r"jammed at a separation of 0\.\d+ d \(target 1\.0200 d\).*"
                                           r"in 1 attempt\(s\).*raise attempts"):
        generate_rve(fiber=FIBER, size=(6e-4, 3e-4, 5e-4), volume_fraction=0.3, A=A_PLANAR,
                     periodic=(True, False, False), seed=1,
                     settings=RVESettings(method="grow", max_iter=3000, attempts=1))


def _neighbour_cos2(rve, fiber, cut=1.5):
    """Mean cos^2 of the angle between fibers closer than ``cut`` d (uncorrelated: |A|^2)."""
    i, j, _ = chunk_pairs(rve.x, rve.p, fiber.length / 2, cut * fiber.diameter, rve.lo, rve.size, rve.periodic)
    return np.mean(np.einsum("ij,ij->i", rve.p[i], rve.p[j]) ** 2)


BIG = dict(fiber=FIBER, size=(6e-4, 6e-4, 5e-4), A=A_PLANAR, periodic=(True, False, False))
GROW = RVESettings(method="grow")


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(5))
def test_grown_rve_reaches_25_percent_planar_between_walls_for_every_seed(seed):
    """25 % at l/d = 25 between walls in y and z, 2292 fibers in 600 x 600 x 500 um, seeds 0-4
    (8-95 s each; seed 3 needs a second start, seeds 0-2 one jam recovery):
    no axis distance below 1.01 d over all 2.6e6 pairs and periodic images (brute force), ends
    inside the walls, A within 2e-3; random, not layered: few parallel neighbour pairs and a
    neighbour cos^2 between the uncorrelated 0.415 and the layered RVE's 0.998."""
    rve = generate_rve(volume_fraction=0.25, seed=seed, settings=GROW, **BIG)
    assert len(rve.x) == 2292
    assert rve.volume_fraction == pytest.approx(0.25, rel=2.0 / len(rve.x))
    _check_packing(rve, FIBER, A_PLANAR, 0.01 * FIBER.diameter - 1e-12)
    share, c2 = _parallel_neighbour_share(rve, FIBER), _neighbour_cos2(rve, FIBER)
    assert share < 0.1 and 0.5 < c2 < 0.9, (share, c2)


@pytest.mark.slow
def test_grown_rve_25_percent_is_reproducible_through_a_jam_recovery():
    """Seed 1 jams once at 25 % and recovers (fibers turned): the same packing from the same seed."""
    rve = generate_rve(volume_fraction=0.25, seed=1, settings=GROW, **BIG)
    assert rve.stats["recoveries"] >= 1 and rve.stats["turned"] > 0  # the recovery path is exercised
    again = generate_rve(volume_fraction=0.25, seed=1, settings=GROW, **BIG)
    assert np.array_equal(rve.x, again.x) and np.array_equal(rve.p, again.p)


@pytest.mark.slow
def test_grown_rve_reaches_30_percent_planar_between_walls():
    """30 % (seed Table 5's top fraction) at l/d = 25, 2750 fibers in 600 x 600 x 500 um, seed 1
    (several minutes: the growth jams first at 0.50 d; 11 recoveries carry it through):
    the checks of the 25 % test; random: few parallel neighbour pairs, neighbour cos^2 < 0.9."""
    rve = generate_rve(volume_fraction=0.30, seed=1, 
                       settings=RVESettings(method="grow", attempts=1, max_recoveries=60, max_iter=200_000), **BIG)
    assert len(rve.x) == 2750
    assert rve.volume_fraction == pytest.approx(0.30, rel=2.0 / len(rve.x))
    _check_packing(rve, FIBER, A_PLANAR, 0.01 * FIBER.diameter - 1e-12)
    share, c2 = _parallel_neighbour_share(rve, FIBER), _neighbour_cos2(rve, FIBER)
    assert share < 0.1 and 0.5 < c2 < 0.9, (share, c2)


def test_turn_jammed_turns_the_crossing_fiber_into_the_bundle():
    """A fiber crossing a bundle of three parallel fibers (along z, 3 d apart in x) at 78.5 degrees,
    0.5 d off their plane, overlaps each by 0.5 d at separation d: its total overlap is the
    largest, so it alone turns, exactly onto the bundle direction (the principal direction of
    its partners), its sign kept; pairs overlapping by less than tol are left alone."""
    hl, d = 1.0, 0.1
    x = np.array([[-0.3, 0.0, 0.0], [0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, -0.0995, 0.5]])
    p = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [-np.cos(0.2), 0.0, np.sin(0.2)],
                  [1.0, 0.0, 0.0]])  # fiber 4 overlaps the bundle by 0.005 d only: below tol
    lo, size = np.array([-2.0, -1.0, -2.0]), np.array([4.0, 2.0, 4.0])
    q = p.copy()
    n = turn_jammed(x, q, hl, d, lo, size, np.array([False, False, False]), 0.01 * d)
    assert n == 1
    assert np.array_equal(np.delete(q, 3, axis=0), np.delete(p, 3, axis=0))
    assert np.allclose(q[3], [0.0, 0.0, 1.0], atol=1e-12), q[3]  # p3 . e_z > 0: the sign is kept
