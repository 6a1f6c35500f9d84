"""The ``stokes_2d`` (x-z section) and ``stokes_3d`` (volume) case solvers.

The mesh script draws a section or a volume with the contract of
:mod:`moldfiber.io.volume_mesh`; ``[process] flow_rate`` is m^3/s, and a
section takes ``flow_rate / [stokes] width`` per unit width. Writes into the
output folder: ``summary.json``, ``fill.pvd`` with its frames (fill fraction,
fill time, pressure, velocity, Mz), ``final.vtu`` (also ``mz_at_fill``, and
``A`` with the orientation), and for every probe ``mz_<probe>.png`` (Mz
through the thickness when the node first fills, as the seed's Figure 14b)
and, with orientation, ``orientation_<probe>.csv``/``.png`` (the reference
profile format of :mod:`moldfiber.io.reference`, readable by ``moldfiber compare``).
Its summary sub-table: ``stokes``.
"""

import time

import numpy as np

from moldfiber.io.fill_output import FrameWriter
from moldfiber.io.reference import write_orientation_profile
from moldfiber.io.stokes_vtu import stokes_frame
from moldfiber.io.volume_mesh import load_volume_mesh
from moldfiber.pipeline import inputs
from moldfiber.pipeline.solver import Solver
from moldfiber.pipeline.summary import Summary, plausibility_warnings
from moldfiber.post.profile_plots import plot_profile
from moldfiber.post.through_thickness import through_thickness
from moldfiber.solvers.callbacks import StepCallbacks
from moldfiber.solvers.stokes.fill import DOMAINS, StokesSettings, stokes_fill
from moldfiber.solvers.stokes.record import AtFill
from moldfiber.solvers.transport.volume import make_orientation

__all__ = ["Stokes"]

_NOTES = {"mesh.thickness": "the mesh resolves the thickness",
          "numerics.layers": "the mesh resolves the thickness",
          "numerics.linear_solver": "use [stokes] linear_solver",
          "numerics.picard_tol": "use [stokes] picard_tol", "numerics.picard_max": "use [stokes] picard_max",
          "process": "the Stokes solvers take [process] flow_rate (m^3/s) and melt_temperature only",
          "output": "it writes the frames and the profiles at the mesh's named points",
          "thermal": "the Stokes solvers are isothermal; [thermal] and [packing] need [numerics] solver "
                     "= \"hele_shaw\"",
          "packing": "the Stokes solvers are isothermal; [thermal] and [packing] need [numerics] solver "
                     "= \"hele_shaw\"",
          "stokes.width": "a volume takes the whole flow rate"}


