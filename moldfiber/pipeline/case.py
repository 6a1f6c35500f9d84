"""Case files: TOML -> frozen keyword-only dataclasses, and the pipeline that runs them.

A case (see ``cases/plate.toml``) has the tables ``[mesh]``, ``[material]``,
``[process]``, ``[numerics]``, ``[output]`` and, optionally,
``[orientation]`` (without it no orientation is computed), ``[thermal]``
(without it the fill is isothermal at the melt temperature, bit for bit the
fill of earlier versions) and ``[packing]`` (packing and holding after the
fill; needs ``[thermal]``). Paths are
relative to the case file. Any key not listed here is an error that names
the key and the file.

``run_case(case_path, out_dir)`` meshes, fills, writes ``summary.json`` and a
VTK time series (``fill.pvd`` + ``fill_NNNN.vtu``) into ``out_dir`` and
returns the summary. Summary keys (SI units): ``fill_time_s`` (None for a
short shot), ``time_s``, ``gate_pressure_Pa``, ``flow_rate_m3s`` (one entry
per step, at the step start), ``max_pressure_Pa``, ``filled_fraction``,
``short_shot``, ``unfilled_regions``, ``n_nodes``, ``n_elements``,
``n_layers``, ``n_steps``, ``n_pressure_solves``, ``max_mass_error``
(relative), ``solve_time_s``, ``kinematics_time_s``, ``wall_time_s``, and
``probes`` (per probe: node, time it filled, ``z_over_h`` and ``mz`` through
the thickness then), ``weld_lines`` (weld and meld node counts, smallest
meeting angle: :mod:`moldfiber.post.weld`), ``orientation`` and
``time_split_s``; thermal cases add ``thermal`` (the energy balance of the
fill and packing, J, relative to the mold temperature; per probe the layer
temperatures and the frozen share of the gap at the end) and ``packing``
(time, holding pressure, gate flow, cavity mass and gate frozen share per
packing step; when and why packing ended). VTK point fields: ``fill_fraction``, ``fill_time``
(-1 before filling), ``pressure``, ``shear_rate_gap_avg``,
``flow_per_width``, ``velocity_mid``, ``mz_gap_mean``, ``velocity_layer_KK``
and ``mz_layer_KK`` per layer, and in the final frame ``meeting_angle`` (deg,
-1 where no fronts meet) and ``weld_line``; cell fields ``thickness`` and
``region``.
"""

import dataclasses
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from moldfiber.solvers.hele_shaw import FillSettings, fill
from moldfiber.post.weld import WELD_ANGLE_DEG, weld_lines
from moldfiber.io.materials import load_material, read_toml
from moldfiber.io.mesh import load_mesh
from moldfiber.physics.rheology import make_viscosity

logger = logging.getLogger(__name__)

__all__ = ["Case", "load_case", "run_case"]


@dataclass(frozen=True, kw_only=True)
class MeshConfig:
    """``file``: gmsh source (``.py``/``.geo``/``.msh``); ``params``: its build keywords (m);
    ``thickness``: region -> full gap (m), overriding the script's defaults."""

    file: Path
    params: dict = field(default_factory=dict)
    thickness: dict = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class MaterialConfig:
    """``preset`` (name or TOML path) and/or an inline ``viscosity`` table that replaces the preset's."""

    preset: str | None = None
    viscosity: dict | None = None


@dataclass(frozen=True, kw_only=True)
class ProcessConfig:
    """Injection: exactly one of ``flow_rate`` (m^3/s), ``gate_pressure`` (Pa), ``flow_rate_profile``
    (``[[t_s, Q_m3s], ...]``, piecewise constant); ``melt_temperature`` (K); ``max_pressure`` (Pa);
    ``switchover`` (filled fraction for velocity/pressure switchover); ``end_time`` (s)."""

    flow_rate: float | None = None
    gate_pressure: float | None = None
    flow_rate_profile: list | None = None
    melt_temperature: float | None = None
    max_pressure: float = float("inf")
    switchover: float = 0.99
    end_time: float = float("inf")


_FS = FillSettings()


