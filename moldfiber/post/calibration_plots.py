"""Fit outputs: a TOML parameter file that cases read, a JSON report, a PNG of data against fit.

* One registry model: the file holds an ``[orientation]`` table in the layout
  of a case file's (``model``, ``closure``, ``[orientation.params]``).
* The flow-dependent model: the layout of a material file
  (``[orientation]`` with ``xi``, ``[orientation.shear]``,
  ``[orientation.elongation]``), read by ``model = "flow_dependent"`` with
  ``params = {material = "<file>.toml"}`` or by ``load_material``.
"""

import json
import logging
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from moldfiber.io.jsonable import to_jsonable
from moldfiber.solvers.calibrate.objective import Objective

__all__ = ["write_model_toml", "write_flow_dependent_toml", "write_report", "plot_fit", "write_outputs",
           "write_flow_dependent_outputs", "plot_profile_fit"]

logger = logging.getLogger(__name__)


def _value(v):
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(float(v))


def _table(name, values):
    return [f"[{name}]", *(f"{k} = {_value(v)}" for k, v in values.items()), ""]


def _header(lines):
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return [f"# Written by moldfiber.solvers.calibrate, {stamp}.", *(f"# {ln}" for ln in lines), ""]


def write_model_toml(path, result) -> Path:
    """Write a fitted registry model as a case ``[orientation]`` table; returns the path."""
    path = Path(path)
    unc = result.uncertainty
    notes = [f"Fit of {result.model} ({result.closure}) to {', '.join(result.curves)}; rms misfit {result.rms:.4g}."]
    for p, v in result.params.items():
        u = unc.get(p, {})
        if "lower" in u:
            notes.append(f"{p} = {v:.6g}, profile interval [{u['lower']:.4g}, {u['upper']:.4g}]"
                         + (f", spread over curves {u['curve_std']:.3g}" if "curve_std" in u else ""))
    lines = _header(notes) + ["[orientation]", f"model = {_value(result.model)}",
                              f"closure = {_value(result.closure)}", ""]
    lines += _table("orientation.params", {**result.fixed, **result.params})
    path.write_text("\n".join(lines))
    return path


def _branch(params):
    """Branch table in the preset's layout: CI, kappa, D1, D2, D3 (omega -> D = (1, omega, 1 - omega))."""
    out = {"CI": params["CI"], "kappa": params.get("kappa", 1.0)}
    if "omega" in params:
        out.update(D1=1.0, D2=params["omega"], D3=1.0 - params["omega"])
    else:
        out.update({k: params.get(k, 1.0) for k in ("D1", "D2", "D3")})
    return out


def write_flow_dependent_toml(path, shear, elongation, *, xi, closure="ibof", source="") -> Path:
    """Write the flow-dependent parameter file (material layout) from the two branch parameter dicts."""
    path = Path(path)
    lines = _header([f"Flow-dependent pARD-RSC sets (closure {closure}). Use in a case:",
                     f'[orientation] model = "flow_dependent", params = {{material = "{path.name}"}}.'])
    lines += [f"name = {_value(path.stem)}", "", "[orientation]",
              f"source = {_value(source or 'moldfiber.solvers.calibrate.fit_flow_dependent')}", f"xi = {_value(xi)}", ""]
    lines += _table("orientation.shear", _branch(shear))
    lines += _table("orientation.elongation", _branch(elongation))
    path.write_text("\n".join(lines))
    return path


def write_report(path, result, **extra) -> Path:
    """The JSON report: parameters, uncertainty, objective, evaluations, wall time (and ``extra``)."""
    path = Path(path)
    path.write_text(json.dumps(to_jsonable({**result.to_dict(), **extra}), indent=1))
    return path


