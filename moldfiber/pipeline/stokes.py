"""Running a case with the Stokes solver (``[numerics] solver = "stokes_2d"`` or ``"stokes_3d"``).

Called by :func:`moldfiber.pipeline.case.run_case`. The mesh script draws a section
(x-z, 2D) or a volume (3D) with the contract of
:mod:`moldfiber.io.volume_mesh`; ``[process] flow_rate`` is m^3/s, and
a section takes ``flow_rate / [stokes] width`` per unit width. Writes into the
output folder: ``summary.json``, ``fill.pvd`` with its frames (fill fraction,
fill time, pressure, velocity, Mz), ``final.vtu`` (also ``mz_at_fill``, and
``A`` with the orientation), and for every probe ``mz_<probe>.png`` (Mz
through the thickness when the node first fills, as the seed's Figure 14b)
and, with orientation, ``orientation_<probe>.csv``/``.png`` (the reference
profile format of :mod:`moldfiber.io.reference`, readable by ``moldfiber compare``).
"""

import json
import time
from pathlib import Path

import numpy as np

from moldfiber.io.volume_mesh import load_volume_mesh
from moldfiber.solvers.stokes.fill import StokesSettings, stokes_fill
from moldfiber.solvers.transport.volume import make_orientation, through_thickness, write_stokes_vtu
from moldfiber.solvers.stokes.record import AtFill
from moldfiber.io.reference import write_orientation_profile
from moldfiber.io.vtk import PvdSeries

__all__ = ["SOLVERS", "run_stokes_case", "digest"]

SOLVERS = ("hele_shaw", "stokes_2d", "stokes_3d")


class _Frames:
    """VTK frames at given filled fractions."""

    def __init__(self, out, cav, n_frames):
        self.series = PvdSeries(out / "fill.pvd")
        self.cav, self.V = cav, cav.nodal_volumes()
        self.next = [(i + 1) / (n_frames + 1) for i in range(n_frames)]
        self.fill_time = np.full(cav.n_nodes, -1.0)

    def __call__(self, s):
        self.fill_time[s.filled & (self.fill_time < 0)] = s.time
        frac = float(s.fill @ self.V) / self.V.sum()
        if self.next and frac >= self.next[0]:
            while self.next and frac >= self.next[0]:
                self.next.pop(0)
            self.write(s.time, s)

    def write(self, t, s, **extra):
        name = f"fill_{len(self.series.frames):04d}.vtu"
        write_stokes_vtu(self.series.path.parent / name, self.cav, fill_fraction=s.fill, fill_time=self.fill_time,
                         pressure=s.pressure, velocity=s.u[:, 0], mz=s.mz[:, 0], **extra)
        self.series.frames.append((float(t), name))
        self.series.write()


