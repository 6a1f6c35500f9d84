"""Benchmark: run time against eigenvalue-RMSD error of the orientation transport (center-gated disk).

Run: ``python benchmarks/run_time_vs_error.py [--quick] [--repeats 1] [--out DIR]``
(default ``out/benchmarks/run_time_vs_error``)
(full: about 6-9 min on 2 cores, most of it the tight-tolerance references;
``--quick``: 5 settings with 6 layers, under a minute).

Case: :func:`moldfiber.solvers.transport.disk.run_disk_transport`, the center-gated
disk sector with the analytic Hele-Shaw kinematics and the flow-dependent
model (PBT-GF30); error = eigenvalue RMSD of A at the probe radii 5, 10, 20,
30, 40 b and at the run's own layers against the exact layer-wise reference
:func:`~moldfiber.solvers.transport.disk.disk_reference` (same closure).

Settings: a default (n_r=80, 10 layers, 1 step per ring, tol=1e-4, implicit
coupling, IBOF), one factor at a time around it (n_r 20/40/160; 6/20
layers; 2 steps per ring; tol 1e-5/1e-6; split coupling; ORF, hybrid), and
a few combined cheap/accurate corners; not the full Cartesian product.

Wall time is the transport loop only (``wall_time_s``): numba is warmed up
first, and the references, which cost far more than the transport, are
computed once per (closure, layer height) in worker processes before any
timed run and looked up during the runs (checked against a direct call in
the warm-up). Writes ``run_time_vs_error.csv`` and ``.png`` to ``--out``
and prints the table (markdown) and the Pareto-optimal settings.
"""

import argparse
import datetime
import os
import subprocess
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from unittest import mock

import numba
import numpy as np

from moldfiber.io.materials import orientation_sets
from moldfiber.solvers.transport import disk

DEFAULT = {"n_r": 80, "n_layers": 10, "steps_per_ring": 1, "tol": 1e-4, "coupling": "implicit",
           "closure": "ibof"}
SHORT = {"n_r": "n_r", "n_layers": "K", "steps_per_ring": "spr", "tol": "tol", "coupling": "", "closure": ""}
GEOM = {"r0": 2e-3, "R": 45e-3, "b": 1e-3}   # run_disk_transport's defaults (m)
MODEL = {"model": "flow_dependent"}
PARAMS = orientation_sets("pbt_gf30")  # the flow-dependent sets of PBT-GF30
RESULTS = Path("out") / "benchmarks" / "run_time_vs_error"   # under the current folder


def setting(**change):
    """Default setting with ``change`` applied; label lists what differs from the default."""
    unknown = set(change) - set(DEFAULT)
    if unknown:
        raise ValueError(f"unknown setting key(s) {sorted(unknown)}; valid: {sorted(DEFAULT)}")
    s = {**DEFAULT, **change}
    diff = [f"tol={v:.0e}".replace("e-0", "e-") if k == "tol" else f"{SHORT[k]}={v}" if SHORT[k] else str(v)
            for k, v in s.items() if v != DEFAULT[k]]
    return {**s, "label": " ".join(diff) or "default"}


def settings_full():
    one = [setting(n_r=n) for n in (20, 40, 160)] + [setting(n_layers=k) for k in (6, 20)]
    one += [setting(steps_per_ring=2)] + [setting(tol=t) for t in (1e-5, 1e-6)]
    one += [setting(coupling="split")] + [setting(closure=c) for c in ("orf", "hybrid")]
    corners = [setting(n_r=20, n_layers=6),
               setting(n_r=160, tol=1e-6), setting(n_r=160, steps_per_ring=2, tol=1e-6),
               setting(n_r=160, n_layers=20, steps_per_ring=2, tol=1e-6),
               setting(coupling="split", steps_per_ring=2)]
    return [setting()] + one + corners


def settings_quick():
    return [setting(n_layers=6, **c) for c in ({}, {"n_r": 20}, {"n_r": 40}, {"tol": 1e-5},
                                               {"n_r": 20, "tol": 1e-5})]


