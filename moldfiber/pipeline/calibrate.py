"""Calibration files: TOML -> frozen dataclasses -> fits and their outputs.

One registry model (``cases/calibration/dfs_rsc_10.toml``)::

    [data]                       # dfs_meyer2020 = 1 | 10 | 30 (+ dfs_dir), or files + L (+ A0)
    dfs_meyer2020 = 10
    dfs_dir = "../../../shared/reference/dfs_shear_meyer2020"
    [fit]
    model = "rsc"
    closure = "ibof"
    bounds = { CI = [1e-5, 0.1], kappa = [0.05, 1.0] }
    fixed = { xi = 0.8639 }

The flow-dependent model (shear set and elongation set): a ``[flow_dependent]``
table (``xi``, ``closure`` and the optimizer options) and ``[shear.data]``,
``[shear.fit]``, ``[elongation.data]``, ``[elongation.fit]`` (``fit`` without
``closure`` and the optimizer options). Paths are relative to the file; an
unknown key is an error naming the key and the file.
"""

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from moldfiber.pipeline.config import load_config, valid
from moldfiber.solvers.calibrate.curves import load_meyer2020, read_curve_csv
from moldfiber.solvers.calibrate.fit import FitSettings, fit_model
from moldfiber.post.calibration_plots import write_flow_dependent_outputs, write_outputs
from moldfiber.solvers.calibrate.flow_dependent import fit_flow_dependent

__all__ = ["DataConfig", "OptimizerOptions", "FitConfig", "load_curves", "run_config", "DFS_ENV"]

#: Environment variable naming the DFS data folder when a calibration file gives no ``dfs_dir``.
DFS_ENV = "MOLDFIBER_DFS_DATA"


@dataclass(frozen=True, kw_only=True)
class DataConfig:
    """Curves: ``dfs_meyer2020`` (1, 10 or 30: the public DFS shear data, all seeds, from the folder
    ``dfs_dir``, relative to the calibration file; default ``$MOLDFIBER_DFS_DATA``) or ``files``
    (CSV, relative to the calibration file) run at the velocity gradient ``L`` (3x3, 1/s) from
    ``A0`` (3x3; default each file's first row, at t = 0)."""

    #: Public DFS shear data set by fiber volume fraction in percent: 1, 10 or 30 (all seeds).
    dfs_meyer2020: int | None = field(default=None, metadata=valid(choices=(1, 10, 30)))
    #: Folder of the DFS data (``dfs_shear_meyer2020``), relative to the calibration file; default
    #: ``$MOLDFIBER_DFS_DATA``.
    dfs_dir: str | None = None
    #: Curve CSV files, relative to the calibration file.
    files: list = field(default_factory=list)
    #: Velocity gradient (3x3, 1/s) the files were run at.
    L: list | None = None
    #: Initial orientation (3x3, -); default each file's first row, at t = 0 s.
    A0: list | None = None


_FS = FitSettings()   # the one source of the optimizer defaults


@dataclass(frozen=True, kw_only=True)
class OptimizerOptions:
    """The closure and optimizer options a fit takes (``[fit]`` and ``[flow_dependent]``)."""

    #: Closure approximation.
    closure: str = "ibof"
    #: Random seed of the optimizer.
    seed: int = field(default=_FS.seed, metadata=valid(ge=0))
    #: Population size (-) of the optimizer.
    popsize: int = field(default=_FS.popsize, metadata=valid(ge=1))
    #: Largest number (-) of optimizer generations.
    maxiter: int = field(default=_FS.maxiter, metadata=valid(ge=1))
    #: Relative convergence tolerance (-) of the optimizer.
    tol: float = field(default=_FS.tol, metadata=valid(gt=0, lt=1))
    #: Parameter uncertainty: ``profile`` or ``none``.
    uncertainty: str = field(default=_FS.uncertainty, metadata=valid(choices=("profile", "none")))
    #: Fit every curve alone too.
    per_curve: bool = _FS.per_curve

    def settings(self) -> FitSettings:
        """The optimizer options as :class:`~moldfiber.solvers.calibrate.fit.FitSettings`."""
        return FitSettings(seed=self.seed, popsize=self.popsize, maxiter=self.maxiter, tol=self.tol,
                           uncertainty=None if self.uncertainty == "none" else self.uncertainty,
                           per_curve=self.per_curve)


@dataclass(frozen=True, kw_only=True)
class FitConfig(OptimizerOptions):
    """``model`` of the registry, ``bounds`` (name -> [low, high]), ``fixed`` parameters, ``closure``,
    ``components``/``weights`` of the misfit, ``scale`` (name -> log/linear), and the optimizer:
    ``seed``, ``popsize``, ``maxiter``, ``tol``, ``uncertainty`` (profile or none), ``per_curve``."""

    #: Orientation model of the registry.
    model: str
    #: Fitted parameters: name -> ``[low, high]`` (dimensionless).
    bounds: dict
    #: Parameters held fixed: name -> value (dimensionless).
    fixed: dict = field(default_factory=dict)
    #: Components of A in the misfit (e.g. ``["A11", "A22"]``); default all.
    components: list | None = None
    #: Weights (-) of the misfit per component (list) or per name (table).
    weights: list | dict | None = None
    #: Parameter name -> ``log`` or ``linear`` search scale.
    scale: dict = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class BranchFitConfig:
    """``[shear.fit]`` / ``[elongation.fit]``: one branch of the flow-dependent model."""

    #: Orientation model of the registry.
    model: str
    #: Fitted parameters: name -> ``[low, high]`` (dimensionless).
    bounds: dict
    #: Parameters held fixed: name -> value (dimensionless).
    fixed: dict = field(default_factory=dict)
    #: Components of A in the misfit; default all.
    components: list | None = None
    #: Weights (-) of the misfit per component (list) or per name (table).
    weights: list | dict | None = None


