"""Regenerate the validation page: quick runs of the solvers against independent references.

Run from the repository root (the package importable, the test extra installed
for the fiberoripy row)::

    python docs/validation/generate.py              # every check, a few minutes on one core
    python docs/validation/generate.py --only strip,disk_fill

It writes figures (PNG) and markdown into ``docs/_generated/validation/``;
``docs/validation.md`` includes ``index.md``. The docs build runs this script
when its outputs are missing or ``MOLDFIBER_DOCS_VALIDATION=1``.

Each check reuses the set-up of the test that asserts it (the test modules are
imported from ``tests/``), so the page shows what the suite checks. A check
that cannot run (a missing optional package) is listed as skipped; one that
fails is listed with its error, and ``--strict`` then exits with status 1.
"""

import argparse
import importlib.util
import sys
import time
import traceback
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parents[2]
TESTS = ROOT / "tests"
OUT = ROOT / "docs" / "_generated" / "validation"


class Skip(Exception):
    """A check that cannot run here (an optional dependency is missing)."""


@contextmanager
def _tests_importable():
    """The test modules import their helpers as ``from conftest import ...``."""
    sys.path.insert(0, str(TESTS))
    try:
        yield
    finally:
        sys.path.remove(str(TESTS))


def test_module(name):
    """Import ``tests/<name>.py`` (not a package) and return the module."""
    spec = importlib.util.spec_from_file_location(f"_validation_{name}", TESTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    with _tests_importable():
        spec.loader.exec_module(mod)
    return mod


def conftest():
    return test_module("conftest")


def _figure(ncols=2, width=10.0, height=3.6):
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, ncols, k + 1) for k in range(ncols)]


def _save(fig, name):
    path = OUT / f"{name}.png"
    fig.savefig(path, dpi=110)
    return path.name


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _g(x, digits=3):
    return f"{x:.{digits}g}"


# --------------------------------------------------------------------------------- checks
# Each returns (summary rows [(check, reference, measured, bound)], markdown section).


def check_strip():
    """End-gated strip against x_f = Q t/(W H) and p_gate = 12 mu Q x_f/(W H^3) (and the power law)."""
    ts = test_module("test_filling_strip")
    from moldfiber.solvers.hele_shaw import FillSettings

    # mesh label, run_strip keywords, the bound the test asserts (on all steps or beyond 6 elements)
    meshes = (("structured, every control volume h^2", dict(structured=True, arrangement="Right"), "1e-6, all steps"),
              ("Delaunay", dict(structured=False, steps=FillSettings().steps), "1 % beyond 6 elements"),
              ("alternating diagonals", dict(structured=True, arrangement="Alternate"), "2 % beyond 6 elements"))
    fig, (ax_p, ax_f) = _figure()
    rows, summary = [], []
    for mesh, kw, bound in meshes:
        worst_all, worst_far = 0.0, 0.0
        for law, label in ((ts.NEWTONIAN, "Newtonian"), (ts.POWER, "power law n = 0.4")):
            cav, res, hist = ts.run_strip(law, **kw)
            err, x_f, lag = ts.gate_errors(law, hist)
            far = x_f >= 6 * ts.SIZE
            worst_all = max(worst_all, np.abs(err).max())
            worst_far = max(worst_far, np.abs(err[far]).max())
            rows.append((label, mesh, len(err), f"{np.abs(err).max():.1e}", f"{np.abs(err[far]).max():.1e}",
                         f"{lag.max() / ts.SIZE:.2f}"))
            if mesh == "Delaunay":
                ax_p.plot(x_f * 1e3, hist[:, 1] / 1e6, ".", ms=3, label=f"{label}, Delaunay mesh")
                ax_p.plot(x_f * 1e3, ts.slit_gradient(law, ts.Q / ts.W) * x_f / 1e6, "k-", lw=0.8)
            if law is ts.NEWTONIAN:
                ax_f.semilogy(x_f / ts.SIZE, np.maximum(np.abs(err), 1e-16), ".-", ms=3, lw=0.5, label=mesh)
        value = worst_all if "1e-6" in bound else worst_far
        summary.append((f"strip fill, {mesh} mesh", "closed form (slit flow)",
                        f"gate pressure {value:.1e} rel. (both laws)", bound))
    ax_p.set(xlabel="closed-form front x_f (mm)", ylabel="gate pressure (MPa)", title="gate pressure (lines: closed form)")
    ax_f.set(xlabel="x_f / element size", ylabel="|relative error of p_gate|", title="gate-pressure error, Newtonian")
    ax_p.legend(fontsize=8)
    ax_f.legend(fontsize=8)
    png = _save(fig, "strip")
    md = f"""## End-gated strip: fill against the closed form

A 100 x 10 x 2 mm strip (1 mm elements) filled at Q = 1e-6 m^3/s. References:
front `x_f = Q t/(W H)`, gate pressure `p = 12 mu Q x_f/(W H^3)` (Newtonian, 500 Pa s) and the
power-law slit formula (m = 2e4 Pa s^n, n = 0.4). Meshes whose control volumes are all alike fill
column by column and match to round-off; meshes with control volumes of different shapes side by
side fill raggedly within an element, so their error is largest in the first elements.
Set-up: `tests/test_filling_strip.py` (`run_strip`, `gate_errors`).

![strip]({png})

{_table(("law", "mesh", "steps", "max rel. error of p_gate", "beyond 6 elements", "max front lag (elements)"), rows)}
"""
    return summary, md