class Stokes(Solver):
    """Stokes fill of a section (``dim = 2``) or a volume (``dim = 3``): :func:`moldfiber.solvers.stokes.fill.stokes_fill`."""

    def __init__(self, dim):
        self.dim = dim
        self.name = f"stokes_{dim}d"
        orientation = {"model", "closure", "params", "inlet"}
        stokes = {"air_ratio", "linear_solver", "picard_tol", "picard_max", "domain"}
        if dim == 2:   # the section is one layer of the Hele-Shaw transport, with its settings
            orientation |= {"coupling", "tol", "l_tol"}
            stokes |= {"width"}
        self.honours = {"mesh": {"file", "params"}, "material": "*",
                        "process": {"flow_rate", "melt_temperature"}, "numerics": {"solver", "steps", "growth"},
                        "stokes": stokes, "orientation": orientation, "output": {"frames"}}
        self.notes = dict(_NOTES)
        self.notes["orientation"] = ("the tetrahedral transport has its own numerics" if dim == 3
                                     else "the section is a single layer, it has no mirror symmetry")

    def check(self, case):
        where = f"case file {case.path}"
        if case.thermal is not None or case.packing is not None:
            raise ValueError(f"{where}: [thermal] and [packing] need [numerics] solver = \"hele_shaw\" "
                             f"(the Stokes solvers are isothermal), got {self.name!r}")
        super().check(case)
        if case.stokes.domain not in DOMAINS:
            raise ValueError(f"{where}: unknown [stokes] domain {case.stokes.domain!r}; valid: {', '.join(DOMAINS)}")
        if case.process.flow_rate is None:
            raise ValueError(f"{where}: the Stokes solvers take [process] flow_rate (m^3/s) only")
        if self.dim == 2 and not (case.stokes.width and case.stokes.width > 0):
            raise ValueError(f"{where}: solver stokes_2d needs [stokes] width (m): the section's share of the "
                             "flow rate is flow_rate / width")

    def _orientation(self, case, cav):
        if case.orientation is None:
            return None
        o = case.orientation
        settings = dict(coupling=o.coupling, tol=o.tol, l_tol=o.l_tol) if self.dim == 2 else None
        return make_orientation(cav, model=o.model, closure=o.closure, params=inputs.orientation_params(case),
                                inlet=inputs.orientation_inlet(case), settings=settings)

    def run(self, case, out, *, progress=True, on_step=()):
        wall0 = time.perf_counter()
        visc = inputs.viscosity(case)
        nm, pr, st = case.numerics, case.process, case.stokes
        dim = self.dim
        cav = load_volume_mesh(case.mesh.file, dim=dim, params=case.mesh.params)
        q = pr.flow_rate / st.width if dim == 2 else pr.flow_rate
        settings = StokesSettings(steps=nm.steps, growth=nm.growth, linear_solver=st.linear_solver,
                                  picard_tol=st.picard_tol, picard_max=st.picard_max, air_ratio=st.air_ratio,
                                  domain=st.domain)
        nf = int(case.output.frames)
        frames = FrameWriter(out / "fill.pvd", cav.nodal_volumes(), [(i + 1) / (nf + 1) for i in range(nf)],
                             stokes_frame(cav))
        ori = self._orientation(case, cav)
        rec = AtFill(cav.n_nodes)
        res = stokes_fill(cav, visc, flow_rate=q, settings=settings, callback=StepCallbacks(frames, rec, ori, *on_step),
                          progress=progress)
        s = frames.last
        extra = {"mz_at_fill": np.nan_to_num(rec.mz, nan=-1.0)}
        if ori is not None:
            extra["A"] = ori.A
        fill_time = np.where(np.isfinite(res.fill_time), res.fill_time, -1.0)
        stokes_frame(cav)(out / "final.vtu", s, fill_time, fill=res.fill, **extra)
        probes = self._probes(case, cav, res, rec, ori, out)
        orientation = ({"model": case.orientation.model, "time_s": ori.time_s, "stats": ori.stats()}
                       if ori is not None else "not computed: the case has no [orientation] table")
        summary = Summary(
            solver=self.name, case=str(case.path), mesh=str(case.mesh.file), viscosity_law=visc.law,
            fill_time_s=res.fill_time_s if np.isfinite(res.fill_time_s) else None,
            time_s=res.time_s, gate_pressure_Pa=res.gate_pressure_Pa, max_pressure_Pa=res.max_pressure_Pa,
            filled_fraction=res.filled_fraction, short_shot=res.short_shot, n_nodes=cav.n_nodes,
            n_elements=int(cav.mesh.t.shape[1]), n_layers=None, n_steps=res.n_steps, n_solves=res.n_solves,
            max_mass_error=res.max_mass_error, probes=probes, orientation=orientation, vtk=str(out / "fill.pvd"),
            extras={"stokes": {"flow_rate": q, "flow_rate_unit": "m^2/s per m of width" if dim == 2 else "m^3/s",
                               "unknowns": res.unknowns, "linear_iterations": res.linear_iterations,
                               "max_linear_residual": res.max_linear_residual,
                               "final_vtu": str(out / "final.vtu")}})
        summary.wall_time_s = time.perf_counter() - wall0
        summary.time_split_s = {"flow": res.solve_time_s, "kinematics": res.kinematics_time_s,
                                "orientation": ori.time_s if ori is not None else 0.0,
                                "total": summary.wall_time_s}
        summary.warnings = plausibility_warnings(summary, max_pressure=case.process.max_pressure)
        return summary

    def _probes(self, case, cav, res, rec, ori, out):
        """Mz (and A) through the thickness at the mesh's named points, with their CSV and PNG files."""
        probes = {}
        size = float(case.mesh.params.get("size", 0.0)) or float(np.cbrt(np.mean(cav.element_volumes())))
        for name, node in cav.points.items():
            x0 = cav.mesh.p[:-1, node]
            zc, mz = through_thickness(cav, np.maximum(rec.mz, 0.5), x0, half_width=2.0 * size, bins=10)
            _, mz_raw = through_thickness(cav, rec.mz, x0, half_width=2.0 * size, bins=10)
            png = plot_profile(out / f"mz_{name}.png", zc, {"Mz (clipped at 0.5)": mz, "Mz": mz_raw},
                               xlabel="Mz when the node first fills",
                               title=f"{case.path.stem}: {name}, Mz through the thickness")
            filled = bool(np.isfinite(res.fill_time[node]))   # unfilled: the inlet orientation, not a result
            entry = {"node": int(node), "fill_time_s": float(res.fill_time[node]), "filled": filled,
                     "z_over_h": zc.tolist(),
                     "mz": mz.tolist(), "mz_unclipped": mz_raw.tolist(), "mz_png": str(png)}
            if ori is not None:
                _, A = through_thickness(cav, ori.A, x0, half_width=2.0 * size, bins=10)
                ok = np.all(np.isfinite(A), axis=(1, 2))  # bins without a node are left out
                csv = write_orientation_profile(out / f"orientation_{name}.csv", zc[ok], components=A[ok],
                                                metadata={"position": name, "frame": "end of fill",
                                                          "solver": self.name,
                                                          "filled": "true" if filled else "false"})
                png_a = plot_profile(out / f"orientation_{name}.png", zc,
                                     {"A11": A[:, 0, 0], "A22": A[:, 1, 1], "A33": A[:, 2, 2]},
                                     xlabel="A_ii at the end of fill", title=f"{case.path.stem}: {name}")
                entry.update(orientation_csv=str(csv), orientation_png=str(png_a))
            probes[name] = entry
        return probes
