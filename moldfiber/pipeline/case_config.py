"""The tables of a case file as frozen keyword-only dataclasses (one source of defaults).

Each field is a key of its table; its ``#:`` comment is the reference text of
the case-file documentation and its ``valid(...)`` metadata the values the
loader accepts. Paths are relative to the case file.
"""

from dataclasses import dataclass, field
from pathlib import Path

from moldfiber.pipeline.config import valid
from moldfiber.solvers.hele_shaw import FillSettings
from moldfiber.solvers.hele_shaw.linsolve import METHODS
from moldfiber.solvers.transport.settings import COUPLINGS

__all__ = ["MeshConfig", "MaterialConfig", "ProcessConfig", "NumericsConfig", "StokesConfig",
           "OrientationConfig", "OutputConfig", "ThermalConfig", "PackingConfig", "Case"]


@dataclass(frozen=True, kw_only=True)
class MeshConfig:
    """``[mesh]``: the mesh (a gmsh source or another tool's midsurface mesh) and its data."""

    #: Mesh source, relative to the case file: a gmsh script (``.py``), a gmsh geometry (``.geo``), a
    #: gmsh mesh (``.msh``) or a midsurface triangle mesh read with meshio: VTK (``.vtu``, ``.vtk``),
    #: Abaqus (``.inp``), STL (``.stl``), Wavefront (``.obj``), Nastran (``.bdf``, ``.nas``).
    file: Path
    #: Build keywords of the mesh script, e.g. ``size`` (element size, m).
    params: dict = field(default_factory=dict)
    #: Full gap thickness (m): one number for the whole part, or a table region name -> m (overrides
    #: the script's defaults and a Nastran file's PSHELL thicknesses).
    thickness: dict | float = field(default_factory=dict, metadata=valid(gt=0, finite=True))
    #: Name of a cell field (full gap per triangle, m) or point field (per node, averaged over each
    #: triangle) of a meshio file that gives the thickness instead of ``thickness``.
    thickness_field: str | None = None
    #: Name of an integer cell field of a meshio file whose values are the regions (named by their
    #: numbers, or by the file's field data where the format keeps it), instead of its element sets.
    region_field: str | None = None
    #: The gate by coordinates instead of the mesh's ``gate`` group: ``[[x, y, z], ...]`` (m, the
    #: nearest node of each) or ``{ line = [[x0, y0, z0], [x1, y1, z1]], tol = 1e-4 }`` (m: the
    #: boundary nodes within ``tol`` of the segment, by default half the local element size).
    gate: list | dict | None = None


@dataclass(frozen=True, kw_only=True)
class MaterialConfig:
    """``[material]``: a material preset and/or an inline viscosity law."""

    #: Material data file: a preset name (``pbt_gf30``) or a TOML path.
    preset: str | None = None
    #: Inline viscosity law that replaces the preset's, e.g. ``{ law = "power_law", m = 2.0e4, n = 0.4 }``
    #: (parameters in SI units: Pa s^n, Pa s, K).
    viscosity: dict | None = None


@dataclass(frozen=True, kw_only=True)
class ProcessConfig:
    """``[process]``: injection; exactly one of ``flow_rate``, ``gate_pressure``, ``flow_rate_profile``."""

    #: Volumetric flow rate at the gate (m^3/s).
    flow_rate: float | None = field(default=None, metadata=valid(gt=0, finite=True))
    #: Gate pressure (Pa).
    gate_pressure: float | None = field(default=None, metadata=valid(gt=0, finite=True))
    #: Flow rate over time, ``[[t_s, Q_m3s], ...]`` (s, m^3/s), piecewise constant.
    flow_rate_profile: list | None = None
    #: Melt temperature (K).
    melt_temperature: float | None = field(default=None, metadata=valid(gt=0, finite=True,
                                                                      what="a positive temperature (K)"))
    #: Machine pressure limit at the gate (Pa).
    max_pressure: float = field(default=float("inf"), metadata=valid(gt=0))
    #: Filled volume fraction (-) of the velocity/pressure switchover.
    switchover: float = field(default=0.99, metadata=valid(gt=0, le=1))
    #: End time of the fill (s).
    end_time: float = field(default=float("inf"), metadata=valid(gt=0))


_FS = FillSettings()