def check_disk_fill():
    """Center-gated disk against R_f = sqrt(r0^2 + Q t/(2 pi b)) and p = 3 mu Q/(4 pi b^3) ln(R_f/r0)."""
    td = test_module("test_filling_disk")
    sizes = (3e-3, td.DEFAULT_SIZE, 1e-3)
    rows, errs = [], []
    fig, (ax_p, ax_c) = _figure()
    for size in sizes:
        cav, res, hist, _ = td.run_disk(size)
        e_p, e_r = td.history_errors(size)
        errs.append(e_p)
        rows.append((f"{size * 1e3:g}", cav.mesh.p.shape[1], len(hist), f"{e_p:.2e}", f"{e_r:.2e}"))
        if size == td.DEFAULT_SIZE:
            t, p, rf = hist.T
            ra = td.exact_front(t)
            ax_p.plot(ra * 1e3, p / 1e6, ".", ms=3, label=f"moldfiber, {size * 1e3:g} mm elements")
            rr = np.linspace(td.R0 * 1.001, td.R, 200)
            ax_p.plot(rr * 1e3, td.exact_gate_pressure(rr) / 1e6, "k-", lw=0.8, label="analytic")
    ax_p.set(xlabel="analytic front radius (mm)", ylabel="gate pressure (MPa)", title="gate pressure")
    ax_p.legend(fontsize=8)
    h = np.array(sizes) * 1e3
    ax_c.loglog(h, errs, "o-", label="max rel. error of p_gate")
    slope = np.polyfit(np.log(h), np.log(errs), 1)[0]
    ax_c.set(xlabel="element size (mm)", ylabel="relative error", title=f"refinement (slope {slope:.2f})")
    ax_c.legend(fontsize=8)
    png = _save(fig, "disk_fill")
    md = f"""## Center-gated disk: gate pressure against the analytic formula

Disk R = 50 mm, gate r0 = 2 mm, half gap b = 1 mm, Newtonian 500 Pa s, Q = 1e-5 m^3/s.
References: `R_f = sqrt(r0^2 + Q t/(2 pi b))`, `p_gate = (3 mu Q/(4 pi b^3)) ln(R_f/r0)`,
compared while the front is 1 mm from the gate to 1 mm from the rim.
Set-up: `tests/test_filling_disk.py` (`run_disk`, `history_errors`).

![disk fill]({png})

{_table(("element size (mm)", "nodes", "steps", "max rel. error p_gate", "max rel. error R_f"), rows)}
"""
    i = sizes.index(td.DEFAULT_SIZE)
    return [("disk fill", "analytic radial flow", f"gate pressure {errs[i]:.1e} rel. at 1.5 mm elements", "2 %")], md


