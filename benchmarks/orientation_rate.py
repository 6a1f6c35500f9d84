"""Benchmark: orientation point-rates per second, and integration time against error.

Run: ``python benchmarks/orientation_rate.py [--points 100000 1000000] [--quick]``
(about 1-2 minutes; numba compilation is cached after the first run).

Prints
1. point-rate evaluations per second of ``rate`` for pARD-RSC + IBOF and the
   flow-dependent model and the peers' models (iARD, iARD-RPR, pARD-RPR, Maier-Saupe
   with IBOF), on 1e5 and 1e6 points, one thread and all cores,
   and fiberoripy's single-point rate (IBOF closure + ARD-RSC ODE, the nearest
   model it has) measured in the same run, with the ratio;
2. integration wall time against error (max |A - A_ref| against a
   tight-tolerance dopri5 reference) for every integrator, so a user can pick
   one.
Timings are the best of several repeats (the machine may be shared).

What it prints is also written to ``DIR/orientation_rate.txt`` (``--out DIR``, default
``out/benchmarks/orientation_rate``); ``--quick`` runs a short version.
"""

import argparse
import time
import warnings

import numba
import numpy as np

from moldfiber.solvers.ode import INTEGRATORS, integrate
from moldfiber.io.materials import orientation_sets
from moldfiber.physics.kinetics import resolve
from moldfiber.physics.kernels import rate_field

from _output import add_out, tee

PARD_RSC = {"model": "pard_rsc", "CI": 0.012, "omega": 0.65, "kappa": 0.28}
FLOW_DEP = {"model": "flow_dependent", **orientation_sets("pbt_gf30")}
#: the peers' models (fiberoripy, Moldex3D), with IBOF: their throughput against pARD-RSC's
PEERS = {
    "iard": {"model": "iard", "CI": 0.01, "CM": 0.6},
    "iard_rpr": {"model": "iard_rpr", "CI": 0.01, "CM": 0.6, "alpha": 0.6, "beta": 0.3},
    "pard_rpr": {"model": "pard_rpr", "CI": 0.012, "omega": 0.65, "alpha": 0.6},
    "maier_saupe": {"model": "maier_saupe", "CI": 0.01, "U0": 0.05},
}


def random_field(n, rng, scale=1.0):
    """Random realizable A (weighted fiber dyads) and random traceless L (1/s)."""
    p = rng.normal(size=(n, 8, 3))
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    w = rng.random((n, 8))
    w /= w.sum(axis=1, keepdims=True)
    A = np.einsum("nk,nki,nkj->nij", w, p, p)
    L = scale * rng.normal(size=(n, 3, 3))
    L -= np.trace(L, axis1=1, axis2=2)[:, None, None] / 3.0 * np.eye(3)
    return A, L


def best_time(f, repeats):
    f()
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts)


def bench_rates(points, repeats):
    rng = np.random.default_rng(0)
    nmax = numba.config.NUMBA_NUM_THREADS
    print(f"\n== point-rate evaluations per second ({nmax} cores available) ==")
    print(f"{'model':<16}{'points':>10}{'threads':>9}{'rates/s':>12}{'per core':>12}")
    results = {}
    for name, spec in (("pard_rsc+ibof", PARD_RSC), ("flow_dependent", FLOW_DEP),
                       *((f"{k}+ibof", v) for k, v in PEERS.items())):
        params = {k: v for k, v in spec.items() if k != "model"}
        kin = resolve(spec["model"], "ibof", **params)
        for n in points:
            A, L = random_field(n, rng)
            out = np.empty_like(A)
            for threads in sorted({1, nmax}):
                numba.set_num_threads(threads)
                dt = best_time(lambda: rate_field(A, L, kin.P, kin.closure, kin.flowdep, out), repeats)
                results[(name, n, threads)] = n / dt
                print(f"{name:<16}{n:>10}{threads:>9}{n / dt:>12.3e}{n / dt / threads:>12.3e}")
    numba.set_num_threads(nmax)
    return results


