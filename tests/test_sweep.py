"""Sweeps: serial and a local two-worker Dask cluster give the same results."""

import numpy as np
import pytest

from moldfiber.solvers.calibrate import FitSettings, fit_model, make_curve
from moldfiber.solvers.ode import integrate, integrate_history
from moldfiber.pipeline.sweep import Runner, run

SHEAR = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
TASKS = [dict(A0=np.eye(3) / 3, L=SHEAR, t_end=10.0, model="rsc", CI=ci, kappa=k)
         for ci in (0.002, 0.01, 0.03) for k in (0.3, 1.0)]


def test_serial_errors_name_the_task():
    with pytest.raises(RuntimeError, match="sweep task 1 .*model='nope'.*valid models"):
        run(integrate, [TASKS[0], {**TASKS[0], "model": "nope"}], mode="serial")
    with pytest.raises(ValueError, match="valid modes: serial, local"):
        Runner("cloud")


def test_local_two_worker_cluster_matches_serial():
    serial = run(integrate, TASKS, mode="serial")
    t = np.linspace(0, 20, 41)
    A = integrate_history(np.eye(3) / 3, SHEAR, t, model="rsc", CI=0.01, kappa=0.4, rtol=1e-10, atol=1e-12)
    curve = make_curve(t, A, SHEAR)
    kw = dict(model="rsc", fit={"CI": (1e-4, 0.1), "kappa": (0.05, 1.0)},
              settings=FitSettings(popsize=6, maxiter=15, polish=False, uncertainty=None))
    fit_serial = fit_model([curve], **kw)
    with Runner("local", n_workers=2, threads_per_worker=1) as r:
        assert r.n_workers == 2
        dist = r.map(integrate, TASKS)
        fit_dist = fit_model([curve], runner=r, **kw)  # population split over the two workers
        again = fit_model([curve], runner=r, **kw)  # the same objective scattered again (own key)
        assert again.params == fit_dist.params
        with Runner(address=r.client.scheduler.address) as remote:  # connect to an existing scheduler
            assert remote.mode == "address"
            via_address = remote.map(integrate, TASKS[:2])
    for a, b in zip(serial + serial[:2], dist + via_address):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)
    assert fit_dist.params == fit_serial.params and fit_dist.n_evals == fit_serial.n_evals