def check_disk_transport():
    """Orientation transport on the disk against the exact ODE dA/dr = f(A, L)/v_r along each layer."""
    from moldfiber.io.materials import orientation_sets
    from moldfiber.solvers.transport.disk import eigenvalue_rmsd, run_disk_transport

    rings = (20, 40, 80)
    sets = orientation_sets("pbt_gf30")
    res = {n: run_disk_transport(n_r=n, params=sets) for n in rings}
    fig, (ax_z, ax_c) = _figure()
    r80 = res[80]
    p = int(np.argmin(np.abs(r80["r_probe"] / 1e-3 - 20)))
    zb = r80["z_over_b"]
    lam = np.linalg.eigvalsh(r80["A"][p])[:, ::-1]
    lam_ref = np.linalg.eigvalsh(r80["A_ref"][p])[:, ::-1]
    for k in range(3):
        ax_z.plot(zb, lam_ref[:, k], "k-", lw=0.8)
        ax_z.plot(zb, lam[:, k], "o", ms=4, label=f"lambda{k + 1}, moldfiber")
    ax_z.set(xlabel="z / b", ylabel="eigenvalues of A", title=f"r/b = {r80['r_probe'][p] / 1e-3:.0f}, 80 rings (line: exact)")
    ax_z.legend(fontsize=8)
    e = [res[n]["rmsd"] for n in rings]
    ax_c.loglog(rings, e, "o-")
    slope = -np.polyfit(np.log(rings), np.log(e), 1)[0]
    ax_c.set(xlabel="rings", ylabel="eigenvalue RMSD", title=f"refinement (order {slope:.2f})")
    png = _save(fig, "disk_transport")
    rows = []
    for n in rings:
        r = res[n]
        per = [eigenvalue_rmsd(r["A"][i], r["A_ref"][i]) for i in range(len(r["r_probe"]))]
        rows.append((n, r["n_nodes"], r["n_steps"], f"{r['rmsd']:.4f}", ", ".join(f"{v:.4f}" for v in per)))
    probes = ", ".join(f"{v / 1e-3:.0f}" for v in r80["r_probe"])
    md = f"""## Orientation transport on the disk against the exact ODE

Analytic Newtonian disk kinematics, 10 layers, the flow-dependent model (PBT-GF30) with IBOF,
implicit coupling. Along a layer `dA/dr = f(A, L)/v_r` does not depend on Q; integrated with
DOP853 at rtol 1e-11 it is an exact reference (`moldfiber.solvers.transport.disk`).
Error: eigenvalue RMSD over the probes r/b = {probes} and all layers.
Set-up: `tests/test_transport_accuracy.py` (`run_disk_transport`).

![disk transport]({png})

{_table(("rings", "nodes", "steps", "RMSD", "RMSD per probe"), rows)}
"""
    return [("disk orientation transport", "exact ODE along r", f"eigenvalue RMSD {e[-1]:.4f} at 80 rings", "0.01")], md


