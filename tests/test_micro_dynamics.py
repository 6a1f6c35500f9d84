"""Packed elongation runs: no two fibers overlap beyond the contact tolerance (brute force).

A random 18.2 % packing to strain 0.3 (15-20 s) keeps every gap above -0.01 d. The layered
slice is slow (20-30 s on the shared 2 cores): before the weighted closest-point contact of nearly
parallel pairs this slice reached -0.078 d by strain 0.8 (brute force; the run's own record,
from the end contacts, did not see it). The fast twin is
``test_micro_contacts.py::test_nearly_parallel_fibers_crossing_in_the_middle_stop_at_the_spring_gap``.
"""

import numpy as np
import pytest

from moldfiber.solvers.dem import FiberSpec, OutputControl, PlanarElongation, simulate
from moldfiber.solvers.dem.geometry import smallest_axis_distance
from moldfiber.solvers.dem.rve import generate_rve, RVESettings

FIBER = FiberSpec(length=2.5e-4, diameter=1e-5)


def _min_gap_brute(x, p, hl, d, Lx):
    """Smallest surface gap over all pairs, with the periodic images in x (numpy, brute force):
    the axis distance of the closest points minus d, for each pair on its nearest x image."""
    return smallest_axis_distance(x, p, hl, np.array([Lx, 1.0, 1.0]), (True, False, False)) - d


@pytest.fixture(scope="module")
def slice_run():
    """A 600 x 900 x 500 um slice of the Table 6 RVE (layered, 18.2 %, 5 layers of 180 um as there) stretched
    to Hencky strain 1 between approaching walls, as in benchmarks/dem_table6.py."""
    size = np.array([6e-4, 9e-4, 5e-4])
    A = np.diag([0.45, 0.1, 0.45])
    rve = generate_rve(fiber=FIBER, size=size, volume_fraction=0.182, A=A, periodic=(True, False, False), seed=1,
                       settings=RVESettings(method="layers", n_layers=5))
    flow = PlanarElongation(rate=0.05, size=(size[0], size[1] + 4e-4, size[2]))
    res = simulate(rve.x, rve.p, fiber=FIBER, flow=flow, viscosity=900.0, t_end=20.0,
                   output=OutputControl(n_out=6, snapshot_every=1))
    return res, flow


@pytest.mark.slow
def test_packed_elongation_never_overlaps_beyond_the_contact_tolerance(slice_run):
    res, flow = slice_run
    d, hl, tol = FIBER.diameter, FIBER.length / 2, 0.05 * FIBER.diameter
    # the run's own record: the smallest gap over all listed pairs and walls at every step
    assert np.all(res.min_gap[1:] > -tol), f"smallest gaps per output interval {res.min_gap[1:] / d} d"
    assert np.min(res.min_gap[1:]) < 0.01 * d  # contacts really happened
    # independent: all pairs and their x images at every output
    for t, x, p in res.snapshots:
        g = _min_gap_brute(x, p, hl, d, flow.box(t)[1][0])
        assert g > -tol, f"t = {t:.1f} s: brute-force smallest gap {g / d:.4f} d"


@pytest.fixture(scope="module")
def random_run():
    """A random 18.2 % RVE (growth migration, generation gap 0.1 d, 1650 fibers in 600 x 600 x 500
    um, as the seed Table 6 RVE) stretched to Hencky strain 0.3 between approaching walls."""
    size = np.array([6e-4, 6e-4, 5e-4])
    rve = generate_rve(fiber=FIBER, size=size, volume_fraction=0.182, A=np.diag([0.45, 0.1, 0.45]),
                       periodic=(True, False, False), seed=1,
                       settings=RVESettings(method="grow", min_gap=0.1 * FIBER.diameter))
    flow = PlanarElongation(rate=0.05, size=(size[0], size[1] + 4e-4, size[2]))
    res = simulate(rve.x, rve.p, fiber=FIBER, flow=flow, viscosity=900.0, t_end=6.0,
                   output=OutputControl(n_out=4, snapshot_every=1))
    return res, flow


def test_random_packing_in_elongation_keeps_contacts_within_a_hundredth_of_d(random_run):
    """A random packing locks into a contact network that the approaching walls load: with
    k_n = 400 (l/d) mu l rate its contacts compressed to -0.02 d by strain 0.1 on this RVE (and to
    -0.14 d by strain 0.15 on the 13904-fiber Table 6 RVE with a 0.02 d generation gap); the default
    stiffness keeps every gap above -0.01 d (run record and brute force at every output)."""
    res, flow = random_run
    d, hl = FIBER.diameter, FIBER.length / 2
    assert np.all(res.min_gap[1:] > -0.01 * d), f"smallest gaps per output interval {res.min_gap[1:] / d} d"
    assert np.min(res.min_gap[1:]) < 0.02 * d  # contacts really happened
    for t, x, p in res.snapshots:
        g = _min_gap_brute(x, p, hl, d, flow.box(t)[1][0])
        assert g > -0.01 * d, f"t = {t:.1f} s: brute-force smallest gap {g / d:.4f} d"
    assert np.all(np.isfinite(res.A)) and np.allclose(np.trace(res.A, axis1=1, axis2=2), 1.0, atol=1e-12)