@dataclass(frozen=True, kw_only=True)
class BranchConfig:
    """``[shear]`` / ``[elongation]``: the curves and the fit of one branch."""

    #: The branch's curves.
    data: DataConfig
    #: The branch's fit.
    fit: BranchFitConfig


@dataclass(frozen=True, kw_only=True)
class FlowDependentConfig(OptimizerOptions):
    """``[flow_dependent]``: the shape factor and the optimizer options of both branches."""

    #: Fiber shape factor xi (-).
    xi: float = field(default=1.0, metadata=valid(gt=-1, le=1))


@dataclass(frozen=True, kw_only=True)
class CalibrationFile:
    """A calibration file: ``[data]`` + ``[fit]``, or ``[flow_dependent]`` + ``[shear.*]`` + ``[elongation.*]``."""

    #: ``[data]`` table (one registry model).
    data: DataConfig | None = None
    #: ``[fit]`` table (one registry model).
    fit: FitConfig | None = None
    #: ``[flow_dependent]`` table.
    flow_dependent: FlowDependentConfig | None = None
    #: ``[shear.data]`` and ``[shear.fit]`` (flow-dependent).
    shear: BranchConfig | None = None
    #: ``[elongation.data]`` and ``[elongation.fit]`` (flow-dependent).
    elongation: BranchConfig | None = None


def load_curves(data: DataConfig, base: Path, where="data"):
    """The curves a :class:`DataConfig` names; paths relative to ``base``."""
    if (data.dfs_meyer2020 is None) == (not data.files):
        raise ValueError(f"[{where}]: give either dfs_meyer2020 = 1 | 10 | 30 or files = [...] (with L)")
    if data.dfs_meyer2020 is not None:
        root = data.dfs_dir if data.dfs_dir is not None else os.environ.get(DFS_ENV)
        if root is None:
            raise ValueError(f"[{where}]: dfs_meyer2020 needs the data folder: dfs_dir = \"...\" "
                             f"(the dfs_shear_meyer2020 folder, relative to the file) or ${DFS_ENV}")
        return load_meyer2020(data.dfs_meyer2020, base / root)
    if data.L is None:
        raise ValueError(f"[{where}]: files need the velocity gradient L = [[...], [...], [...]] (1/s)")
    A0 = None if data.A0 is None else np.asarray(data.A0, dtype=float)
    return [read_curve_csv(base / f, np.asarray(data.L, dtype=float), A0=A0) for f in data.files]


def run_config(path, out_dir, runner=None, *, overwrite=False) -> dict:
    """Run a calibration file, write its outputs into ``out_dir``; returns the file paths and parameters.

    ``out_dir`` is taken as a run folder once the file is read (:mod:`moldfiber.pipeline.run_folder`:
    a lock, ``run.json`` with the status; a folder holding another run is refused unless ``overwrite``).
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"calibration file {path} does not exist")
    base = path.parent
    if Path(out_dir).resolve() == base.resolve():
        raise ValueError(f"calibration file {path}: out_dir {out_dir} is the folder of the calibration file; "
                         "outputs go to a separate folder, never into the inputs")
    cfg = load_config(path, CalibrationFile, kind="calibration file").value
    from moldfiber.pipeline import run_folder
    from moldfiber.version import __version__

    run = run_folder.prepare(out_dir, path, version=__version__, overwrite=overwrite, kind="calibration file")
    with run.guard():
        return _run(path, cfg, base, out_dir, runner)


def _run(path, cfg, base, out_dir, runner):
    if cfg.flow_dependent is not None:
        if cfg.data is not None or cfg.fit is not None:
            raise ValueError(f"calibration file {path}: a flow-dependent calibration has [flow_dependent], "
                             "[shear.data/fit], [elongation.data/fit]; [data] and [fit] are for one model")
        fd = cfg.flow_dependent
        branches, curves = {}, {}
        for b in ("shear", "elongation"):
            t = getattr(cfg, b)
            if t is None:
                raise ValueError(f"calibration file {path}: needs [{b}.data] and [{b}.fit] tables (only those)")
            curves[b] = load_curves(t.data, base, f"{b}.data")
            f = t.fit
            branches[b] = {"model": f.model, "fit": f.bounds, "fixed": f.fixed, "components": f.components,
                           "weights": f.weights}
        out = fit_flow_dependent(curves["shear"], curves["elongation"], shear=branches["shear"],
                                 elongation=branches["elongation"], xi=float(fd.xi), runner=runner,
                                 settings=fd.settings(), closure=fd.closure)
        files = write_flow_dependent_outputs(out_dir, out, curves["shear"], curves["elongation"], stem=path.stem)
        return {"files": files, "params": out["params"], "wall_time_s": out["wall_time_s"]}
    if cfg.fit is None or cfg.data is None or cfg.shear is not None or cfg.elongation is not None:
        raise ValueError(f"calibration file {path}: needs exactly the tables [data] and [fit] "
                         "(or [flow_dependent], [shear.*], [elongation.*])")
    data, fit = cfg.data, cfg.fit
    curves = load_curves(data, base)
    try:
        res = fit_model(curves, fit.model, fit.bounds, fixed=fit.fixed, runner=runner, settings=fit.settings(),
                        closure=fit.closure, components=fit.components, weights=fit.weights,
                        scale=fit.scale or None)
    except ValueError as exc:
        raise ValueError(f"calibration file {path}: {exc}") from None
    files = write_outputs(out_dir, res, curves, stem=path.stem, source=str(path))
    return {"files": files, "params": res.params, "uncertainty": res.uncertainty, "wall_time_s": res.wall_time_s}