def check_fiberoripy():
    """Rates and A(t) of every registry model against fiberoripy (an independent implementation)."""
    try:
        import fiberoripy  # noqa: F401
    except ImportError:
        raise Skip("fiberoripy is not installed (pip install '.[test]')")
    tf = test_module("test_orientation_fiberoripy")
    cf = conftest()
    from moldfiber.physics.kinetics import rate
    from moldfiber.solvers.ode import integrate_history

    rng = np.random.default_rng(cf.SEED)
    rows = []
    worst = 0.0
    for model, (params, func, kwargs) in tf.CASES.items():
        A = cf.random_orientation(rng, tf.N, min_gap=0.03)
        L = cf.random_velocity_gradient(rng, tf.N)
        ours = rate(A, L, model=model, closure="ibof", xi=tf.XI, **params)
        ref = tf.fiberoripy_rate(func, kwargs, A, L, "ibof", tf.XI)
        err = float(np.max(np.abs(ours - ref)))
        worst = max(worst, err)
        rows.append((model, tf.N, f"{err:.1e}", f"{np.max(np.abs(ref)):.2f}"))
    model = "pard"
    params, func, kwargs = tf.CASES[model]
    A0 = np.array([[0.5, 0.1, 0.05], [0.1, 0.3, -0.02], [0.05, -0.02, 0.2]])
    L = np.array([[0.2, 1.0, 0.0], [0.0, -0.3, 0.1], [0.0, 0.0, 0.1]])
    t = np.linspace(0.0, 20.0, 41)
    ours = integrate_history(A0, L, t, model=model, closure="ibof", xi=tf.XI, rtol=1e-11, atol=1e-13, **params)
    ref = np.array([A0] + [tf._fiberoripy_integrate(func, kwargs, A0, L, te, "ibof") for te in t[1:]])
    fig, (ax,) = _figure(1, 6.0, 3.6)
    for (i, j) in ((0, 0), (1, 1), (2, 2), (0, 1)):
        ax.plot(t, ref[:, i, j], "k-", lw=0.8)
        ax.plot(t, ours[:, i, j], "o", ms=3, label=f"A{i + 1}{j + 1}")
    ax.set(xlabel="time (s), |L| ~ 1/s", ylabel="A", title=f"{model} + IBOF in a mixed flow (line: fiberoripy)")
    ax.legend(fontsize=8, ncol=2)
    png = _save(fig, "fiberoripy")
    ierr = float(np.max(np.abs(ours - ref)))
    md = f"""## Orientation kinetics against fiberoripy

fiberoripy (Meyer et al., MIT license) evaluates each model at single points. Rates of every
registry model at {tf.N} seeded random realizable A and random traceless L (|L| = 1/s), IBOF
closure, xi = {tf.XI}; and A(t) of pARD over 20 s of a mixed shear/elongation flow from an
anisotropic start (fiberoripy's right-hand side integrated with scipy's DOP853 at rtol 1e-11).
Set-up: `tests/test_orientation_fiberoripy.py`.

![fiberoripy]({png})

{_table(("model", "points", "max abs. rate difference (1/s)", "max abs. rate"), rows)}

Largest difference of A(t) over the curve: {ierr:.1e}.
"""
    return [("kinetics rates, every model", "fiberoripy", f"max abs. difference {worst:.1e} 1/s", "1e-10"),
            ("kinetics A(t), pARD", "fiberoripy + DOP853", f"max abs. difference {ierr:.1e}", "1e-8")], md


def check_jeffery():
    """An isolated DEM fiber in shear against Jeffery's period and orbit."""
    from moldfiber.solvers.dem import FiberSpec, InteractionParams, StepControl, Unbounded, simulate
    from moldfiber.solvers.dem.simulate import OutputControl
    from moldfiber.solvers.dem.jeffery import jeffery_period, shear_orbit

    tj = test_module("test_micro_jeffery")
    G = 2.0
    rows, summary = [], []
    fig, (ax,) = _figure(1, 6.5, 3.6)
    for length, model in ((5e-5, "geometric"), (2e-4, "cox")):
        fiber = FiberSpec(length=length, diameter=1e-5, aspect_model=model)
        re = fiber.effective_aspect_ratio
        T = jeffery_period(G, re)
        p0 = np.array([[0.0, 0.8, 0.6]])
        res = simulate([[0.0, 0.0, 0.0]], p0, fiber=fiber, flow=Unbounded(L=tj._shear(G)), viscosity=10.0,
                       t_end=2.2 * T, output=OutputControl(n_out=4001, snapshot_every=1),
                       interactions=InteractionParams(enabled=False), control=StepControl(max_strain=0.05))
        t = np.array([s[0] for s in res.snapshots])
        P = np.array([s[2][0] for s in res.snapshots])
        T_sim = 2.0 * np.mean(np.diff(tj._crossings(t, P[:, 1])))
        ref = shear_orbit(p0, G, re, t)[:, 0]
        orbit = np.abs(np.einsum("ti,tj->tij", P, P) - np.einsum("ti,tj->tij", ref, ref)).max()
        rows.append((f"{length / 1e-5:g}", model, f"{re:.3g}", f"{T:.4g}", f"{T_sim:.4g}", f"{T_sim / T - 1:+.1e}",
                     f"{orbit:.1e}"))
        ax.plot(t / T, ref[:, 1], "k-", lw=0.8)
        ax.plot(t[::40] / T, P[::40, 1], "o", ms=3, label=f"l/d = {length / 1e-5:g} ({model}), DEM")
        summary.append((f"DEM Jeffery period, l/d = {length / 1e-5:g}", "Jeffery (1922)",
                        f"period {T_sim / T - 1:+.1e} rel., orbit {orbit:.0e}", "2 %, 1e-8"))
    ax.set(xlabel="t / T_Jeffery", ylabel="p_y", title="isolated fiber in shear (line: Jeffery's orbit)")
    ax.legend(fontsize=8)
    png = _save(fig, "jeffery")
    md = f"""## DEM: an isolated fiber follows Jeffery's orbit

One rigid fiber (d = 10 um) without interactions in simple shear G = {G:g} 1/s, started at
p = (0, 0.8, 0.6). References: the period `T = 2 pi (r_e + 1/r_e)/G` with the effective aspect
ratio r_e of the chosen shape model, and Jeffery's closed-form orbit.
Set-up: `tests/test_micro_jeffery.py`.

![jeffery]({png})

{_table(("l/d", "r_e model", "r_e", "T analytic (s)", "T DEM (s)", "rel. error", "max orbit error in p p"), rows)}
"""
    return summary, md