@dataclass(frozen=True, kw_only=True)
class NumericsConfig:
    """Numerical settings; defaults are those of :class:`moldfiber.solvers.hele_shaw.FillSettings`."""

    layers: int = _FS.layers
    steps: int = _FS.steps
    growth: float = _FS.growth
    linear_solver: str = _FS.linear_solver
    picard_tol: float = _FS.picard_tol
    picard_max: int = _FS.picard_max
    solver: str = "hele_shaw"  # or "stokes_2d" (x-z section), "stokes_3d" (moldfiber.pipeline.stokes)


@dataclass(frozen=True, kw_only=True)
class StokesConfig:
    """Stokes solvers only: ``width`` (m) of the part a section stands for (its flow is
    ``flow_rate / width`` per unit width); ``air_ratio``: air/melt viscosity; ``linear_solver``:
    ``auto`` (direct in 2D and for small 3D systems, GMRES + AMG above), ``direct``, ``gmres`` or
    ``minres``; ``picard_tol``, ``picard_max``: the generalized-Newtonian iteration per step (relative
    viscosity change); ``domain``: ``auto`` (melt-only in 3D, two phases on a section), ``melt``
    (the melt and a one-element band, the open nodes at p = 0) or ``cavity`` (melt and air)."""

    width: float | None = None
    air_ratio: float = 1.0e-3
    linear_solver: str = "auto"
    picard_tol: float = 1.0e-3
    picard_max: int = 20
    domain: str = "auto"


@dataclass(frozen=True, kw_only=True)
class OrientationConfig:
    """Orientation transport: ``model`` and ``closure`` of the registry, ``params`` (for
    ``flow_dependent`` the material preset's sets unless given), ``inlet`` (``isotropic``,
    ``planar_isotropic`` or ``[a11, a22, a33, a12, a13, a23]``), and the numerics: ``coupling``
    (``implicit`` or ``split``), ``tol`` (largest change of A per Gauss-Seidel update at
    convergence), ``l_tol`` (relative change of L below which a rate is reused), ``symmetry``
    (mirror the lower layers when the kinematics are gap-wise symmetric)."""

    model: str = "flow_dependent"
    closure: str = "ibof"
    inlet: str | list = "isotropic"
    params: dict = field(default_factory=dict)
    coupling: str = "implicit"
    tol: float = 1e-4
    l_tol: float = 1e-2
    symmetry: bool = True


@dataclass(frozen=True, kw_only=True)
class OutputConfig:
    """``frames``: VTK frames over the fill (0: none); ``probes``: name -> [x, y] (m), added to the
    mesh's named points; ``vtk_layers``: write per-layer velocity and Mz arrays;
    ``orientation_frames``: layered orientation frames over the fill (the final state is always
    written); ``z_scale``: thickness exaggeration of the layered orientation mesh."""

    frames: int = 10
    probes: dict = field(default_factory=dict)
    vtk_layers: bool = True
    orientation_frames: int = 2
    z_scale: float = 1.0


@dataclass(frozen=True, kw_only=True)
class ThermalConfig:
    """Non-isothermal fill: ``mold_temperature`` (K, required), ``htc`` (melt-mold heat-transfer
    coefficient, W/(m^2 K); default inf: the melt touches the mold at its temperature),
    ``viscous_heating``; the melt data (``density`` kg/m^3, ``heat_capacity`` J/(kg K),
    ``conductivity`` W/(m K), ``no_flow_temperature`` K) come from the material preset's
    ``[thermal]`` table unless given inline as ``material = {...}``. The melt temperature is
    ``[process] melt_temperature``."""

    mold_temperature: float | None = None
    htc: float = float("inf")
    viscous_heating: bool = True
    material: dict | None = None


@dataclass(frozen=True, kw_only=True)
class PackingConfig:
    """Packing and holding after the fill (needs ``[thermal]``): ``pressure_profile``
    ``[[t_s, p_Pa], ...]`` at the gate, piecewise linear in the time since the end of fill, starting
    at 0 s (packing ends at its last time or when the gate freezes); ``steps`` over the profile;
    ``gate_freeze_fraction`` (frozen share of the gate's gap that ends packing); ``start_substeps``
    (the first step split geometrically, :class:`moldfiber.solvers.hele_shaw.PackingSettings`); the pvT data from
    the preset's ``[pvt]`` table (two-domain Tait, :mod:`moldfiber.physics.pvt`) unless given inline as
    ``pvt = {...}``. The velocity/pressure switchover is ``[process] switchover``."""

    pressure_profile: list | None = None
    steps: int = 50
    gate_freeze_fraction: float = 0.95
    start_substeps: int = 5
    pvt: dict | None = None