def bench_fiberoripy(repeats):
    try:
        from fiberoripy.closures import compute_closure
        from fiberoripy.orientation import ard_rsc_ode
    except ImportError:
        print("\nfiberoripy not installed (pip install fiberoripy): no peer figure")
        return None
    rng = np.random.default_rng(1)
    A, L = random_field(400, rng)
    D = 0.5 * (L + np.swapaxes(L, 1, 2))
    W = 0.5 * (L - np.swapaxes(L, 1, 2))

    def run():
        for a, d, w in zip(A, D, W):
            ard_rsc_ode(a, compute_closure(a, "IBOF"), d, w, 1.0, b1=0.012, kappa=0.28)

    dt = best_time(run, repeats)
    rate = len(A) / dt
    print(f"\nfiberoripy single-point rate (IBOF closure + ard_rsc_ode, 1 thread): {rate:.3e} rates/s")
    return rate


def bench_integrators(n, strain):
    """Integrate n random points in random flows to a given strain; error vs a tight reference."""
    rng = np.random.default_rng(2)
    A0, L = random_field(n, rng)
    gd = np.sqrt(2.0 * np.sum((0.5 * (L + np.swapaxes(L, 1, 2))) ** 2, axis=(1, 2)))
    L /= gd[:, None, None]  # gamma_dot = 1 1/s at every point: t_end = strain
    kw = {k: v for k, v in PARD_RSC.items()}
    ref = integrate(A0, L, strain, rtol=1e-12, atol=1e-14, **kw)
    print(f"\n== integration time against error: pARD-RSC + IBOF, {n} points, strain {strain:g} ==")
    print(f"{'method':<8}{'setting':<28}{'wall s':>9}{'max err':>10}{'95% err':>10}"
          f"{'steps/pt':>10}{'proj.':>7}")
    settings = [("dopri5", {"rtol": r, "atol": r * 1e-2}) for r in (1e-3, 1e-4, 1e-6, 1e-8, 1e-10)]
    settings += [("rk4", {"n_steps": s}) for s in (20, 50, 100, 200, 500)]
    settings += [("lsoda", {"rtol": r, "atol": r * 1e-2}) for r in (1e-4, 1e-6, 1e-8)]
    assert {m for m, _ in settings} == set(INTEGRATORS)
    rows = []
    for method, opts in settings:
        npts = n if method != "lsoda" else min(n, 20)  # LSODA solves one coupled system: keep it small
        t = time.perf_counter()
        try:
            with warnings.catch_warnings():  # projections are counted in the table
                warnings.simplefilter("ignore", RuntimeWarning)
                A, info = integrate(A0[:npts], L[:npts], strain, method=method, return_info=True,
                                    **opts, **kw)
        except RuntimeError as exc:
            print(f"{method:<8}{str(opts):<22}  failed: {exc}")
            continue
        wall = time.perf_counter() - t
        dev = np.abs(A - ref[:npts]).max(axis=(1, 2))
        err, err95 = dev.max(), np.quantile(dev, 0.95)
        steps = info["steps_total"] / (npts if method == "dopri5" else 1)
        setting = ", ".join(f"{k}={v:g}" for k, v in opts.items())
        label = f"{setting} (N={npts})" if npts != n else setting
        print(f"{method:<8}{label:<28}{wall:>9.3f}{err:>10.2e}{err95:>10.2e}{steps:>10.1f}"
              f"{info['projections']:>7}")
        rows.append((method, setting, wall, err))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="1e5 points, 2 repeats")
    add_out(ap, "orientation_rate")
    args = ap.parse_args()
    with tee(args.out, "orientation_rate.txt"):
        return _run(args)


def _run(args):
    """The benchmark itself (prints its figures)."""
    if args.quick:
        args.points, args.repeats = [100_000], 2
    rates = bench_rates(args.points, args.repeats)
    peer = bench_fiberoripy(args.repeats)
    if peer:
        for (name, n, threads), r in rates.items():
            if threads == 1 and n == max(args.points):
                print(f"  moldfiber {name} (1 thread, {n} points) / fiberoripy: {r / peer:,.0f}x")
    bench_integrators(2000, 50.0)


if __name__ == "__main__":
    main()