def check_calibration():
    """Known RSC parameters recovered from noisy synthetic A(t) curves."""
    tc = test_module("test_calibrate")
    cf = conftest()
    from moldfiber.solvers.calibrate import fit_model
    from moldfiber.solvers.calibrate.fit import FitSettings
    from moldfiber.solvers.ode import integrate_history

    rng = np.random.default_rng(cf.SEED)
    true = {"CI": 0.006, "kappa": 0.5}
    curves = [tc.synthetic("rsc", true, noise=0.005, rng=rng, name=f"seed{k}") for k in range(3)]
    r = fit_model(curves, "rsc", {"CI": (1e-4, 0.1), "kappa": (0.05, 1.0)},
                  settings=FitSettings(seed=1))
    rows = []
    for p, v in true.items():
        u = r.uncertainty[p]
        rows.append((p, f"{v:g}", f"{r.params[p]:.4g}", f"{u['sigma']:.2g}", f"[{u['lower']:.4g}, {u['upper']:.4g}]",
                     f"{abs(r.params[p] - v) / u['sigma']:.2f}"))
    fig, (ax,) = _figure(1, 6.5, 3.6)
    t = curves[0].times
    fit = integrate_history(tc.ISO, tc.SHEAR, t, model="rsc", **r.params)
    for (i, j) in ((0, 0), (1, 1), (2, 2)):
        for c in curves:
            ax.plot(t, c.A[:, i, j], ".", ms=2, color="0.6")
        ax.plot(t, fit[:, i, j], "-", label=f"A{i + 1}{j + 1}, fit")
    ax.set(xlabel="time (s), G = 1/s", ylabel="A", title="RSC fit to three noisy curves (dots)")
    ax.legend(fontsize=8)
    png = _save(fig, "calibration")
    z = max(abs(r.params[p] - v) / r.uncertainty[p]["sigma"] for p, v in true.items())
    md = f"""## Calibration recovers known parameters

Three synthetic A(t) curves of the RSC model (C_I = 0.006, kappa = 0.5, IBOF) in simple shear,
with seeded noise of 0.005 on each component; differential evolution and an L-BFGS-B polish,
then the profile uncertainty of each parameter. Set-up: `tests/test_calibrate.py`
(`synthetic`).

![calibration]({png})

{_table(("parameter", "true", "fitted", "sigma", "profile interval", "abs(fitted - true) / sigma"), rows)}

RMS misfit {r.rms:.4f} (noise of a symmetric traceless tensor: {0.005 * np.sqrt(2 / 3):.4f}); {r.n_evals} model evaluations.
"""
    return [("calibration, RSC", "known parameters", f"within {z:.1f} sigma", "3 sigma")], md