@dataclass(frozen=True, kw_only=True)
class Case:
    """A whole case; ``path`` is the TOML file it came from."""

    path: Path
    mesh: MeshConfig
    material: MaterialConfig
    process: ProcessConfig
    numerics: NumericsConfig = NumericsConfig()
    output: OutputConfig = OutputConfig()
    orientation: OrientationConfig | None = None
    thermal: ThermalConfig | None = None
    packing: PackingConfig | None = None
    stokes: StokesConfig = StokesConfig()


def _make(cls, table, where, path):
    if not isinstance(table, dict):
        raise ValueError(f"case file {path}: [{where}] must be a table")
    names = {f.name for f in dataclasses.fields(cls)}
    for key in table:
        if key not in names:
            raise ValueError(f"case file {path}: unknown key {key!r} in [{where}]; valid keys: "
                             f"{', '.join(sorted(names))}")
    return cls(**table)


def load_case(path) -> Case:
    """Read and check a case TOML file (unknown keys or tables are errors naming key and file)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"case file {path} does not exist")
    data = read_toml(path, "case file")
    tables = {"mesh": MeshConfig, "material": MaterialConfig, "process": ProcessConfig,
              "numerics": NumericsConfig, "output": OutputConfig, "orientation": OrientationConfig,
              "thermal": ThermalConfig, "packing": PackingConfig,
              "stokes": StokesConfig}
    for key in data:
        if key not in tables:
            raise ValueError(f"case file {path}: unknown table {key!r}; valid tables: {', '.join(tables)}")
    for key in ("mesh", "material", "process"):
        if key not in data:
            raise ValueError(f"case file {path}: missing table [{key}]")
    parts = {k: _make(cls, data[k], k, path) for k, cls in tables.items() if k in data}
    mesh = parts["mesh"]
    parts["mesh"] = dataclasses.replace(mesh, file=(path.parent / mesh.file).resolve())
    pr = parts["process"]
    if sum(x is not None for x in (pr.flow_rate, pr.gate_pressure, pr.flow_rate_profile)) != 1:
        raise ValueError(f"case file {path}: [process] needs exactly one of flow_rate, gate_pressure, "
                         "flow_rate_profile")
    if "thermal" in parts:
        if parts["thermal"].mold_temperature is None:
            raise ValueError(f"case file {path}: [thermal] needs mold_temperature (K)")
        if pr.melt_temperature is None:
            raise ValueError(f"case file {path}: [thermal] needs [process] melt_temperature (K)")
    if "packing" in parts:
        if "thermal" not in parts:
            raise ValueError(f"case file {path}: [packing] needs a [thermal] table (cooling and pvT of the melt)")
        if parts["packing"].pressure_profile is None:
            raise ValueError(f"case file {path}: [packing] needs pressure_profile = [[t_s, p_Pa], ...]")
    from moldfiber.pipeline.stokes import SOLVERS

    solver = parts.get("numerics", NumericsConfig()).solver
    if solver not in SOLVERS:
        raise ValueError(f"case file {path}: unknown [numerics] solver {solver!r}; valid solvers: {', '.join(SOLVERS)}")
    from moldfiber.solvers.stokes.fill import DOMAINS

    domain = parts.get("stokes", StokesConfig()).domain
    if domain not in DOMAINS:
        raise ValueError(f"case file {path}: unknown [stokes] domain {domain!r}; valid: {', '.join(DOMAINS)}")
    if solver != "hele_shaw" and ("thermal" in parts or "packing" in parts):
        raise ValueError(f"case file {path}: [thermal] and [packing] need [numerics] solver = \"hele_shaw\" "
                         f"(the Stokes solvers are isothermal), got {solver!r}")
    return Case(path=path, **parts)


def _preset_table(case, table, inline, what):
    """A table of the material preset (``[thermal]``, ``[pvt]``) unless given inline; (data, source)."""
    if inline is not None:
        return dict(inline), str(case.path)
    if case.material.preset is None:
        raise ValueError(f"case file {case.path}: {what} needs a [material] preset with a [{table}] table "
                         f"or an inline {table} table")
    preset = case.material.preset
    data = load_material(str((case.path.parent / preset).resolve()) if preset.endswith(".toml") else preset)
    if table not in data:
        raise ValueError(f"material {data['_file']} has no [{table}] table, needed by {what} of {case.path}")
    return dict(data[table]), data["_file"]


def _thermal(case):
    """(ThermalProcess, PackingSettings) of the case, None where its table is absent."""
    from moldfiber.solvers.hele_shaw.energy import ThermalMaterial
    from moldfiber.solvers.hele_shaw.packing import PackingSettings
    from moldfiber.solvers.hele_shaw.thermal_fill import ThermalProcess
    from moldfiber.physics.pvt import make_tait

    if case.thermal is None:
        return None, None
    th = case.thermal
    data, src = _preset_table(case, "thermal", th.material, "[thermal]")
    data.pop("source", None)
    keys = ("density", "heat_capacity", "conductivity", "no_flow_temperature")
    unknown, missing = sorted(set(data) - set(keys)), [k for k in keys if k not in data]
    if unknown or missing:
        raise ValueError(f"thermal data in {src}: unknown key(s) {unknown}, missing {missing}; "
                         f"expected {', '.join(keys)}")
    try:
        mat = ThermalMaterial(**{k: float(data[k]) for k in keys})
        proc = ThermalProcess(material=mat, melt_temperature=float(case.process.melt_temperature),
                              mold_temperature=float(th.mold_temperature), htc=float(th.htc),
                              viscous_heating=bool(th.viscous_heating))
    except ValueError as exc:
        raise ValueError(f"case file {case.path} / {src}: {exc}") from exc
    pk = None
    if case.packing is not None:
        pdata, psrc = _preset_table(case, "pvt", case.packing.pvt, "[packing]")
        try:
            prof = tuple(tuple(map(float, r)) for r in case.packing.pressure_profile)
            pk = PackingSettings(pressure_profile=prof, pvt=make_tait(pdata, psrc), steps=int(case.packing.steps),
                                 gate_freeze_fraction=float(case.packing.gate_freeze_fraction),
                                 start_substeps=int(case.packing.start_substeps))
        except (ValueError, TypeError) as exc:
            raise ValueError(f"case file {case.path}: [packing]: {exc}") from exc
    return proc, pk


def _thermal_summary(res, probes):
    """Energy balance and probe temperatures of a thermal run (JSON-ready)."""
    st = res.thermal
    out = {"energy_balance_fill": {k: float(v) for k, v in st.end_of_fill.items()}}
    if res.packing is not None:
        out["energy_balance_fill_and_packing"] = {k: float(v) for k, v in st.balance(res.fill).items()}
    out["note"] = ("J relative to the mold temperature: stored_change = inflow + dissipation - wall; the residual "
                   "is the scheme's conservation error (round-off in the fill; in packing the volumetric heat "
                   "capacity is held constant while melt is packed in, so the packed melt's heat is not stored)")
    out["mold_temperature_K"] = st.proc.mold_temperature
    out["melt_temperature_K"] = st.proc.melt_temperature
    out["no_flow_temperature_K"] = st.mat.no_flow_temperature
    fz = st.frozen()
    out["probes"] = {name: {"temperature_K": st.T[node].tolist(),
                            "frozen_gap_fraction": float(fz[node] @ st.width / 2.0)}
                     for name, node in probes.items()}
    out["energy_equation_time_s"] = st.wall_s
    return out


def _viscosity(case):
    mat = case.material
    spec, src = mat.viscosity, str(case.path)
    if mat.preset is not None:
        preset = mat.preset
        if preset.endswith(".toml"):
            preset = str((case.path.parent / preset).resolve())
        data = load_material(preset)
        if spec is None:
            if "viscosity" not in data:
                raise ValueError(f"material {data['_file']} has no [viscosity] table")
            spec, src = data["viscosity"], data["_file"]
    if spec is None:
        raise ValueError(f"case file {case.path}: [material] needs a preset or a viscosity table")
    return make_viscosity(spec, temperature=case.process.melt_temperature, source=src)


def _chain(*fns):
    def call(step):
        for fn in fns:
            fn(step)

    return call


def _orientation_params(case):
    """Model parameters of the case; ``flow_dependent`` takes the material preset's sets by default."""
    o = case.orientation
    params = dict(o.params)
    if o.model == "flow_dependent" and not {"shear", "elongation", "material"} & params.keys():
        if case.material.preset is None:
            raise ValueError(f"case file {case.path}: [orientation] model flow_dependent needs params "
                             "(shear/elongation or material) or a [material] preset with orientation data")
        preset = case.material.preset
        params["material"] = str((case.path.parent / preset).resolve()) if preset.endswith(".toml") else preset
    return params