def plot_fit(path, result, curves, components=("A11", "A22", "A33", "A12")) -> Path:
    """PNG of the data (thin lines) against the fitted model (thick) for each component."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    obj = Objective(curves, result.model, tuple(result.params), result.fixed, result.closure)
    pred = obj.predict(np.array(list(result.params.values())))
    fig = Figure(figsize=(3.2 * len(components), 3.0))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(components), squeeze=False)
    for ax, c in zip(axes[0], components):
        i, j = int(c[-2]) - 1, int(c[-1]) - 1
        for k, (cv, A) in enumerate(zip(curves, pred)):
            ax.plot(cv.times, cv.A[:, i, j], lw=0.8, color="0.55", label="data" if k == 0 else None)
            ax.plot(cv.times, A[:, i, j], lw=2.0, color="C1", label="fit" if k == 0 else None)
        ax.set_title(c)
        ax.set_xlabel("t (s)")
    axes[0, 0].legend()
    txt = ", ".join(f"{p} = {v:.4g}" for p, v in result.params.items())
    fig.suptitle(f"{result.model} ({result.closure}): {txt}; rms {result.rms:.3g}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)


def write_outputs(out_dir, result, curves, stem="fit", **extra) -> dict:
    """TOML, JSON and PNG of one fit into ``out_dir`` (created); returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"toml": write_model_toml(out / f"{stem}.toml", result),
             "json": write_report(out / f"{stem}.json", result, **extra),
             "png": plot_fit(out / f"{stem}.png", result, curves)}
    logger.info("fit outputs in %s", out)
    return {k: str(v) for k, v in paths.items()}


def write_flow_dependent_outputs(out_dir, fit, shear_curves, elongation_curves, *, stem="flow_dependent") -> dict:
    """The files of a flow-dependent fit into ``out_dir`` (created); returns their paths (str).

    Parameters
    ----------
    out_dir : path
    fit : dict
        The result of :func:`~moldfiber.solvers.calibrate.flow_dependent.fit_flow_dependent`.
    shear_curves, elongation_curves : lists of Curve
        The curves of the two fits, plotted against the fitted model.
    stem : str
        Writes ``<stem>.toml`` (material layout: ``params = {material = ...}`` in
        a case), ``<stem>.json`` and per branch ``<stem>_shear.png/json``,
        ``<stem>_elongation.png/json``.
    """
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    rs, re, params = fit["shear"], fit["elongation"], fit["params"]
    closure = rs.closure
    files = {"toml": write_flow_dependent_toml(
        d / f"{stem}.toml", params["shear"], params["elongation"], xi=params["xi"], closure=closure,
        source="moldfiber.solvers.calibrate.fit_flow_dependent: shear fit to "
        f"{', '.join(rs.curves)}; elongation fit to {', '.join(re.curves)}")}
    for name, res, curves in (("shear", rs, shear_curves), ("elongation", re, elongation_curves)):
        files[f"{name}_json"] = write_report(d / f"{stem}_{name}.json", res)
        files[f"{name}_png"] = plot_fit(d / f"{stem}_{name}.png", res, curves)
    summary = {"params": params, "closure": closure, "wall_time_s": fit["wall_time_s"],
               "shear": {"model": rs.model, "params": rs.params, "rms": rs.rms, "n_evals": rs.n_evals,
                         "wall_time_s": rs.wall_time_s},
               "elongation": {"model": re.model, "params": re.params, "rms": re.rms, "n_evals": re.n_evals,
                              "wall_time_s": re.wall_time_s}}
    files["json"] = d / f"{stem}.json"
    files["json"].write_text(json.dumps(to_jsonable(summary), indent=1))
    logger.info("flow-dependent fit outputs in %s", d)
    return {k: str(v) for k, v in files.items()}


def plot_profile_fit(path, report):
    """PNG of measured against fitted through-thickness profiles (``a11, a22, a33`` per probe) of a
    :func:`moldfiber.pipeline.calibrate_profile.fit_profiles` report."""
    import warnings

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from moldfiber.io.reference import read_orientation_profile

    probes = report.get("best_profiles") or {}
    rows = max(len(probes), 1)
    fig = Figure(figsize=(12, 4.2 * rows))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 3, squeeze=False)
    for row, (probe, prof) in enumerate(probes.items()):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)   # a diagonal-only measurement
            ref = read_orientation_profile(report["references"][probe])
        z, c = np.array(prof["z_over_h"]), np.array(prof["components"])
        for k, name in enumerate(("a11", "a22", "a33")):
            ax = axes[row, k]
            ax.plot(ref.components[:, k], ref.z_over_h, "ko", label="measured")
            ax.plot(c[:, k], z, "-", label="fitted")
            ax.set_xlim(0, 1)
            ax.set_xlabel(f"{name} at {probe}")
            ax.grid(alpha=0.3)
        axes[row, 0].set_ylabel("z / h")
    axes[0, 0].legend()
    fig.suptitle(f"calibrate --profile: eigenvalue RMSD {report['rmsd']:.3f}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