def check_shell():
    """The shell solver on a folded and a rolled strip against the flat strip; the T-junction's split."""
    from moldfiber.solvers.hele_shaw.gapwise import layer_positions

    ts = test_module("test_shell_accuracy")
    runs = {}
    for shape in ("flat", "L", "half_cylinder"):
        cav = ts.load_mesh(ts.MESHES / "bent_strip.py", params=dict(size=1e-3, shape=shape))
        res, A, _ = ts._run(cav)
        runs[shape] = (cav, res, A)
    cav0, r0, A0 = runs["flat"]
    flip0 = ts._flipped(cav0)
    rows, summary = [], []
    fig, (ax_a, ax_e) = _figure()
    x = cav0.xyz[:, 0]
    node = int(np.argmin(np.abs(x - 0.06) + np.abs(cav0.xyz[:, 1] - 0.005)))   # 10 mm after the fold
    zeta, _ = layer_positions(A0.shape[1])
    ax_a.plot(zeta, A0[node, :, 0, 0], "k-", lw=1.5, label="flat strip")
    for shape, style in (("L", "o"), ("half_cylinder", "s")):
        cav, res, A = runs[shape]
        loc = ts._local(cav, A, flip0)
        err = np.abs(loc - A0).max(axis=(1, 2, 3))
        ax_a.plot(zeta, loc[node, :, 0, 0], style, ms=4, mfc="none", label=f"{shape}, local frame")
        bins = np.round(x * 1e3 / 5).astype(int) * 5
        xs = np.unique(bins)
        ax_e.semilogy(xs, [max(err[bins == b].max(), 1e-8) for b in xs], style + "-", label=shape)
        dp = res.max_pressure_Pa / r0.max_pressure_Pa - 1
        dt = res.fill_time_s / r0.fill_time_s - 1
        rows.append((shape, f"{dp:+.1e}", f"{dt:+.1e}", f"{err.max():.1e}"))
        summary.append((f"shell: strip {shape}", "the flat strip", f"max error of A (local frame) {err.max():.1e}",
                        "5e-3"))
    ax_a.set(xlabel="z / b", ylabel="a11 (along the strip)", title="10 mm after the fold / on the cylinder")
    ax_a.legend(fontsize=8)
    ax_e.set(xlabel="arc length from the gate (mm)", ylabel="max |A - A_flat| (local frame)",
             title="error along the strip (fold at 50 mm)")
    ax_e.legend(fontsize=8)
    png = _save(fig, "shell")
    # the T with unequal branches: volumes in the ratio (h1 / h2)^2
    cav = ts.load_mesh(ts.MESHES / "tee_strip.py", params={"size": 1e-3}, thickness=dict(branch_up=2e-3,
                                                                                            branch_down=1e-3))
    V, t = cav.nodal_volumes(), cav.mesh.t
    only = {r: np.unique(t[:, cav.region == cav.region_names.index(r)]) for r in ("branch_up", "branch_down")}
    j = np.intersect1d(only["branch_up"], only["branch_down"])
    up, down = np.setdiff1d(only["branch_up"], j), np.setdiff1d(only["branch_down"], j)
    end_up = int(np.argmin(np.linalg.norm(cav.xyz - cav.points["end_up"], axis=1)))
    ratio = []
    ts.fill(cav, ts.VISC, flow_rate=2e-6, settings=ts.FillSettings(kinematics=False, steps=400),
            callback=lambda st: ratio.append(float(st.fill[up] @ V[up]) / float(st.fill[down] @ V[down]))
            if st.fill[down] @ V[down] > 0 and st.fill[end_up] == 0 else None)
    e_t = ratio[-1] / 4.0 - 1
    summary.append(("shell: T-junction, gaps 2 / 1 mm", "parallel slits: volume ratio 4", f"{e_t:+.1%} at 1 mm",
                    "1 % at 0.5 mm"))
    md = f"""## Midsurfaces in 3D: a folded and a rolled strip, a T-junction

The end-gated strip of the strip check (100 x 10 x 2 mm, 1 mm elements, power law m = 1e4 Pa s^n,
n = 0.4, Q = 2e-6 m^3/s, Folgar-Tucker C_I = 0.01 with IBOF, 12 layers), flat, folded up by 90
degrees at 50 mm (a sharp fold) and rolled into a half cylinder (R = 100 mm / pi). The node layout
in arc length is the same, so A in the strip's own frame (along, across, normal) is compared node
by node with the flat strip's. A T-junction with branches of 2 and 1 mm splits the flow as two
parallel slits: front positions in the ratio of the gaps, volumes in the ratio 4, for any power law.
Set-up: `tests/test_shell_accuracy.py` (also: the plate moved rigidly in 3D, eigenvalues to 1e-8;
the disk on a spherical cap converging to the flat disk).

![shell]({png})

{_table(("shape", "gate pressure vs flat", "fill time vs flat", "max error of A, local frame"), rows)}

T-junction, 1 mm elements: volume ratio {ratio[-1]:.3f} (closed form 4), {e_t:+.1%}.
"""
    return summary, md