def _plot_profile(path, z, series, *, xlabel, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 4))
    for label, v in series.items():
        ok = np.isfinite(v)  # bins without a node are left out
        ax.plot(np.asarray(v)[ok], np.asarray(z)[ok], "o-", ms=3, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("z / h")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def digest(s, out) -> str:
    """Console lines of a Stokes run's summary."""
    fill = "short shot" if s["short_shot"] else f"filled in {s['fill_time_s']:.4g} s"
    t = s["time_split_s"]
    files = [f"{out}/summary.json", s["vtk"], s["final_vtu"]]
    files += [v for p in s["probes"].values() for k, v in p.items() if k.endswith("png")]
    return "\n".join([
        f"{s['solver']}: {fill} ({100 * s['filled_fraction']:.1f} %), max gate pressure "
        f"{s['max_pressure_Pa'] / 1e6:.2f} MPa, {s['n_nodes']} nodes, {s['unknowns']} unknowns, {s['n_steps']} steps, "
        f"{s['n_solves']} solves, mass error {s['max_mass_error']:.1e}",
        f"wall time {t['total']:.1f} s: flow {t['flow']:.1f}, kinematics {t['kinematics']:.1f}, "
        f"orientation {t['orientation']:.1f}",
        "wrote " + ", ".join(str(f) for f in files)])


def _plain(o):
    """numpy scalars and arrays as JSON numbers and lists."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def run_stokes_case(case, out, *, viscosity, orientation_params=None, inlet=None, progress=True):
    """Run ``case`` (a :class:`moldfiber.pipeline.case.Case`) with its Stokes solver; return the summary dict."""
    wall0 = time.perf_counter()
    out = Path(out)
    nm, pr, st = case.numerics, case.process, case.stokes
    where = f"case file {case.path}"
    if pr.flow_rate is None:
        raise ValueError(f"{where}: the Stokes solvers take [process] flow_rate (m^3/s) only")
    dim = 2 if nm.solver == "stokes_2d" else 3
    if dim == 2 and not (st.width and st.width > 0):
        raise ValueError(f"{where}: solver stokes_2d needs [stokes] width (m): the section's share of the "
                         "flow rate is flow_rate / width")
    cav = load_volume_mesh(case.mesh.file, dim=dim, params=case.mesh.params)
    q = pr.flow_rate / st.width if dim == 2 else pr.flow_rate
    settings = StokesSettings(steps=nm.steps, growth=nm.growth, linear_solver=st.linear_solver,
                              picard_tol=st.picard_tol, picard_max=st.picard_max, air_ratio=st.air_ratio,
                              domain=st.domain)
    frames = _Frames(out, cav, case.output.frames)
    ori = None
    if case.orientation is not None:
        o = case.orientation
        ori = make_orientation(cav, model=o.model, closure=o.closure, params=orientation_params, inlet=inlet,
                                 settings=dict(coupling=o.coupling, tol=o.tol, l_tol=o.l_tol))
    rec = AtFill(cav.n_nodes)
    last = {}

    def on_step(s):
        frames(s)
        rec(s)
        if ori is not None:
            ori(s)
        last["s"] = s

    res = stokes_fill(cav, viscosity, flow_rate=q, settings=settings, callback=on_step, progress=progress)
    s = last["s"]
    extra = {"mz_at_fill": np.nan_to_num(rec.mz, nan=-1.0)}
    if ori is not None:
        extra["A"] = ori.A
    fill_time = np.where(np.isfinite(res.fill_time), res.fill_time, -1.0)
    write_stokes_vtu(out / "final.vtu", cav, fill_fraction=res.fill, fill_time=fill_time,
                     pressure=s.pressure, velocity=s.u[:, 0], mz=s.mz[:, 0], **extra)
    probes = {}
    size = float(case.mesh.params.get("size", 0.0)) or float(np.cbrt(np.mean(cav.element_volumes())))
    for name, node in cav.points.items():
        x0 = cav.mesh.p[:-1, node]
        zc, mz = through_thickness(cav, np.maximum(rec.mz, 0.5), x0, half_width=2.0 * size, bins=10)
        _, mz_raw = through_thickness(cav, rec.mz, x0, half_width=2.0 * size, bins=10)
        png = _plot_profile(out / f"mz_{name}.png", zc, {"Mz (clipped at 0.5)": mz, "Mz": mz_raw},
                            xlabel="Mz when the node first fills",
                            title=f"{case.path.stem}: {name}, Mz through the thickness")
        entry = {"node": int(node), "fill_time_s": float(res.fill_time[node]), "z_over_h": zc.tolist(),
                 "mz": mz.tolist(), "mz_unclipped": mz_raw.tolist(), "mz_png": str(png)}
        if ori is not None:
            _, A = through_thickness(cav, ori.A, x0, half_width=2.0 * size, bins=10)
            ok = np.all(np.isfinite(A), axis=(1, 2))  # bins without a node are left out
            csv = write_orientation_profile(out / f"orientation_{name}.csv", zc[ok], components=A[ok],
                                            metadata={"position": name, "frame": "end of fill",
                                                      "solver": nm.solver})
            png_a = _plot_profile(out / f"orientation_{name}.png", zc,
                                  {"A11": A[:, 0, 0], "A22": A[:, 1, 1], "A33": A[:, 2, 2]},
                                  xlabel="A_ii at the end of fill", title=f"{case.path.stem}: {name}")
            entry.update(orientation_csv=str(csv), orientation_png=str(png_a))
        probes[name] = entry
    summary = {
        "case": str(case.path), "solver": nm.solver, "mesh": str(case.mesh.file), "viscosity_law": viscosity.law,
        "fill_time_s": res.fill_time_s if np.isfinite(res.fill_time_s) else None,
        "flow_rate": q, "flow_rate_unit": "m^2/s per m of width" if dim == 2 else "m^3/s",
        "time_s": res.time_s, "gate_pressure_Pa": res.gate_pressure_Pa, "max_pressure_Pa": res.max_pressure_Pa,
        "filled_fraction": res.filled_fraction, "short_shot": res.short_shot,
        "n_nodes": cav.n_nodes, "n_elements": int(cav.mesh.t.shape[1]), "unknowns": res.unknowns,
        "n_steps": res.n_steps, "n_solves": res.n_solves, "linear_iterations": res.linear_iterations,
        "max_mass_error": res.max_mass_error, "max_linear_residual": res.max_linear_residual, "probes": probes, "vtk": str(out / "fill.pvd"),
        "final_vtu": str(out / "final.vtu"),
        "orientation": ({"model": case.orientation.model, "time_s": ori.time_s, "stats": ori.stats()}
                        if ori is not None else "not computed: the case has no [orientation] table"),
    }
    summary["wall_time_s"] = time.perf_counter() - wall0
    summary["time_split_s"] = {"flow": res.solve_time_s, "kinematics": res.kinematics_time_s,
                               "orientation": ori.time_s if ori is not None else 0.0,
                               "total": summary["wall_time_s"]}
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=_plain))
    return summary