class ReferenceCache:
    """Stand-in for ``disk_reference``: exact A at every ring radius, once per (layer height, arguments).

    A request at radii outside the grid, or with other arguments, is passed to
    the real function (correct, only slower); ``misses`` counts those.
    """

    def __init__(self, radii, real):
        self.radii, self.real, self.store, self.hits, self.misses = radii, real, {}, 0, 0

    @staticmethod
    def key(z, kw):
        return (float(z),) + tuple(sorted((k, repr(v)) for k, v in kw.items()))

    def __call__(self, r_eval, z, **kw):
        k = self.key(z, kw)
        r_eval = np.asarray(r_eval, float)
        hit = np.abs(r_eval[:, None] - self.radii[None, :]) <= 1e-9 * self.radii[None, :]
        if k not in self.store or not hit.any(axis=1).all():
            self.misses += 1
            return self.real(r_eval, z, **kw)
        self.hits += 1
        return self.store[k][hit.argmax(axis=1)]


def _reference_task(radii, z, kw):
    from threadpoolctl import threadpool_limits
    numba.set_num_threads(1)
    with threadpool_limits(limits=1):
        return disk.disk_reference(radii, z, **kw)


def ring_radii(n_rs):
    """Union of the ring radii (m) of the uniform sector meshes with n_r in ``n_rs``."""
    r = np.concatenate([GEOM["r0"] + (GEOM["R"] - GEOM["r0"]) * np.linspace(0, 1, n + 1) for n in n_rs])
    return np.unique(np.round(r, 12))


def precompute(cache, settings, workers):
    """Fill ``cache`` for every (closure, layer height) the settings need, in parallel worker processes."""
    jobs = {}
    for s in settings:
        for z in disk.gap_layers(s["n_layers"]) * GEOM["b"]:
            kw = {"r0": GEOM["r0"], "b": GEOM["b"], "model": MODEL["model"], "closure": s["closure"],
                  **PARAMS}
            jobs.setdefault(cache.key(z, kw), (z, kw))
    t0 = time.perf_counter()
    order = sorted(jobs, key=lambda k: -jobs[k][0])  # next to the wall first: the stiffest, slowest ones
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as ex:
        futs = {k: ex.submit(_reference_task, cache.radii, *jobs[k]) for k in order}
        for k, f in futs.items():
            cache.store[k] = f.result()
    return len(jobs), time.perf_counter() - t0


def run(s, repeats):
    """Best-of-``repeats`` transport of one setting; returns a table row."""
    best = None
    for _ in range(repeats):
        load = os.getloadavg()[0]
        with warnings.catch_warnings():  # unconverged steps are counted in the table instead
            warnings.simplefilter("ignore", RuntimeWarning)
            res = disk.run_disk_transport(n_r=s["n_r"], n_layers=s["n_layers"], steps_per_ring=s["steps_per_ring"],
                                          tol=s["tol"], coupling=s["coupling"], closure=s["closure"],
                                          model=MODEL["model"], params=PARAMS)
        if best is None or res["wall_time_s"] < best[0]["wall_time_s"]:
            best = (res, load)
    res, load = best
    st, split = res["stats"], s["coupling"] == "split"
    return {**{k: s[k] for k in ("label", *DEFAULT)},
            "wall_time_s": res["wall_time_s"], "rmsd": res["rmsd"],
            # split: node-layers through the kinetics step; rates >= 1 + 6 per accepted DOPRI5 step
            # (rejected steps are not counted); no Newton solves, fallbacks or sweeps tolerance
            "node_layer_steps": st["kinetics_points"] if split else st["node_layer_steps"],
            "rate_evaluations": (st["kinetics_points"] + 6 * st["kinetics_dopri_steps"]) if split
            else st["rate_evaluations"],
            "rate_evaluations_lower_bound": split,
            "fallbacks": None if split else st["fallbacks"],
            "unconverged_steps": None if split else st["unconverged_steps"],
            "frozen": None if split else st.get("frozen"),
            "steps": res["n_steps"], "nodes": res["n_nodes"], "load_avg_1min": load,
            "r_probe_mm": " ".join(f"{r * 1e3:.2f}" for r in res["r_probe"])}


def pareto(rows):
    """Indices of the rows no other row beats in both wall time and RMSD, by increasing wall time."""
    idx = sorted(range(len(rows)), key=lambda i: (rows[i]["wall_time_s"], rows[i]["rmsd"]))
    front, best = [], np.inf
    for i in idx:
        if rows[i]["rmsd"] < best:
            front.append(i)
            best = rows[i]["rmsd"]
    return front