def check_film_plate():
    """The film-gated PPS-GF30 plate against its µCT profile: what each piece of physics contributes."""
    spec = importlib.util.spec_from_file_location("film_plate_benchmark", ROOT / "benchmarks" / "film_plate.py")
    if not spec:
        raise Skip("benchmarks/film_plate.py not found")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        fp = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(fp)
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    if not fp.REFERENCE.is_file():
        raise Skip(f"the µCT reference {fp.REFERENCE} is not here")
    import tempfile
    from moldfiber.post.rmsd import eigenvalue_rmsd

    ref = fp.read_measured()
    fitted = fp.read_fitted(fp.FITTED) if fp.FITTED.is_file() else None
    rows = [("isotropic inlet, isothermal, preset", dict(feed=False, thermal=False)),
            ("computed feed, isothermal, preset", dict(thermal=False)),
            ("computed feed, thermal, preset", dict())]
    if fitted is not None:
        rows += [("isotropic inlet, isothermal, fitted", dict(feed=False, thermal=False, params=fitted)),
                 ("computed feed, isothermal, fitted", dict(thermal=False, params=fitted)),
                 ("computed feed, thermal, fitted", dict(params=fitted))]
    if fp.FITTED_ISOTHERMAL.is_file():
        rows.append(("computed feed, isothermal, fitted isothermally",
                     dict(thermal=False, params=fp.read_fitted(fp.FITTED_ISOTHERMAL))))
    table, profiles = [], []
    measured_core = fp.core_width(ref.z_over_h, ref.components[:, 0], ref.components[:, 1], fp.THICKNESS_MM)
    with tempfile.TemporaryDirectory() as tmp:
        for k, (label, kw) in enumerate(rows):
            s, prof = fp.run(None, Path(tmp) / f"r{k}", size=fp.CHECK_SIZE, **kw)
            core = fp.core_width(prof.z_over_h, prof.components[:, 0], prof.components[:, 1], fp.THICKNESS_MM)
            table.append((label, f"{s['fill_time_s']:.2f}", f"{s['max_pressure_Pa'] / 1e6:.1f}",
                          f"{eigenvalue_rmsd(prof, ref):.3f}", f"{fp.component_rmsd(prof, ref):.3f}",
                          f"{core:.2f}"))
            profiles.append((label, prof))
    fig, axes = _figure(3, 12.0, 4.2)
    zr = ref.z_over_h * fp.THICKNESS_MM
    for c, (ax, name) in enumerate(zip(axes, ("a11 (flow)", "a22 (transverse)", "a33 (thickness)"))):
        ax.plot(ref.components[:, c], zr, "ko", label="µCT (Tsuda et al. 2026)")
        for label, prof in profiles:
            ax.plot(prof.components[:, c], prof.z_over_h * fp.THICKNESS_MM, "-", lw=1.2, label=label)
        ax.set(xlabel=name, xlim=(0, 1))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("z (mm)")
    axes[0].legend(fontsize=6)
    png = _save(fig, "film_plate")
    best = min(table, key=lambda r: float(r[3]))
    fit_note = ("the fitted parameters are `benchmarks/results/film_plate_fit.toml`, the result of "
                "`moldfiber calibrate cases/film_plate_1mm.toml --profile x50=...` (see "
                "{doc}`solvers/calibration`)" if fitted is not None else "no fitted parameters are shipped")
    md = f"""## Film-gated PPS-GF30 plate against its µCT profile

The one measured part at hand (Tsuda et al., J. JSCM 52 (2026) 88-96: 80 x 80 x 1.08 mm, film
gate, 50 mm from the gate; diagonal components read from the paper's figure, about ±0.03):
`cases/film_plate_1mm.toml` at element size {fp.CHECK_SIZE * 1e3:g} mm with its runner and sprue,
each row switching one piece of physics: the inlet (isotropic at the land's edge, or computed
along the feed), the heat transfer (isothermal, or thermal fill and packing), the orientation
parameters (the material preset's, or fitted to this profile; {fit_note}; the last row's
parameters were fitted to the isothermal case, `film_plate_fit_isothermal.toml`). The material data and
the feed's sizes are generic or assumed (the case file says which). Core: the thickness where
a22 > a11; measured {measured_core:.2f} mm (published: about 0.2 mm).

![film plate]({png})

{_table(("variant", "fill s", "p_max MPa", "eigenvalue RMSD", "component RMSD", "core mm"), table)}
"""
    return [("film plate (µCT)", "measured profile, eigenvalue RMSD", f"best {best[3]} ({best[0]})",
             "report")], md


