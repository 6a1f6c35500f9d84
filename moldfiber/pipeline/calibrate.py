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

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from moldfiber.io.materials import read_toml
from moldfiber.solvers.calibrate.curves import load_meyer2020, read_curve_csv
from moldfiber.solvers.calibrate.fit import FitSettings, fit_model
from moldfiber.post.calibration_plots import write_flow_dependent_outputs, write_outputs
from moldfiber.solvers.calibrate.flow_dependent import fit_flow_dependent

__all__ = ["DataConfig", "FitConfig", "load_curves", "run_config", "DFS_ENV"]

#: Environment variable naming the DFS data folder when a calibration file gives no ``dfs_dir``.
DFS_ENV = "MOLDFIBER_DFS_DATA"


@dataclass(frozen=True, kw_only=True)
class DataConfig:
    """Curves: ``dfs_meyer2020`` (1, 10 or 30: the public DFS shear data, all seeds, from the folder
    ``dfs_dir``, relative to the calibration file; default ``$MOLDFIBER_DFS_DATA``) or ``files``
    (CSV, relative to the calibration file) run at the velocity gradient ``L`` (3x3, 1/s) from
    ``A0`` (3x3; default each file's first row, at t = 0)."""

    dfs_meyer2020: int | None = None
    dfs_dir: str | None = None
    files: list = field(default_factory=list)
    L: list | None = None
    A0: list | None = None


@dataclass(frozen=True, kw_only=True)
class FitConfig:
    """``model`` of the registry, ``bounds`` (name -> [low, high]), ``fixed`` parameters, ``closure``,
    ``components``/``weights`` of the misfit, ``scale`` (name -> log/linear), and the optimizer:
    ``seed``, ``popsize``, ``maxiter``, ``tol``, ``uncertainty`` (profile or none), ``per_curve``."""

    model: str
    bounds: dict
    fixed: dict = field(default_factory=dict)
    closure: str = "ibof"
    components: list | None = None
    weights: list | dict | None = None
    scale: dict = field(default_factory=dict)
    seed: int = 0
    popsize: int = 15
    maxiter: int = 300
    tol: float = 1e-3
    uncertainty: str = "profile"
    per_curve: bool = False

    def kwargs(self):
        return dict(closure=self.closure, components=self.components, weights=self.weights,
                    scale=self.scale or None, seed=self.seed, popsize=self.popsize, maxiter=self.maxiter,
                    tol=self.tol, uncertainty=None if self.uncertainty == "none" else self.uncertainty,
                    per_curve=self.per_curve)


_OPTIONS = ("closure", "seed", "popsize", "maxiter", "tol", "uncertainty", "per_curve")


def _make(cls, table, where, path, allowed=None):
    if not isinstance(table, dict):
        raise ValueError(f"calibration file {path}: [{where}] must be a table")
    names = allowed or [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ValueError(f"calibration file {path}: [{where}] unknown key(s) {', '.join(unknown)}; "
                         f"valid keys: {', '.join(names)}")
    try:
        return cls(**table)
    except TypeError as exc:
        raise ValueError(f"calibration file {path}: [{where}]: {exc}") from None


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


def run_config(path, out_dir, runner=None) -> dict:
    """Run a calibration file, write its outputs into ``out_dir``; returns the file paths and parameters."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"calibration file {path} does not exist")
    cfg = read_toml(path, "calibration file")
    base = path.parent
    if Path(out_dir).resolve() == base.resolve():
        raise ValueError(f"calibration file {path}: out_dir {out_dir} is the folder of the calibration file; "
                         "outputs go to a separate folder, never into the inputs")
    if "flow_dependent" in cfg:
        unknown = sorted(set(cfg) - {"flow_dependent", "shear", "elongation"})
        if unknown:
            raise ValueError(f"calibration file {path}: unknown table(s) {', '.join(unknown)}; a flow-dependent "
                             "calibration has [flow_dependent], [shear.data/fit], [elongation.data/fit]")
        fd = dict(cfg["flow_dependent"])
        bad = sorted(set(fd) - {"xi", *_OPTIONS})
        if bad:
            raise ValueError(f"calibration file {path}: [flow_dependent] unknown key(s) {', '.join(bad)}; "
                             f"valid keys: xi, {', '.join(_OPTIONS)}")
        opts = FitConfig(model="rsc", bounds={}, **{k: v for k, v in fd.items() if k != "xi"}).kwargs()
        branches, curves = {}, {}
        for b in ("shear", "elongation"):
            t = cfg.get(b)
            if not isinstance(t, dict) or set(t) != {"data", "fit"}:
                raise ValueError(f"calibration file {path}: needs [{b}.data] and [{b}.fit] tables (only those)")
            curves[b] = load_curves(_make(DataConfig, t["data"], f"{b}.data", path), base, f"{b}.data")
            f = _make(FitConfig, t["fit"], f"{b}.fit", path,
                      allowed=("model", "bounds", "fixed", "components", "weights"))
            branches[b] = {"model": f.model, "fit": f.bounds, "fixed": f.fixed, "components": f.components,
                           "weights": f.weights}
        out = fit_flow_dependent(curves["shear"], curves["elongation"], shear=branches["shear"],
                                 elongation=branches["elongation"], xi=float(fd.get("xi", 1.0)),
                                 runner=runner, settings=FitSettings(**{k: opts[k] for k in _OPTIONS[1:]}),
                                 closure=opts["closure"])
        files = write_flow_dependent_outputs(out_dir, out, curves["shear"], curves["elongation"], stem=path.stem)
        return {"files": files, "params": out["params"], "wall_time_s": out["wall_time_s"]}
    unknown = sorted(set(cfg) - {"data", "fit"})
    if unknown or "fit" not in cfg or "data" not in cfg:
        raise ValueError(f"calibration file {path}: needs exactly the tables [data] and [fit] "
                         "(or [flow_dependent], [shear.*], [elongation.*])"
                         + (f"; unknown: {', '.join(unknown)}" if unknown else ""))
    data = _make(DataConfig, cfg["data"], "data", path)
    fit = _make(FitConfig, cfg["fit"], "fit", path)
    curves = load_curves(data, base)
    try:
        kw = fit.kwargs()
        settings = FitSettings(**{k: kw.pop(k) for k in _OPTIONS[1:]})
        res = fit_model(curves, fit.model, fit.bounds, fixed=fit.fixed, runner=runner, settings=settings, **kw)
    except ValueError as exc:
        raise ValueError(f"calibration file {path}: {exc}") from None
    files = write_outputs(out_dir, res, curves, stem=path.stem, source=str(path))
    return {"files": files, "params": res.params, "uncertainty": res.uncertainty, "wall_time_s": res.wall_time_s}