@dataclass(frozen=True, kw_only=True)
class NumericsConfig:
    """``[numerics]``: the solver and its discretisation."""

    #: Gap-wise layers (-) of the Hele-Shaw solver.
    layers: int = field(default=_FS.layers, metadata=valid(ge=1))
    #: Number of time steps (-) over the fill.
    steps: int = field(default=_FS.steps, metadata=valid(ge=1))
    #: Growth factor (-) of the time step.
    growth: float = field(default=_FS.growth, metadata=valid(gt=0, finite=True))
    #: Linear solver of the Hele-Shaw pressure equation.
    linear_solver: str = field(default=_FS.linear_solver, metadata=valid(choices=METHODS))
    #: Relative viscosity change (-) that ends the generalized-Newtonian iteration of a Hele-Shaw step.
    picard_tol: float = field(default=_FS.picard_tol, metadata=valid(gt=0, lt=1))
    #: Largest number (-) of generalized-Newtonian iterations per Hele-Shaw step.
    picard_max: int = field(default=_FS.picard_max, metadata=valid(ge=1))
    #: Solver by name: ``hele_shaw``, ``stokes_2d`` (an x-z section) or ``stokes_3d`` (a volume).
    solver: str = "hele_shaw"


@dataclass(frozen=True, kw_only=True)
class StokesConfig:
    """``[stokes]``: settings of the Stokes solvers only."""

    #: Width (m) of the part a section stands for (its flow is ``flow_rate / width`` per unit width).
    width: float | None = field(default=None, metadata=valid(gt=0, finite=True))
    #: Air-to-melt viscosity ratio (-).
    air_ratio: float = field(default=1.0e-3, metadata=valid(gt=0, le=1))
    #: ``auto`` (direct in 2D and for small 3D systems, GMRES + AMG above), ``direct``, ``gmres``
    #: or ``minres``.
    linear_solver: str = field(default="auto", metadata=valid(choices=("auto", "direct", "gmres", "minres")))
    #: Relative viscosity change (-) that ends the generalized-Newtonian iteration of a step.
    picard_tol: float = field(default=1.0e-3, metadata=valid(gt=0, lt=1))
    #: Largest number (-) of generalized-Newtonian iterations per step.
    picard_max: int = field(default=20, metadata=valid(ge=1))
    #: ``auto`` (melt-only in 3D, two phases on a section), ``melt`` (the melt and a one-element
    #: band, the open nodes at p = 0 Pa) or ``cavity`` (melt and air).
    domain: str = field(default="auto", metadata=valid(choices=("auto", "melt", "cavity")))


@dataclass(frozen=True, kw_only=True)
class OrientationConfig:
    """``[orientation]``: orientation transport (leave the table out to skip it)."""

    #: Orientation model of the registry.
    model: str = "flow_dependent"
    #: Closure approximation of the registry.
    closure: str = "ibof"
    #: Orientation at the gate: ``isotropic``, ``planar_isotropic`` or ``[a11, a22, a33, a12, a13, a23]`` (-).
    #: With a ``[feed]`` it enters the feed at its free end.
    inlet: str | list = "isotropic"
    #: With a ``[feed]``: ``computed``, the melt reaches the cavity with the orientation of its fully
    #: developed flow through the feed's elements; ``inlet``, it reaches the cavity at ``inlet``.
    feed: str = field(default="computed", metadata=valid(choices=("computed", "inlet")))
    #: Model parameters (dimensionless); ``flow_dependent`` takes the material preset's sets unless given.
    params: dict = field(default_factory=dict)
    #: ``implicit`` or ``split`` coupling of advection and kinetics.
    coupling: str = field(default="implicit", metadata=valid(choices=COUPLINGS))
    #: Largest change of A (-) per Gauss-Seidel update at convergence.
    tol: float = field(default=1e-4, metadata=valid(gt=0, lt=1))
    #: Relative change of L (-) below which a rate is reused.
    l_tol: float = field(default=1e-2, metadata=valid(ge=0, lt=1))
    #: Mirror the lower layers when the kinematics are gap-wise symmetric.
    symmetry: bool = True
    #: Fountain flow at the front: a newly filled node's outer layers take the orientation of the core
    #: material the front lays down there (otherwise every layer takes its upstream neighbours').
    fountain: bool = False