def _orientation_run(case, cavity, out):
    """The orientation fill-step callback of a case; bad settings are errors naming the case file."""
    from moldfiber.solvers.hele_shaw.gapwise import layer_positions
    from moldfiber.io.orientation_output import OrientationWriter
    from moldfiber.solvers.transport.run import OrientationRun, inlet_tensor

    o, K = case.orientation, case.numerics.layers
    zeta, _ = layer_positions(K)
    nf = int(case.output.orientation_frames)
    writer = OrientationWriter(out / "orientation.pvd", cavity.mesh.p.T, cavity.mesh.t.T,
                               0.5 * cavity.nodal_thickness(), zeta, z_scale=case.output.z_scale)
    try:
        run = OrientationRun(cavity, K, model=o.model, closure=o.closure, params=_orientation_params(case),
                             inlet=inlet_tensor(o.inlet, f"case file {case.path}: [orientation] inlet"),
                             settings=dict(coupling=o.coupling, tol=o.tol, l_tol=o.l_tol), writer=writer,
                             frame_fractions=[(i + 1) / (nf + 1) for i in range(nf)], symmetry=o.symmetry)
    except ValueError as exc:  # unknown model, closure, coupling, bad parameters
        raise ValueError(f"case file {case.path}: [orientation]: {exc}") from exc
    return run


