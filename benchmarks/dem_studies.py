"""The seed paper's section 3.2 studies at sizes that run here: A(t) over Hencky strain in
planar elongation for several rates, fiber lengths, volume fractions and viscosities.

Run: ``python benchmarks/dem_studies.py [--out DIR] [--study rate length ...] [--quick]`` (default
``out/benchmarks/dem_studies``)
(on the shared 2-core machine: the length study about 27 min, 22.5 of them its 1500 um run of
5500 fibers; the others about 10 min). Writes per run the virtual
test outputs (CSV, layer CSV, PNG, VTK) under ``OUT/<study>/<label>/``, one plot per study
(``OUT/<study>.png``: A11, A22, A33 over strain for each variant; for the random-RVE studies
also each run's own fibers without interactions and the difference) and ``OUT/summary.csv``
(A at Hencky strain 0.5, 1 and 2 per run, replicas also pooled; with the free fibers' A11 and
the interactions' share ``dA11_interactions`` where the run has a t = 0 snapshot).

Base case: ``cases/dem/study_base.toml`` (seed Table 6 fibers, 250 x 10 um, A11 = A33 = 0.45,
Hencky strain 2). Differences to the paper, forced by size:

* volume fractions 3.9, 8, 13, 18, 25 and 30 % (seed Table 5), random RVEs of the growth
  migration (``method = "grow"``; 30 % with 60 jam recoveries) in a 600 x 600 x 500 um region
  (357-2751 fibers), not the seed's 2.5 mm^2 x 3 mm (1490-11459 fibers);
* the fiber-length study (250, 800, 1500 um at d = 10 um, l/d = 25, 80, 150) keeps the volume
  fraction, as the paper did, but at 2.5 %, not the base case's 3.9 % (the paper does not state
  its value; its Table 4 run has 3.9 % at l/d = 107): at l/d = 150, 3.9 % is phi l/d = 5.9,
  above the contact-limited density of random rods (about 5.4 isotropic), and the random
  ``grow`` RVE does not pack it here (separation 0.39-0.66 d after 25000-30000
  iterations in 2.4 l x 0.6-1.0 l x 1.2-2 l regions with correlation length 1.5 or 3 l; 0.55 d
  and still creeping after 8500 iterations, 150 s, in the 2.4 l x 1.6 l x 2 l region); at
  2.5 % (phi l/d = 3.75) it packs in 19 s (5500 fibers). The region is the base case's in
  units of l (2.4 l x 1.6 l x 2 l, walls 0.8 l away; the x edge exceeds 2 (l + d + delta_lub
  + skin) at every length), random RVEs with the same generator settings for all lengths
  (correlation length 3 l, no independent share), and 16 / 2 / 1 seeds (153 / 1565 / 5500
  fibers each) pooled by fiber count. Each run is compared with its own fibers without
  interactions: Jeffery alone gives nearly the same A(t) for all three lengths (xi = 0.993,
  0.9991, 0.9997), so what differs is the interactions' share;
* the viscosity study runs at 8 % instead of 18 % (rate 0.5 1/s as in the paper).
"""

import argparse
import copy
import csv
import os
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from moldfiber.pipeline.dem import run_virtual_test
from moldfiber.solvers.dem.jeffery import elongation_orbit
from moldfiber.pipeline.dem import load_case

BASE = Path(__file__).resolve().parents[1] / "cases" / "dem" / "study_base.toml"


#: the fiber-length study: one volume fraction for all lengths (the paper kept it constant), the
#: base case's region shape and wall clearance in units of l, random RVEs (``method = "grow"``)
#: with the same generator settings for all lengths, and several seeds for the shorter fibers
#: (the region in units of l holds 9.8 vf (l/d)^2 fibers: 153, 1565, 5500 here)
LENGTH_VF = 0.025
LENGTH_SHAPE = (2.4, 1.6, 2.0)
LENGTH_CLEARANCE = 0.8
LENGTHS = ((2.5e-4, 16), (8e-4, 2), (1.5e-3, 1))   # (l in m, seeds)
LENGTH_GROW = dict(xi=3.0, beta=0.0)


def _length_case(base, length, seed=1):
    """The base case with fiber length l, the region ``LENGTH_SHAPE`` l, the walls
    ``LENGTH_CLEARANCE`` l from it, at the volume fraction ``LENGTH_VF`` (random RVE, seed)."""
    c = copy.deepcopy(base)
    c["fiber"]["length"] = length
    c["rve"].update(size=[k * length for k in LENGTH_SHAPE], volume_fraction=LENGTH_VF, method="grow",
                    seed=seed, wall_clearance=LENGTH_CLEARANCE * length, **LENGTH_GROW)
    return c


