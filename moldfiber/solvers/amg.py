"""Smoothed-aggregation AMG hierarchies that are the same on every run.

pyamg's setup draws random numbers from numpy's global generator, unseeded (the
start vector of the spectral-radius estimate behind the Jacobi prolongation
smoother), so two setups of one matrix give different prolongators and the
preconditioned solves differ at their tolerance from run to run.
:func:`smoothed_aggregation` runs the setup with that generator seeded and gives
the caller's generator state back afterwards.
"""

import threading

import numpy as np

__all__ = ["smoothed_aggregation", "AMG_SEED"]

#: Seed of numpy's global generator during an AMG setup.
AMG_SEED = 0

_LOCK = threading.Lock()   # the global generator is shared: one seeded setup at a time


def smoothed_aggregation(A, **kwargs):
    """``pyamg.smoothed_aggregation_solver(A, **kwargs)`` with numpy's global generator seeded by
    :data:`AMG_SEED` during the setup (the caller's generator state is restored)."""
    import pyamg

    with _LOCK:
        state = np.random.get_state()
        np.random.seed(AMG_SEED)
        try:
            return pyamg.smoothed_aggregation_solver(A, **kwargs)
        finally:
            np.random.set_state(state)