def _weld_summary(meeting, weld):
    found = np.isfinite(meeting)
    return {"weld_nodes": int(weld.sum()), "meld_nodes": int((found & ~weld).sum()),
            "min_meeting_angle_deg": float(meeting[found].min()) if found.any() else None,
            "note": f"meeting angle of converging fronts (0 deg head-on); weld line below {WELD_ANGLE_DEG:g} deg, "
                    "meld line above; VTK fields meeting_angle (-1: no meeting) and weld_line"}


def _finish_orientation(run, out, probes, cavity, weld_fields, stage="end of fill"):
    from moldfiber.io.orientation_output import write_profiles

    t0 = time.perf_counter()
    A, writer, zeta = run.full_A(), run.writer, run.zeta
    final = out / "orientation_final.vtu"
    writer.write_final(final, A, **run.fields(), **weld_fields)
    t_last = run.last.time + run.last.dt if run.last is not None else 0.0
    writer.series.frames.append((t_last, final.name))   # the final state closes the series
    writer.series.write()
    paths = write_profiles(out, probes, zeta, A, points=cavity.mesh.p.T, frame=stage, time=t_last)
    from moldfiber.post.orientation_plots import plot_orientation_map

    omap = plot_orientation_map(out / "orientation_map.png", cavity.mesh.p.T, cavity.mesh.t.T, A, zeta,
                                title=f"{run.summary_model()} at the {stage}",
                                weld=weld_fields["weld_line"] > 0)
    run.output_s += time.perf_counter() - t0
    summ = run.summary()
    summ.update(vtk=str(out / "orientation.pvd"), final_vtu=str(final), map_png=str(omap),
                profiles={k: [str(p) for p in v] for k, v in paths.items()})
    return summ


def _run_stokes(case, out, visc, progress):
    from moldfiber.pipeline.stokes import run_stokes_case
    from moldfiber.solvers.transport.run import inlet_tensor

    kw = {}
    if case.orientation is not None:
        kw = dict(orientation_params=_orientation_params(case),
                  inlet=inlet_tensor(case.orientation.inlet, f"case file {case.path}: [orientation] inlet"))
    return run_stokes_case(case, out, viscosity=visc, progress=progress, **kw)


