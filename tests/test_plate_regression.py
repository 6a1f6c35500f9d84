"""Regression guard on the plate's through-thickness profiles at pos1..pos3, plus physics it must show.

The stored reference ``tests/data/plate_profiles_regression.csv`` is
moldfiber's own output (a REGRESSION GUARD, not an independent reference),
regenerated with ``python tests/plate_regression.py``. Tolerance 5e-3 on every
component of A: the Gauss-Seidel solves stop at updates
below tol = 1e-5 per node-layer (the default), and the profiles at tol 1e-4,
1e-5 and 1e-6 differ by at most 2.9e-3 (pos3, filled last) — an upper bound
for run-to-run and platform differences, which perturb the iterations less;
one mesh refinement (2 -> 1.4 mm) moves them by 8-9e-3, so a change of the
model, the kinematics or the discretisation is caught (the seed's Table 8
RMSDs between models are 0.06-0.13).
"""

import numpy as np
import pytest

from plate_regression import COLUMNS, REFERENCE, read_reference, run

TOL = 5e-3


@pytest.fixture(scope="module")
def plate(tmp_path_factory):
    return run(tmp_path_factory.mktemp("plate"))


def test_plate_profiles_match_the_stored_regression_reference(plate):
    _, prof = plate
    ref = read_reference(REFERENCE)
    worst = {}
    for p in ("pos1", "pos2", "pos3"):
        np.testing.assert_allclose(prof[p]["z_over_h"], ref[p]["z_over_h"], atol=1e-9)
        worst[p] = max(np.abs(prof[p][c] - ref[p][c]).max() for c in COLUMNS)
    print("largest |A - A_ref| per position:", worst)
    assert max(worst.values()) < TOL, (worst, "regenerate with python tests/plate_regression.py if intended")


def test_plate_shows_the_shell_core_structure(plate):
    """Shear-aligned shells (A11 along the flow, x) and a transverse core (A22) at the middle position."""
    s, prof = plate
    for p in ("pos2", "pos3"):
        a11, a22, z = prof[p]["a11"], prof[p]["a22"], prof[p]["z_over_h"]
        shell, core = np.abs(z) > 0.3, np.abs(z) < 0.1
        assert a11[shell].min() > 0.6 and a11[core].max() < a11[shell].min() - 0.2, (p, a11)
        assert a22[core].max() > a22[shell].max(), (p, a22)
        # symmetric through the thickness: mirrored layers (A13, A23 change sign)
        np.testing.assert_allclose(a11, a11[::-1], atol=1e-12)
        np.testing.assert_allclose(prof[p]["a13"], -prof[p]["a13"][::-1], atol=1e-12)
    o = s["orientation"]
    assert o["skipped"]["mirrored_layers"] == 10 and o["stats"]["fallbacks"] < 0.01 * o["stats"]["updates"]