CHECKS = {
    "strip": check_strip,
    "disk_fill": check_disk_fill,
    "disk_transport": check_disk_transport,
    "fiberoripy": check_fiberoripy,
    "jeffery": check_jeffery,
    "calibration": check_calibration,
    "shell": check_shell,
    "film_plate": check_film_plate,
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="comma-separated checks: " + ", ".join(CHECKS))
    ap.add_argument("--strict", action="store_true", help="exit 1 if a check fails")
    args = ap.parse_args(argv)
    names = args.only.split(",") if args.only else list(CHECKS)
    unknown = set(names) - set(CHECKS)
    if unknown:
        ap.error(f"unknown check(s) {sorted(unknown)}; valid: {', '.join(CHECKS)}")
    OUT.mkdir(parents=True, exist_ok=True)
    failed = False
    for name in names:
        t0 = time.perf_counter()
        print(f"validation: {name} ...", file=sys.stderr, flush=True)
        try:
            summary, md = CHECKS[name]()
            status = "ran"
        except Skip as exc:
            summary, md, status = [(name, "", f"skipped: {exc}", "")], f"## {name}\n\nSkipped: {exc}\n", "skipped"
        except Exception as exc:  # record and go on: the page shows the failure
            failed = True
            traceback.print_exc()
            summary, md = [(name, "", f"**failed**: {type(exc).__name__}: {exc}", "")], \
                f"## {name}\n\n**Failed**: `{type(exc).__name__}: {exc}`\n"
            status = "failed"
        (OUT / f"{name}.md").write_text(md)
        (OUT / f"{name}.summary").write_text("\n".join("\t".join(r) for r in summary) + "\n")
        print(f"validation: {name} {status} in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    _index()
    return 1 if failed and args.strict else 0


def _index():
    """index.md: the summary table of every check that has run, then each check's section."""
    rows, sections = [], []
    for name in CHECKS:
        s, m = OUT / f"{name}.summary", OUT / f"{name}.md"
        if not (s.exists() and m.exists()):
            continue
        rows += [line.split("\t") for line in s.read_text().splitlines() if line]
        sections.append(m.read_text())
    text = ("| check | reference | result | test bound |\n|---|---|---|---|\n"
            + "\n".join("| " + " | ".join(r) + " |" for r in rows) + "\n\n" + "\n".join(sections))
    (OUT / "index.md").write_text(text)


if __name__ == "__main__":
    sys.exit(main())
