"""One home for the numba settings of every kernel in moldfiber.

Kernels take only arrays and scalars. ``jit`` is for serial point kernels,
``pjit`` for the field loops that run over points with ``prange``.
``fastmath`` stays off: the kernels are checked against their numpy twins
to 1e-12 and reassociation would cost reproducibility for little speed.
Every kernel releases the GIL (``nogil``): the orientation transport runs in
a worker thread beside the fill loop (see :mod:`moldfiber.solvers.transport.run`);
the ``omp`` threading layer numba picks here is safe for parallel kernels
called from two threads at once.
"""

import numba

jit = numba.njit(cache=True, fastmath=False, error_model="numpy", nogil=True)
#: small helpers called per pair from a kernel, inlined into it (numba IR): a call of a compiled
#: function that takes arrays costs their reference counting, about 100 ns, more than the helper
ijit = numba.njit(cache=True, fastmath=False, error_model="numpy", nogil=True, inline="always")


def pjit(func):
    """Compile a parallel field kernel (``prange`` over points)."""
    return numba.njit(cache=True, parallel=True, fastmath=False, error_model="numpy", nogil=True)(func)


prange = numba.prange


def set_threads(n: int | None) -> int:
    """Set the number of numba threads (None: all cores); return the previous count."""
    old = numba.get_num_threads()
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS if n is None else int(n))
    return old
