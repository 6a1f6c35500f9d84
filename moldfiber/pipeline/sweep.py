"""Sweeps of independent tasks: serial, on an embedded local Dask cluster, or on a scheduler.

A sweep is a function and a list of keyword dicts (DEM runs over seeds,
volume fractions or viscosities; batches of cases; per-curve fits; chunks
of an optimizer population). :class:`Runner` runs them

* ``mode="serial"``: in this process, in order (no Dask needed);
* ``mode="local"`` (default): on a ``distributed.LocalCluster`` of worker
  processes started here and closed afterwards, nothing to set up;
* ``address="tcp://host:8786"``: on an existing Dask scheduler (more machines).

Results come back in task order; a failing task raises ``RuntimeError``
naming its index and keywords. Worker processes run numba with
``threads_per_worker`` threads so that workers do not oversubscribe cores.

Example
-------
>>> from moldfiber.pipeline.sweep import run
>>> run(pow, [{"base": 2, "exp": k} for k in range(4)], mode="serial")
[1, 2, 4, 8]
"""

import logging
import os

__all__ = ["Runner", "run", "MODES"]

MODES = ("serial", "local")
logger = logging.getLogger(__name__)


def _call(func, kwargs):
    return func(**kwargs)


class Runner:
    """Run lists of independent tasks; use as a context manager to reuse one cluster.

    Parameters
    ----------
    mode : {"serial", "local"}
        Ignored when ``address`` or ``client`` is given.
    address : str or None
        Address of an existing Dask scheduler.
    n_workers : int or None
        Worker processes of the local cluster (default: the number of cores).
    threads_per_worker : int
        Threads per worker (also numba's thread count there).
    client : distributed.Client or None
        An existing client (not closed by the runner).
    """

    def __init__(self, mode="local", *, address=None, n_workers=None, threads_per_worker=1, client=None):
        if mode not in MODES:
            raise ValueError(f"unknown sweep mode {mode!r}; valid modes: {', '.join(MODES)} "
                             "(or give address= of a Dask scheduler)")
        if n_workers is not None and int(n_workers) < 1:
            raise ValueError(f"n_workers must be >= 1, got {n_workers}")
        if int(threads_per_worker) < 1:
            raise ValueError(f"threads_per_worker must be >= 1, got {threads_per_worker}")
        self.mode = "client" if client is not None else ("address" if address else mode)
        self._own = False
        self.client, self.cluster = client, None
        if self.mode == "address":
            from distributed import Client

            self.client = Client(address)
            self._own = True
        elif self.mode == "local":
            from distributed import Client, LocalCluster

            n = int(n_workers or os.cpu_count() or 1)
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=int(threads_per_worker), processes=True,
                                        dashboard_address=None,
                                        env={"NUMBA_NUM_THREADS": str(int(threads_per_worker))})
            self.client = Client(self.cluster)
            self._own = True
            logger.info("local Dask cluster: %d worker(s) x %d thread(s)", n, threads_per_worker)

    @property
    def n_workers(self) -> int:
        if self.client is None:
            return 1
        return max(1, len(self.client.scheduler_info()["workers"]))

    def scatter(self, obj):
        """Send a large argument to every worker once; pass the handle in task keywords.

        Each call gets its own key (``hash=False``): equal objects scattered twice
        would share a content key, and releasing the first handle would delete the
        data under the second.
        """
        return obj if self.client is None else self.client.scatter(obj, broadcast=True, hash=False)

    def map(self, func, tasks):
        """``[func(**t) for t in tasks]``, run by this runner, in task order."""
        tasks = list(tasks)
        if not callable(func):
            raise ValueError(f"sweep function must be callable, got {type(func).__name__}")
        bad = [i for i, t in enumerate(tasks) if not isinstance(t, dict)]
        if bad:
            raise ValueError(f"sweep tasks must be dicts of keywords; task(s) {bad} are not")
        if self.client is None:
            out = []
            for i, t in enumerate(tasks):
                try:
                    out.append(func(**t))
                except Exception as exc:
                    raise RuntimeError(f"sweep task {i} ({_brief(t)}) failed: {exc}") from exc
            return out
        futures = [self.client.submit(_call, func, t, pure=False) for t in tasks]
        out = []
        for i, (f, t) in enumerate(zip(futures, tasks)):
            try:
                out.append(f.result())
            except Exception as exc:
                for g in futures[i:]:
                    g.cancel()
                raise RuntimeError(f"sweep task {i} ({_brief(t)}) failed: {exc}") from exc
        return out

    def __call__(self, func, tasks):
        return self.map(func, tasks)

    def close(self):
        if self._own:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
            self._own = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _brief(t):
    s = ", ".join(f"{k}=<array {v.shape}>" if getattr(v, "ndim", 0) else f"{k}={v!r}" for k, v in t.items())
    return s if len(s) < 200 else s[:197] + "..."


def run(func, tasks, *, mode="local", address=None, n_workers=None, threads_per_worker=1, client=None):
    """Run ``func(**t)`` for every dict ``t`` of ``tasks``; see :class:`Runner` for the keywords."""
    with Runner(mode, address=address, n_workers=n_workers, threads_per_worker=threads_per_worker,
                client=client) as r:
        return r.map(func, tasks)
