"""Case files: load one (:func:`load_case`) and run it with its solver (:func:`run_case`).

A case (see ``cases/plate.toml``) has the tables ``[mesh]``, ``[material]``,
``[process]``, ``[numerics]``, ``[output]`` and, optionally,
``[orientation]`` (without it no orientation is computed), ``[thermal]``
(without it the fill is isothermal at the melt temperature) and ``[packing]``
(packing and holding after the fill; needs ``[thermal]``), and for the Stokes
solvers ``[stokes]``; their keys are the fields of the dataclasses of
:mod:`moldfiber.pipeline.case_config`. Paths are relative to the case file.
Any key not listed there is an error that names the key and the file, and so
is a key the case's solver (``[numerics] solver``, :mod:`moldfiber.pipeline.registry`)
does not use.

``run_case(case_path, out_dir)`` runs the case into ``out_dir`` and writes
``summary.json`` (the keys of :mod:`moldfiber.pipeline.summary`), the VTK
series of the fill and the solver's other outputs, and a ``run.json`` marker
(:mod:`moldfiber.pipeline.run_folder`): a folder that another run is writing
is refused, and so is one that holds the files of another run unless
``overwrite`` is given; ``status`` in ``run.json`` and ``summary.json`` says
``running`` until the run ends ``complete`` or ``failed``.
"""

import dataclasses
import logging
import math
import numbers
from pathlib import Path

import numpy as np

from moldfiber.pipeline import run_folder
from moldfiber.pipeline.case_config import (
    Case,
    MaterialConfig,
    MeshConfig,
    NumericsConfig,
    OrientationConfig,
    OutputConfig,
    PackingConfig,
    ProcessConfig,
    StokesConfig,
    ThermalConfig,
)
from moldfiber.pipeline.config import from_dict, load_config
from moldfiber.pipeline.registry import get_solver

logger = logging.getLogger(__name__)

__all__ = ["Case", "MeshConfig", "MaterialConfig", "ProcessConfig", "NumericsConfig", "StokesConfig",
           "OrientationConfig", "OutputConfig", "ThermalConfig", "PackingConfig", "load_case", "case_from_mapping",
           "run_case"]


def _is_number(v):
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _check_mesh(case):
    """The free tables of ``[mesh]``: element sizes numbers > 0 (m), other numbers finite and >= 0,
    thicknesses numbers > 0 (m), not both a thickness and a thickness field; a string is never read
    as a number."""
    where = f"case file {case.path}: [mesh]"
    for k, v in case.mesh.params.items():
        if k == "size" or k.startswith("size_"):
            if not (_is_number(v) and math.isfinite(v) and v > 0):
                raise ValueError(f"{where} params {k} must be a number > 0 (element size, m), got {v!r}")
        elif _is_number(v) and not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{where} params {k} must be finite and >= 0 (a length, m), got {v!r}")
    if isinstance(case.mesh.thickness, dict):
        for k, v in case.mesh.thickness.items():
            if not (_is_number(v) and math.isfinite(v) and v > 0):
                raise ValueError(f"{where} thickness {k} must be a number > 0 (full gap, m), got {v!r}")
    if case.mesh.thickness_field is not None and "mesh.thickness" in case.given:
        raise ValueError(f"{where} thickness_field and thickness are both given; give one")


def _check(case):
    """The checks across tables that the schema cannot express, then the solver's own."""
    path, pr = case.path, case.process
    if sum(x is not None for x in (pr.flow_rate, pr.gate_pressure, pr.flow_rate_profile)) != 1:
        raise ValueError(f"case file {path}: [process] needs exactly one of flow_rate, gate_pressure, "
                         "flow_rate_profile")
    _check_profile(path, pr)
    if case.thermal is not None:
        if case.thermal.mold_temperature is None:
            raise ValueError(f"case file {path}: [thermal] needs mold_temperature (K)")
        if pr.melt_temperature is None:
            raise ValueError(f"case file {path}: [thermal] needs [process] melt_temperature (K)")
    if case.packing is not None:
        if case.thermal is None:
            raise ValueError(f"case file {path}: [packing] needs a [thermal] table (cooling and pvT of the melt)")
        if case.packing.pressure_profile is None:
            raise ValueError(f"case file {path}: [packing] needs pressure_profile = [[t_s, p_Pa], ...]")
    _check_mesh(case)
    solver = get_solver(case.numerics.solver, f"case file {path}: ")
    if case.feed and "feed" not in solver.honours:   # a free table: its keys are not in case.given
        raise ValueError(f"case file {path}: [feed] is not used by solver {solver.name} (the feed system's "
                         "line elements are part of the Hele-Shaw fill)")
    solver.check(case)
    _check_temperatures(case)
    return solver


def _check_profile(path, pr):
    """``[process] flow_rate_profile``: pairs ``[t_s, Q_m3s]`` of finite numbers >= 0 (the loader checks
    the scalar injection settings' ranges)."""
    prof = pr.flow_rate_profile
    if prof is None:
        return
    try:
        arr = np.asarray(prof, dtype=float)
    except (TypeError, ValueError):
        arr = np.zeros((0, 0))
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] != 2 or not np.all(np.isfinite(arr)) or \
            np.any(arr < 0) or any(isinstance(x, bool) for r in prof for x in np.ravel(r)):
        raise ValueError(f"case file {path}: [process] flow_rate_profile = {prof!r} must be "
                         "[[t_s, Q_m3s], ...]: pairs of finite numbers >= 0 (s, m^3/s)")


def _check_temperatures(case):
    """The melt temperature against the material's limits (Cross-WLF T*, no-flow and mold temperature),
    before any mesh is built."""
    from moldfiber.pipeline import inputs
    from moldfiber.pipeline.thermal import check_thermal_temperatures

    spec, src = inputs.viscosity_spec(case)
    inputs.check_melt_temperature(case, spec, src)
    if case.thermal is not None:
        check_thermal_temperatures(case)


def _finish(loaded, path) -> Case:
    case = loaded.value
    case = dataclasses.replace(case, path=path, given=loaded.given,
                               mesh=dataclasses.replace(case.mesh, file=(path.parent / case.mesh.file).resolve()))
    _check(case)
    return case


def load_case(path) -> Case:
    """Read and check a case TOML file (unknown keys or tables, keys its solver does not use: errors
    naming the key and the file)."""
    path = Path(path)
    return _finish(load_config(path, Case, kind="case file"), path)


def case_from_mapping(data, path) -> Case:
    """Build and check a case from a parsed case-file mapping (``data``, as :func:`load_case` reads
    it) that stands for the file ``path``: its relative paths are relative to that file and its
    errors name it."""
    path = Path(path)
    return _finish(from_dict(data, Case, path=path, kind="case file"), path)


def run_case(case_path, out_dir, *, progress=True, on_step=(), overwrite=False) -> dict:
    """Run a case (file or :class:`Case`) into ``out_dir``; return the ``summary.json`` mapping.

    ``on_step``: extra callables, each called with every fill step after the solver's own
    callbacks (frame writer, recorders, orientation transport). ``overwrite``: replace the results
    of an earlier run in ``out_dir`` (without it such a folder is an error naming it).
    """
    from moldfiber.version import __version__

    case = case_path if isinstance(case_path, Case) else load_case(case_path)
    solver = _check(case)
    out = Path(out_dir)
    run = run_folder.prepare(out, case.path, version=__version__, overwrite=overwrite, summary=True)
    with run.guard():
        result = solver.run(case, out, progress=progress, on_step=on_step)
        result.status = "complete"
        summary = result.write(out)   # the last result file; then the marker says complete
    return summary