def comparable(row, base):
    """Same error measure as ``base``: same layer heights and the same closure in the reference."""
    return row["n_layers"] == base["n_layers"] and row["closure"] == base["closure"]


def fmt(v, spec):
    return "n/a" if v is None else format(v, spec)


def markdown(rows, front):
    head = ("| setting | wall time s | RMSD | node-layer steps | rate evaluations | fallbacks | unconverged steps "
            "| frozen | r probes mm | Pareto |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for i, r in enumerate(rows):
        rate = ("≥" if r["rate_evaluations_lower_bound"] else "") + f"{r['rate_evaluations']:,}"
        lines.append(f"| {r['label']} | {r['wall_time_s']:.2f} | {r['rmsd']:.2e} | {r['node_layer_steps']:,} "
                     f"| {rate} | {fmt(r['fallbacks'], ',')} | {fmt(r['unconverged_steps'], 'd')} "
                     f"| {fmt(r['frozen'], ',')} | {r['r_probe_mm']} | {'*' if i in front else ''} |")
    return "\n".join(lines)


def write_csv(rows, path):
    keys = list(rows[0])
    with open(path, "w") as f:
        f.write(",".join(keys) + "\n")
        for r in rows:
            f.write(",".join("" if r[k] is None else f"{r[k]:.6g}" if isinstance(r[k], float) else str(r[k])
                             for k in keys) + "\n")


def plot(rows, front, path, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 6.5))
    t = np.array([r["wall_time_s"] for r in rows])
    e = np.array([r["rmsd"] for r in rows])
    ax.plot(t[front], e[front], "-", color="0.5", lw=1.5, zorder=1, label="Pareto front")
    slot = []
    for i, r in enumerate(rows):
        dflt = i == 0  # the default (or the quick base)
        color = "tab:red" if dflt else "tab:orange" if r["coupling"] == "split" else "tab:blue"
        ax.scatter(t[i], e[i], s=160 if dflt else 40, marker="*" if dflt else "o", zorder=3,
                   facecolors=color if comparable(r, rows[0]) else "none", edgecolors=color)
        taken = {slot[j] for j in range(i) if abs(np.log10(t[j] / t[i])) < 0.3 and abs(np.log10(e[j] / e[i])) < 0.03}
        slot.append(min(set(range(i + 1)) - taken))  # labels of close points stack downwards
        ax.annotate(r["label"], (t[i], e[i]), xytext=(4, 3 - 9 * slot[i]), textcoords="offset points", fontsize=7)
    ax.scatter([], [], marker="*", s=160, c="tab:red", label="default" if rows[0]["label"] == "default"
               else f"quick base ({rows[0]['label']})")
    ax.scatter([], [], marker="o", facecolors="tab:blue", edgecolors="tab:blue", label="implicit coupling")
    ax.scatter([], [], marker="o", facecolors="tab:orange", edgecolors="tab:orange", label="split coupling")
    ax.scatter([], [], marker="o", facecolors="none", edgecolors="k",
               label="other layer heights or closure: RMSD not directly comparable")
    ax.set(xscale="log", yscale="log", xlabel="transport wall time (s)",
           ylabel="eigenvalue RMSD against the exact layer-wise reference", title=title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="center right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def warm_up(cache):
    """Compile / load numba kernels (both couplings) and check the cached reference against a direct call."""
    tiny = {"n_r": 6, "n_layers": 1, "model": MODEL["model"], "params": PARAMS}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        direct = disk.run_disk_transport(**tiny)["rmsd"]
        disk.run_disk_transport(**tiny, coupling="split")
        with mock.patch.object(disk, "disk_reference", cache):
            cached = disk.run_disk_transport(**tiny)["rmsd"]
    if not np.isclose(cached, direct, rtol=1e-6, atol=1e-12):
        raise RuntimeError(f"cached reference disagrees with disk_reference: RMSD {cached} vs {direct}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="5 settings with 6 layers (< 1 min)")
    ap.add_argument("--repeats", type=int, default=1, help="best of N transport runs per setting")
    ap.add_argument("--out", type=Path, default=RESULTS, help="output folder")
    a = ap.parse_args(argv)
    settings = settings_quick() if a.quick else settings_full()
    a.out.mkdir(parents=True, exist_ok=True)
    commit = subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True,
                            cwd=Path(__file__).parent).stdout.strip() or "unknown"
    start = datetime.datetime.now().astimezone()
    print(f"started {start:%Y-%m-%d %H:%M %Z}, moldfiber {commit}, {numba.get_num_threads()} numba threads, "
          f"load average {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores; other work inflates the times)",
          flush=True)
    cache = ReferenceCache(ring_radii(sorted({s["n_r"] for s in settings} | {6})), disk.disk_reference)
    t0 = time.perf_counter()
    warm_up(cache)
    print(f"warm-up (numba, both couplings; cached reference checked): {time.perf_counter() - t0:.1f} s", flush=True)
    n_ref, t_ref = precompute(cache, settings, workers=max(1, min(2, os.cpu_count() or 1)))
    print(f"references: {n_ref} (closure, layer) pairs, {t_ref:.1f} s in worker processes (not timed below)",
          flush=True)
    rows = []
    with mock.patch.object(disk, "disk_reference", cache):
        for s in settings:
            rows.append(run(s, a.repeats))
            r = rows[-1]
            print(f"  {r['label']:<34} {r['wall_time_s']:8.2f} s  RMSD {r['rmsd']:.3e}  "
                  f"(load {r['load_avg_1min']:.1f})", flush=True)
    end = datetime.datetime.now().astimezone()
    front = pareto(rows)
    name = "run_time_vs_error" + ("_quick" if a.quick else "")
    write_csv(rows, a.out / f"{name}.csv")
    plot(rows, front, a.out / f"{name}.png", f"Center-gated disk, flow-dependent model: run time vs error\n"
         f"{start:%Y-%m-%d %H:%M}-{end:%H:%M %Z}, {commit}, {numba.get_num_threads()} threads")
    print(f"\nfinished {end:%H:%M %Z}; reference look-ups {cache.hits}, direct calls {cache.misses}; "
          f"wrote {a.out / name}.csv/.png\n")
    print(markdown(rows, front))
    print("\nnode-layer steps: implicit = node-layers solved per step, summed; split = node-layers through the "
          "kinetics step. Split: rate evaluations are a lower bound (rejected DOPRI5 steps not counted), tol "
          "does not apply (its kinetics use rtol = 1e-6), fallbacks/unconverged/frozen do not exist.")
    print("Caveat: the RMSD is taken at run_disk_transport's probes (nearest nodes to 5, 10, 20, 30, 40 b, so the "
          "radii shift slightly with n_r, column 'r probes') and at the run's OWN layers: settings with another "
          "layer count are compared at other layer heights (K=20 puts more layers next to the wall), and each "
          "closure is measured against a reference with the same closure (solver error, not closure error). "
          f"Only settings with {rows[0]['n_layers']} layers and {rows[0]['closure']} share the error measure of "
          f"{rows[0]['label']}.")
    base = rows[0]
    print(f"\nPareto-optimal settings (all, by wall time; {base['label']} is row 1):")
    for i in front:
        r = rows[i]
        print(f"  {r['label']:<34} {r['wall_time_s']:8.2f} s  RMSD {r['rmsd']:.3e}"
              f"{'' if comparable(r, base) else '  (other layers/closure)'}")
    comp = [i for i, r in enumerate(rows) if comparable(r, base)]
    if len(comp) < len(rows):
        sub = pareto([rows[i] for i in comp])
        print(f"Pareto-optimal among settings with the error measure of {base['label']} "
              f"({base['n_layers']} layers, {base['closure']}): "
              + ", ".join(rows[comp[j]]["label"] for j in sub))
    on = 0 in front
    dom = [rows[i]["label"] for i in range(len(rows)) if rows[i]["wall_time_s"] <= base["wall_time_s"]
           and rows[i]["rmsd"] <= base["rmsd"] and i != 0]
    print(f"{base['label']}: {'on the Pareto front' if on else 'dominated by ' + ', '.join(dom)}")
    return rows


if __name__ == "__main__":
    main()