@dataclass(frozen=True, kw_only=True)
class OutputConfig:
    """``[output]``: what is written besides ``summary.json``."""

    #: VTK frames (-) over the fill (0: none).
    frames: int = field(default=10, metadata=valid(ge=0))
    #: Probe name -> ``[x, y, z]`` (m; ``[x, y]`` on a planar part), added to the mesh's named points
    #: (the nearest node; a warning when it is farther than the local element size).
    probes: dict = field(default_factory=dict)
    #: Write per-layer velocity and Mz arrays into the VTK frames.
    vtk_layers: bool = True
    #: Layered orientation frames (-) over the fill (the final state is always written).
    orientation_frames: int = field(default=2, metadata=valid(ge=0))
    #: Thickness exaggeration (-) of the layered orientation mesh.
    z_scale: float = field(default=1.0, metadata=valid(gt=0, finite=True))


@dataclass(frozen=True, kw_only=True)
class ThermalConfig:
    """``[thermal]``: non-isothermal fill (without it the fill is isothermal at the melt temperature)."""

    #: Mold temperature (K), required.
    mold_temperature: float | None = field(default=None, metadata=valid(gt=0, finite=True,
                                                                      what="a positive temperature (K)"))
    #: Melt-mold heat-transfer coefficient (W/(m^2 K)); inf: the melt touches the mold at its temperature.
    htc: float = field(default=float("inf"), metadata=valid(gt=0))
    #: Include viscous heating.
    viscous_heating: bool = True
    #: Inline melt data (``density`` kg/m^3, ``heat_capacity`` J/(kg K), ``conductivity`` W/(m K),
    #: ``no_flow_temperature`` K) instead of the preset's ``[thermal]`` table.
    material: dict | None = None


@dataclass(frozen=True, kw_only=True)
class PackingConfig:
    """``[packing]``: packing and holding after the fill (needs ``[thermal]``)."""

    #: Gate pressure ``[[t_s, p_Pa], ...]`` (s, Pa), piecewise linear in the time since the end of
    #: fill, starting at 0 s; packing ends at its last time or when the gate freezes.
    pressure_profile: list | None = None
    #: Number of packing steps (-) over the profile.
    steps: int = field(default=50, metadata=valid(ge=1))
    #: Frozen share (-) of the gate's gap that ends packing.
    gate_freeze_fraction: float = field(default=0.95, metadata=valid(gt=0, le=1))
    #: Geometric sub-steps (-) of the first packing step.
    start_substeps: int = field(default=5, metadata=valid(ge=0))
    #: Inline two-domain Tait pvT data (SI units) instead of the preset's ``[pvt]`` table.
    pvt: dict | None = None


@dataclass(frozen=True, kw_only=True)
class Case:
    """A whole case file; ``path`` is the TOML file it came from."""

    #: The case file (set by the loader, not a key of the file).
    path: Path = field(default=None, metadata={"toml": False})
    #: ``[mesh]`` table.
    mesh: MeshConfig
    #: ``[material]`` table.
    material: MaterialConfig
    #: ``[process]`` table.
    process: ProcessConfig
    #: ``[numerics]`` table.
    numerics: NumericsConfig = NumericsConfig()
    #: ``[output]`` table.
    output: OutputConfig = OutputConfig()
    #: ``[orientation]`` table; without it no orientation is computed.
    orientation: OrientationConfig | None = None
    #: ``[thermal]`` table; without it the fill is isothermal at the melt temperature.
    thermal: ThermalConfig | None = None
    #: ``[packing]`` table; needs ``[thermal]``.
    packing: PackingConfig | None = None
    #: ``[stokes]`` table.
    stokes: StokesConfig = StokesConfig()
    #: ``[feed]`` table: the feed system (sprue, runners, gates) as 1D line elements of the
    #: Hele-Shaw fill, one sub-table per named part: ``section = "circular"`` with ``diameter``,
    #: ``"rectangular"`` with ``width``, ``height`` or ``"trapezoidal"`` with ``top``, ``bottom``,
    #: ``height`` (m), on the mesh's physical curve of that name, or on a polyline ``points =
    #: [[x, y, z], ...]`` (m) meshed with element ``size`` (m) that ends at the cavity node nearest
    #: its last point. The melt enters at the feed's free end (the polyline's first point, else the
    #: ``gate`` group). The feed's fibre orientation is not computed (held at the inlet's).
    feed: dict = field(default_factory=dict)
    #: Dotted names of the keys the case file set (``"orientation.tol"``; set by the loader).
    given: frozenset = field(default=frozenset(), metadata={"toml": False})