def run_case(case_path, out_dir, *, progress=True, on_step=()) -> dict:
    """Run a case (file or :class:`Case`); write ``summary.json`` and the VTK series; return the summary.

    ``on_step``: extra callables, each called with every
    :class:`moldfiber.solvers.hele_shaw.FillStep` after the frame writer (e.g. the
    orientation transport).
    """
    from moldfiber.io.fill_output import FrameWriter, probe_nodes

    wall0 = time.perf_counter()
    case = case_path if isinstance(case_path, Case) else load_case(case_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if case.numerics.solver != "hele_shaw":
        return _run_stokes(case, out, _viscosity(case), progress)
    cavity = load_mesh(case.mesh.file, params=case.mesh.params, thickness=case.mesh.thickness)
    visc = _viscosity(case)
    nm, pr = case.numerics, case.process
    settings = FillSettings(layers=nm.layers, steps=nm.steps, growth=nm.growth, linear_solver=nm.linear_solver,
                            picard_tol=nm.picard_tol, picard_max=nm.picard_max)
    thermal, packing = _thermal(case)
    probes = probe_nodes(cavity, case.output.probes)
    writer = FrameWriter(out / "fill.pvd", cavity, case.output, probes)
    orient = _orientation_run(case, cavity, out) if case.orientation is not None else None
    steps = (writer, *((orient,) if orient else ()), *on_step)
    try:
        res = fill(cavity, visc, flow_rate=pr.flow_rate, gate_pressure=pr.gate_pressure,
                   profile=pr.flow_rate_profile, max_pressure=pr.max_pressure, switchover=pr.switchover,
                   end_time=pr.end_time, settings=settings, callback=_chain(*steps), progress=progress,
                   thermal=thermal, packing=packing)
    except BaseException:
        if orient is not None:   # join the transport's worker thread (its own error, if any, is lost)
            try:
                orient.close()
            except Exception:
                pass
        raise
    meeting, weld = weld_lines(cavity.mesh.p.T, cavity.mesh.t.T, res.fill_time)
    weld_fields = {"meeting_angle": np.nan_to_num(meeting, nan=-1.0), "weld_line": weld.astype(float)}
    writer.finish(res, **weld_fields)
    stage = "end of packing" if res.packing is not None else "end of fill"
    orientation = (_finish_orientation(orient, out, probes, cavity, weld_fields, stage) if orient else
                   "not computed: the case has no [orientation] table")
    summary = {
        "case": str(case.path), "mesh": str(case.mesh.file), "viscosity_law": visc.law,
        "fill_time_s": res.fill_time_s if np.isfinite(res.fill_time_s) else None,
        "time_s": res.time_s, "gate_pressure_Pa": res.gate_pressure_Pa, "flow_rate_m3s": res.flow_rate_m3s,
        "max_pressure_Pa": res.max_pressure_Pa, "filled_fraction": res.filled_fraction,
        "short_shot": res.short_shot, "unfilled_regions": res.unfilled_regions,
        "n_nodes": cavity.n_nodes, "n_elements": int(cavity.mesh.t.shape[1]), "n_layers": nm.layers,
        "n_steps": res.n_steps, "n_pressure_solves": res.n_solves, "max_mass_error": res.max_mass_error,
        "solve_time_s": res.solve_time_s, "kinematics_time_s": res.kinematics_time_s,
        "probes": writer.probe_summary(), "vtk": str(out / "fill.pvd"),
        "weld_lines": _weld_summary(meeting, weld),
        "orientation": orientation,
        "wall_time_s": time.perf_counter() - wall0,
    }
    if thermal is not None:
        summary["thermal"] = _thermal_summary(res, probes)
        summary["packing"] = res.packing if res.packing is not None else 'not computed: no [packing] table'
        from moldfiber.post.thermal_plots import plot_thermal

        summary["thermal"]["plot_png"] = str(plot_thermal(out / "thermal.png", summary))
    summary["time_split_s"] = {
        "flow": res.solve_time_s, "kinematics": res.kinematics_time_s,
        "orientation": orientation["time_s"] if isinstance(orientation, dict) else 0.0,
        "orientation_output": orientation["output_time_s"] if isinstance(orientation, dict) else 0.0,
        # the transport ran in a worker thread beside the fill: this much of the stages overlapped
        "overlap": orientation["overlap_s"] if isinstance(orientation, dict) else 0.0,
        "total": summary["wall_time_s"]}
    if thermal is not None:
        summary["time_split_s"]["thermal"] = res.thermal.wall_s   # energy steps (fill and packing)
    ts = summary["time_split_s"]
    # meshing, fill frames, setup: total = flow + kinematics + orientation + output + other - overlap
    ts["other"] = ts["total"] + ts["overlap"] - sum(v for k, v in ts.items() if k not in ("total", "overlap"))
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary
