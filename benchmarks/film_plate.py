"""Predicted against measured fiber orientation in the film-gated PPS-GF30 plate at x50.

Run: ``python benchmarks/film_plate.py`` (the case as shipped), or the whole report::

    python benchmarks/film_plate.py --size 4e-3 --fitted benchmarks/results/film_plate_fit.toml \
        --ablation --sensitivity --fill-times 0.3 0.6 1 2 \
        --predict-3mm benchmarks/results/film_plate_3mm_prediction.csv

Runs variants of ``cases/film_plate_1mm.toml`` (:func:`variant`): ``--ablation`` switches one piece
of physics per row (isotropic inlet at the land's edge or the orientation computed along the feed;
isothermal or thermal fill and packing; the material preset's or the fitted orientation
parameters, ``--fitted``: the ``fitted_params.toml`` of ``moldfiber calibrate --profile``);
``--sensitivity`` the film-gate runner's diameter (4, 5, 6 mm) and the sprue joining it at its
middle instead of its end (the feed's sizes are not published); ``--fill-times`` the fill time (the
flow rate is the plate's and land's volume over it; the fill time is not published);
``--predict-3mm`` the same plate 3.08 mm thick (film land and flow rate scaled with the thickness)
with the fitted parameters, its x50 profile written as CSV. It reads the µCT profile of the
reference (``profile_x50.csv`` in ``$MOLDFIBER_UCT_DATA`` or in
``../shared/reference/uct_film_gated_plate_1mm`` beside the repository; half thickness, diagonal
components only: mirrored and with the sorted diagonal as eigenvalues, see
:mod:`moldfiber.io.reference`) and prints for each variant at x50:

- the eigenvalue RMSD (:func:`moldfiber.post.rmsd.eigenvalue_rmsd`);
- the component RMSD of ``a11, a22, a33`` (:func:`moldfiber.post.rmsd.component_rmsd`; x the flow
  direction, y transverse, z the thickness: the axes of the case's mesh and of the measurement
  coincide);
- the core width, the total thickness over which ``a22 > a11`` (zero crossings of ``a22 - a11``
  interpolated linearly), predicted and measured (the published value is about 0.2 mm).

It writes ``film_plate.png`` (the profiles) and ``film_plate.txt`` (what it prints) into ``--out``.
A run that fails (e.g. the packing solver outside its range) is reported in the table and skipped.
"""

import argparse
import dataclasses
import os
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
from _output import add_out, tee

from moldfiber.io.reference import read_orientation_profile
from moldfiber.pipeline.case import load_case, run_case
from moldfiber.post.rmsd import component_rmsd, eigenvalue_rmsd

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "film_plate_1mm.toml"
#: ``$MOLDFIBER_UCT_DATA`` (the reference folder) or the ``shared/reference`` folder beside the repository
REFERENCE = Path(os.environ.get("MOLDFIBER_UCT_DATA")
                 or ROOT.parent / "shared" / "reference" / "uct_film_gated_plate_1mm") / "profile_x50.csv"
THICKNESS_MM = 1.08  # the reference README: measured plate thickness
#: parameters fitted to the measured profile by ``moldfiber calibrate --profile`` (shipped result)
FITTED = ROOT / "benchmarks" / "results" / "film_plate_fit.toml"
#: the same fit to the isothermal case (without [thermal] and [packing])
FITTED_ISOTHERMAL = ROOT / "benchmarks" / "results" / "film_plate_fit_isothermal.toml"
#: element size of the docs' validation rows, m (the plate's flow is nearly one-dimensional)
CHECK_SIZE = 4e-3
PUBLISHED_CORE_MM = 0.2


def read_measured(path=REFERENCE):
    """The measured x50 profile, mirrored to the full thickness (the diagonal-only warning is expected)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return read_orientation_profile(path, thickness_mm=THICKNESS_MM)


def core_width(z_over_h, a11, a22, thickness_mm):
    """Total thickness (mm) where a22 > a11, from linearly interpolated zero crossings of a22 - a11."""
    z = np.asarray(z_over_h) * thickness_mm
    d = np.asarray(a22) - np.asarray(a11)
    width = 0.0
    for k in range(len(z) - 1):
        z0, z1, d0, d1 = z[k], z[k + 1], d[k], d[k + 1]
        if d0 > 0 and d1 > 0:
            width += z1 - z0
        elif (d0 > 0) != (d1 > 0):
            zc = z0 + (z1 - z0) * d0 / (d0 - d1)
            width += (z1 - zc) if d1 > 0 else (zc - z0)
    return float(width)


def variant(*, fill_time=None, size=None, layers=None, steps=None, feed=True, thermal=True, params=None,
            runner_d=None, feed_at="end", thickness=None, fountain=None):
    """The case with the changes of one row: fill time (s; the flow rate is the cavity's volume over it,
    scaled with the thickness), mesh size (m), layers, packing steps, the feed (False: the melt enters
    the land's edge isotropic), thermal (False: isothermal, no packing), fitted ``params`` (the
    ``[orientation] params`` table), the film-gate runner's diameter (m), where the sprue feeds it
    (``end`` or ``center``), the plate thickness (m; the film land scaled with it)."""
    case = load_case(CASE)
    mp = dict(case.mesh.params)
    if size is not None:
        mp["size"] = size
    th = dict(case.mesh.thickness)
    if thickness is not None:
        th = {"plate": thickness, "film": th["film"] * thickness / th["plate"]}
    case = dataclasses.replace(case, mesh=dataclasses.replace(case.mesh, params=mp, thickness=th))
    if layers is not None:
        case = dataclasses.replace(case, numerics=dataclasses.replace(case.numerics, layers=layers))
    if steps is not None and case.packing is not None:
        case = dataclasses.replace(case, packing=dataclasses.replace(case.packing, steps=steps))
    o = case.orientation
    if params is not None:
        o = dataclasses.replace(o, params=params)
    if fountain is not None:
        o = dataclasses.replace(o, fountain=fountain)
    case = dataclasses.replace(case, orientation=o)
    fd = {k: dict(v) for k, v in case.feed.items()}
    if not feed:
        fd = {}
    else:
        if runner_d is not None:
            fd["runner"]["diameter"] = runner_d
        if feed_at == "center":   # the sprue-side runner meets the film-gate runner in its middle
            x = fd["sprue"]["points"][-1][0]
            fd["sprue"]["points"] = [[x - 0.040, 0.040], [x, 0.040]]
    case = dataclasses.replace(case, feed=fd)
    if not thermal:
        case = dataclasses.replace(case, thermal=None, packing=None)
    scale = 1.0 if thickness is None else thickness / 1.08e-3
    q = case.process.flow_rate * scale
    if fill_time is not None:
        from moldfiber.io.mesh import load_mesh

        cav = load_mesh(case.mesh.file, params=case.mesh.params, thickness=case.mesh.thickness)
        q = float(cav.element_areas() @ cav.thickness) / fill_time
    return dataclasses.replace(case, process=dataclasses.replace(case.process, flow_rate=q))


def run(fill_time, out, size=None, layers=None, steps=None, **kw):
    """Run one variant (:func:`variant`); return (summary, profile at x50)."""
    case = variant(fill_time=fill_time, size=size, layers=layers, steps=steps, **kw)
    s = run_case(case, out, progress=False)
    return s, read_orientation_profile(Path(out) / "profile_x50.csv")


def read_fitted(path):
    """The ``[orientation.params]`` table of a ``moldfiber calibrate --profile`` result (fitted_params.toml)."""
    import tomllib

    with open(path, "rb") as fh:
        return tomllib.load(fh)["orientation"]["params"]


def plot(results, ref, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 4.5), sharey=True)
    zr = ref.z_over_h * THICKNESS_MM
    for k, (ax, name) in enumerate(zip(axes, ("a11 (flow)", "a22 (transverse)", "a33 (thickness)"))):
        ax.plot(ref.components[:, k], zr, "ko", label="µCT (Tsuda et al.)")
        for label, prof in results:
            ax.plot(prof.components[:, k], prof.z_over_h * THICKNESS_MM, "-", label=label)
        ax.set_xlabel(name)
        ax.set_xlim(0, 1)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("z (mm)")
    axes[0].legend(fontsize=8)
    fig.suptitle("film-gated PPS-GF30 plate, x = 50 mm: predicted vs measured")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _row(label, kw, ref, tmp, results, a):
    try:
        s, prof = run(kw.pop("fill_time", None), Path(tmp) / f"run_{len(results)}", size=a.size, layers=a.layers,
                      steps=a.steps, **kw)
    except (RuntimeError, ValueError) as exc:  # a run outside the model's range: report it, go on
        print(f"{label:<44} failed: {type(exc).__name__}: {str(exc)[:160]}")
        return None
    er, cr = eigenvalue_rmsd(prof, ref), component_rmsd(prof, ref)
    core = core_width(prof.z_over_h, prof.components[:, 0], prof.components[:, 1], THICKNESS_MM)
    print(f"{label:<44} {s['fill_time_s']:7.3f} {s['max_pressure_Pa'] / 1e6:9.2f} {er:8.4f} {cr:9.4f} {core:7.3f}")
    results.append((label, prof))
    return er, cr, core


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fill-times", type=float, nargs="*", default=None,
                    help="fill times, s (default: the case's flow rate, a 1 s fill)")
    ap.add_argument("--size", type=float, default=None, help="element size, m (default: the case's)")
    ap.add_argument("--layers", type=int, default=None, help="gap-wise layers (default: the case's)")
    ap.add_argument("--steps", type=int, default=None, help="packing steps (default: the case's)")
    ap.add_argument("--fitted", type=Path, default=None,
                    help="fitted_params.toml of `moldfiber calibrate --profile` (rows with fitted parameters)")
    ap.add_argument("--ablation", action="store_true",
                    help="isotropic inlet vs computed feed, isothermal vs thermal, preset vs fitted parameters")
    ap.add_argument("--sensitivity", action="store_true",
                    help="the film-gate runner's diameter (4, 5, 6 mm) and where the sprue feeds it")
    ap.add_argument("--predict-3mm", type=Path, default=None,
                    help="write the 3.08 mm plate's predicted x50 profile (fitted parameters) to this CSV")
    add_out(ap, "film_plate")
    a = ap.parse_args(argv)
    if not REFERENCE.is_file():
        sys.exit(f"reference profile {REFERENCE} not found")
    ref = read_measured()
    fitted = read_fitted(a.fitted) if a.fitted else None
    measured_core = core_width(ref.z_over_h, ref.components[:, 0], ref.components[:, 1], THICKNESS_MM)
    results = []
    with tee(a.out, "film_plate.txt"), tempfile.TemporaryDirectory() as tmp:
        print(f"measured: {REFERENCE} ({len(ref.z_over_h)} positions after mirroring; diagonal only)")
        print(f"measured core width (a22 > a11): {measured_core:.3f} mm (published: about {PUBLISHED_CORE_MM} mm)")
        print(f"{'variant':<44} {'fill s':>7} {'p_max MPa':>9} {'eig RMSD':>8} {'comp RMSD':>9} {'core mm':>7}")
        rows = []
        if a.ablation:
            rows += [("isotropic inlet, isothermal, preset", dict(feed=False, thermal=False)),
                     ("computed feed, isothermal, preset", dict(thermal=False)),
                     ("computed feed, thermal, preset", dict())]
            if fitted is not None:
                rows += [("computed feed, isothermal, fitted", dict(thermal=False, params=fitted)),
                         ("isotropic inlet, isothermal, fitted", dict(feed=False, thermal=False, params=fitted)),
                         ("computed feed, thermal, fitted", dict(params=fitted))]
        if a.sensitivity:
            base = dict(params=fitted) if fitted is not None else {}
            rows += [(f"runner {d * 1e3:.0f} mm" + (", fitted" if fitted else ""), dict(base, runner_d=d))
                     for d in (4e-3, 5e-3, 6e-3)]
            rows += [("runner fed in its middle" + (", fitted" if fitted else ""), dict(base, feed_at="center"))]
        for t in a.fill_times or []:
            rows.append((f"fill {t:g} s" + (", fitted" if fitted else ""),
                         dict(fill_time=t, **({"params": fitted} if fitted else {}))))
        if not rows and a.predict_3mm is None:
            rows = [("the case", dict())]
        for label, kw in rows:
            _row(label, kw, ref, tmp, results, a)
        if a.predict_3mm is not None:
            if fitted is None:
                sys.exit("--predict-3mm needs --fitted")
            _predict_3mm(a, fitted, Path(tmp) / "run_3mm")
        if results:
            png = Path(a.out) / "film_plate.png"
            plot(results, ref, png)
            print(f"wrote {png}")


def _predict_3mm(a, fitted, out):
    """The 3.08 mm plate with the fitted parameters, same material, feed and process (the flow rate and
    the film land scaled with the thickness); its x50 profile (z_mm from the midplane) to ``a.predict_3mm``."""
    s, prof = run(None, out, size=a.size, layers=a.layers, steps=a.steps, params=fitted, thickness=3.08e-3)
    z = prof.z_over_h * 3.08
    c = prof.components
    a.predict_3mm.parent.mkdir(parents=True, exist_ok=True)
    with open(a.predict_3mm, "w") as fh:
        fh.write("# predicted fiber orientation at x50 of the film-gated PPS-GF30 plate, 3.08 mm thick\n"
                 "# moldfiber: cases/film_plate_1mm.toml at 3.08 mm (film land and flow rate scaled with the\n"
                 "# thickness) with the orientation parameters fitted to the 1.08 mm plate's uCT profile\n"
                 f"# benchmarks/film_plate.py --fitted ... --predict-3mm (fill {s['fill_time_s']:.3f} s, "
                 f"{prof.z_over_h.size} layers); not tuned to any 3.08 mm measurement\n"
                 "# x = flow direction, y = transverse in the plane, z = thickness\n"
                 "z_mm,a11,a22,a33,a12,a13,a23\n")
        for k in range(z.size):
            fh.write(f"{z[k]:+.4f}," + ",".join(f"{v:.4f}" for v in c[k, :6]) + "\n")
    print(f"3.08 mm prediction: fill {s['fill_time_s']:.3f} s, p_max {s['max_pressure_Pa'] / 1e6:.2f} MPa, "
          f"core width {core_width(prof.z_over_h, c[:, 0], c[:, 1], 3.08):.3f} mm; wrote {a.predict_3mm}")


if __name__ == "__main__":
    main()