def _vf_case(var, vf):
    """A random grow RVE in 600 x 600 x 500 um at volume fraction vf; 30 % needs the jam
    recoveries' long settings (seed 1: 330 s at load 3.3)."""
    c = var(rve__volume_fraction=vf, rve__method="grow", rve__size=[6.0e-4, 6.0e-4, 5.0e-4])
    if vf > 0.27:
        c["rve"].update(attempts=1, max_recoveries=60, max_iter=200_000)
    return c


def _with(case, **interactions):
    case.setdefault("interactions", {}).update(interactions)
    return case


def studies(base):
    """{study: [(label, case dict)]}."""
    def var(**kw):
        c = copy.deepcopy(base)
        for path, v in kw.items():
            t, k = path.split("__")
            c[t][k] = v
        return c

    return {
        "rate": [(f"rate {r:g} 1/s", var(flow__rate=r)) for r in (1.0, 100.0)],
        # a list of cases: replicas (seeds) of one variant, pooled in the plot
        "length": [(f"l = {l * 1e6:.0f} um", [_length_case(base, l, s) for s in range(1, ns + 1)])
                   for l, ns in LENGTHS],
        "volume_fraction": [(f"vf {100 * v:.1f} %", _vf_case(var, v)) for v in (0.039, 0.08, 0.13, 0.18, 0.25, 0.30)],
        "viscosity": [(f"mu {m:.0f} Pa s", var(flow__viscosity=m, flow__rate=0.5, rve__volume_fraction=0.08))
                      for m in (300.0, 600.0, 900.0, 1200.0)],
        # the default contact stiffness scales with mu x rate, which makes the model exactly
        # invariant to both in strain units; a fixed stiffness (the default's value at 900 Pa s,
        # 0.5 1/s) is what can make the viscosity matter, as in the paper
        "viscosity_fixed_kn": [(f"mu {m:.0f} Pa s, k_n fixed",
                                _with(var(flow__viscosity=m, flow__rate=0.5, rve__volume_fraction=0.08),
                                      contact_stiffness=_default_kn(base, 900.0, 0.5)))
                               for m in (300.0, 600.0, 900.0, 1200.0)],
    }


def _default_kn(case, viscosity, rate):
    """The default contact stiffness (N/m) of the case's fibers at this viscosity and rate."""
    from moldfiber.solvers.dem import InteractionParams

    return InteractionParams().resolved(load_case(case)["fiber"], viscosity, rate).contact_stiffness


def _free_fibers(case, res):
    """The diagonal of A (len(res.t), 3) of the run's own initial fibers without interactions
    (exact Jeffery orbits in planar elongation) at the output times, or None (no t = 0
    snapshot, or shear). A random RVE whose directions are correlated has few independent
    domains, so its fourth moments, hence A(t), differ from seed to seed although A(0) is the
    target; the difference to its own free fibers is the interactions' share."""
    if case["flow"]["kind"] != "elongation" or not res.snapshots or res.snapshots[0][0] != 0.0:
        return None
    p0 = np.asarray(res.snapshots[0][2])
    if p0.shape[0] != res.stats["n_fibers"]:   # chains: the snapshots hold segments
        return None
    xi, rate = load_case(case)["fiber"].xi, case["flow"]["rate"]
    P = elongation_orbit(p0, rate, xi, res.t)
    return np.einsum("tni,tni->ti", P, P) / len(p0)


def pooled(runs):
    """Replicas of one variant pooled by fiber count: (strain, diag A (T, 3), diag A of the free
    fibers (T, 3) or None, fibers). The replicas share their output strains."""
    n = np.array([r.stats["n_fibers"] for r, _ in runs], float)
    A = sum(w * np.diagonal(r.A, axis1=1, axis2=2) for w, (r, _) in zip(n, runs)) / n.sum()
    free = None if any(f is None for _, f in runs) else sum(w * f for w, (_, f) in zip(n, runs)) / n.sum()
    return runs[0][0].strain, A, free, int(n.sum())


def plot_study(path, name, variants):
    """A_ii over strain per variant ``(label, [(Result, free diag A or None)])``; where every
    variant has its free fibers, their A11 and A33 (thin) and a second panel with the interactions'
    share of A11 (DEM minus free fibers, pooled over the replicas, with each replica as a dot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with_free = all(f is not None for _, runs in variants for _, f in runs)
    fig, axes = plt.subplots(1, 2 if with_free else 1, figsize=(11 if with_free else 6.5, 4.5), squeeze=False)
    ax = axes[0, 0]
    styles = ["-", "--", ":", "-."]
    for k, (label, runs) in enumerate(variants):
        e, A, free, n = pooled(runs)
        tag = f"{label} ({n} fibers)" if len(runs) == 1 else f"{label} ({len(runs)} RVEs, {n} fibers)"
        for i, c in enumerate(("C0", "C1", "C2")):
            ax.plot(e, A[:, i], c, ls=styles[k % 4], label=f"A{i + 1}{i + 1}, {tag}" if i == 0 else None)
        if with_free:
            for i, c in ((0, "C0"), (2, "C2")):
                ax.plot(e, free[:, i], c, ls=styles[k % 4], lw=0.6, alpha=0.6)
    ax.set_xlabel("Hencky strain (-)")
    ax.set_ylabel("A_ii (-): A11 blue, A22 orange, A33 green")
    ax.set_ylim(0, 1)
    ax.set_title(f"planar elongation: {name}" + (" (thin: own fibers without interactions)" if with_free else ""),
                 fontsize=9)
    ax.legend(fontsize=7)
    if with_free:
        ax = axes[0, 1]
        for k, (label, runs) in enumerate(variants):
            e, A, free, _ = pooled(runs)
            ax.plot(e, A[:, 0] - free[:, 0], f"C{k + 3}", ls=styles[k % 4], label=label)
            for r, f in runs:
                ax.plot(r.strain[::4], r.A[::4, 0, 0] - f[::4, 0], ".", color=f"C{k + 3}", ms=3, alpha=0.5)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlabel("Hencky strain (-)")
        ax.set_ylabel("A11 - A11 of the free fibers (-)")
        ax.set_title("the interactions' share (line: pooled, dots: each RVE)", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _row(name, label, st, strain, A, free, seconds, seed=None):
    row = dict(study=name, label=label, seed="" if seed is None else seed, fibers=st["n_fibers"],
               volume_fraction=st["volume_fraction"], steps=st["steps"], seconds=round(seconds, 1))
    for e in (0.5, 1.0, 2.0):
        if e > strain[-1] + 1e-9:
            continue
        k = int(np.argmin(np.abs(strain - e)))
        for i in range(3):
            row[f"A{i + 1}{i + 1}@{e:g}"] = round(float(A[k, i]), 4)
        if free is not None:   # the interactions' share: DEM minus the same fibers without them
            row[f"A11_free@{e:g}"] = round(float(free[k, 0]), 4)
            row[f"dA11_interactions@{e:g}"] = round(float(A[k, 0] - free[k, 0]), 4)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/benchmarks/dem_studies",
                    help="output folder (default out/benchmarks/dem_studies)")
    ap.add_argument("--study", nargs="*", default=None,
                    help="subset of: rate length volume_fraction viscosity viscosity_fixed_kn")
    ap.add_argument("--quick", action="store_true",
                    help="half the region height (half the fibers) and Hencky strain 1 instead of 2")
    args = ap.parse_args(argv)
    base = tomllib.loads(BASE.read_text())
    if args.quick:
        base["rve"]["size"][1] *= 0.5
        base["flow"]["strain"] = 1.0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, variants in studies(base).items():
        if args.study and name not in args.study:
            continue
        done = []
        for label, cases in variants:
            cases = cases if isinstance(cases, list) else [cases]
            runs = []
            for case in cases:
                if args.quick:
                    case["flow"]["strain"] = 1.0
                tag = label.replace(" ", "_").replace("/", "").replace("%", "pc").replace("=", "")
                seed = case["rve"].get("seed") if len(cases) > 1 else None
                if seed is not None:
                    tag += f"_seed{seed}"
                load0 = os.getloadavg()[0]
                t0 = time.perf_counter()
                res = run_virtual_test(case, out / name / tag)
                wall = time.perf_counter() - t0
                free = _free_fibers(case, res)
                runs.append((res, free))
                row = _row(name, label, res.stats, res.strain, np.diagonal(res.A, axis1=1, axis2=2), free, wall, seed)
                row.update(load=round(0.5 * (load0 + os.getloadavg()[0]), 2))
                rows.append(row)
                print(row, flush=True)
            if len(runs) > 1:   # the replicas pooled by fiber count
                e, A, free, n = pooled(runs)
                st = dict(n_fibers=n, volume_fraction=np.mean([r.stats["volume_fraction"] for r, _ in runs]),
                          steps=sum(r.stats["steps"] for r, _ in runs))
                row = _row(name, label, st, e, A, free, sum(float(r["seconds"]) for r in rows[-len(runs):]),
                           f"pooled {len(runs)}")
                rows.append(row)
                print(row, flush=True)
            done.append((label, runs))
        plot_study(out / f"{name}.png", name, done)
    path = out / "summary.csv"
    if args.study and path.exists():   # keep the rows of the studies not run this time
        with path.open(newline="") as f:
            rows = [r for r in csv.DictReader(f) if r["study"] not in args.study] + rows
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, restval="")
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    sys.exit(main())
