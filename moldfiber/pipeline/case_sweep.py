"""Process-window and design-of-experiments sweeps of a case: ``moldfiber sweep SWEEP.toml --out DIR``.

A sweep file names a base case and the keys to vary, by the case file's own
key paths (``process.flow_rate``, ``thermal.mold_temperature``,
``mesh.thickness.plate``, ``orientation.params.CI``, ``material.viscosity.mu``),
in exactly one of three designs::

    case = "strip.toml"                     # the base case, relative to the sweep file

    [grid]                                  # a full grid: every combination of the values
    "process.flow_rate" = [5.0e-7, 1.0e-6, 2.0e-6]
    "material.viscosity.mu" = [250.0, 500.0]

    # or explicit points, one table each
    [[points]]
    "process.flow_rate" = 1.0e-6

    # or a space-filling sample within bounds (scipy.stats.qmc), reproducible by its seed
    [sample]
    method = "lhs"                          # or "sobol"
    n = 8
    seed = 1
    bounds = { "process.flow_rate" = [5.0e-7, 2.0e-6] }

``[fixed]`` sets keys for every point (``"output.frames" = 0``), and
``reference`` names a reference profile file or folder
(:mod:`moldfiber.io.reference`) whose eigenvalue RMSD each point reports per
probe. A key path is quoted (``"process.flow_rate"``) or written as nested
tables; through a table of fixed keys it must name a key of the case schema,
through a free table (``mesh.params``, ``mesh.thickness``,
``material.viscosity``, ``orientation.params``) a key the base case sets there.

Every point is built and checked as a case before the first run starts: a bad
key or value is one line naming the sweep file, the point, the key, the value
and what is valid. Point ``p001``, ``p002``, ... runs as its own case into
``DIR/runs/<id>/`` (:func:`moldfiber.pipeline.case.run_case`) with
``point.json`` beside its results (the point's values, the base case and its
SHA-256 hash, the attempts). The table of all points is ``DIR/sweep.csv``
and ``DIR/sweep.json`` (:data:`OUTPUTS` per point, its status and error),
rewritten atomically after every point; ``DIR/plots/`` holds the PNG plots
(:mod:`moldfiber.post.sweep_plots`).

Resuming: a point whose folder holds a ``complete`` run of the same values and
the same base case is not run again, so a rerun of an interrupted sweep runs
only the points that are missing, failed or were cut off. A folder that holds
another point (the sweep file or the base case changed) is an error unless
``overwrite`` is given (then every point runs afresh). A point that fails
records its error and the sweep goes on. On Dask, a point whose worker dies is
run again on another worker, at most ``retries`` times (the local cluster's
``distributed.scheduler.allowed-failures``; a scheduler given by address uses
its own setting), and then recorded as failed. The output folder is locked
while the sweep runs (:func:`moldfiber.pipeline.run_folder.hold`).

On a Dask cluster the workers write into ``DIR`` and read the base case's mesh
and material files by the same absolute paths: both must be on a file system
the workers share.
"""

import copy
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import logging
import math
import numbers
import os
import socket
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from moldfiber.io.run_files import SUMMARY, atomic_write_text, read_status
from moldfiber.pipeline.config import ConfigError, load_config, table_fields, valid

__all__ = ["Sweep", "SampleConfig", "load_sweep", "run_sweep", "OUTPUTS", "METHODS", "POINT"]

logger = logging.getLogger(__name__)

#: The outputs of each point in the sweep table (from its ``summary.json``).
OUTPUTS = ("fill_time_s", "max_pressure_Pa", "short_shot", "max_mass_error", "wall_time_s")
#: Sampling methods of ``[sample]``.
METHODS = ("lhs", "sobol")
#: The record of a point in its run folder.
POINT = "point.json"
KIND = "sweep file"


@dataclass(frozen=True, kw_only=True)
class SampleConfig:
    """``[sample]``: a space-filling sample of ``n`` points within bounds (:mod:`scipy.stats.qmc`)."""

    #: ``lhs`` (Latin hypercube) or ``sobol`` (scrambled Sobol sequence; a power of two for ``n``
    #: keeps its balance).
    method: str = field(default="lhs", metadata=valid(choices=METHODS))
    #: Number of points (-).
    n: int = field(metadata=valid(ge=1))
    #: Seed (-) of the sample: the same seed gives the same points.
    seed: int = field(default=0, metadata=valid(ge=0))
    #: Key path -> ``[low, high]`` in the key's unit; integer bounds give integer values.
    bounds: dict = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Sweep:
    """A sweep file: a base case and the points to run it at (exactly one of ``grid``, ``points``,
    ``sample``)."""

    #: The sweep file (set by the loader, not a key of the file).
    path: Path = field(default=None, metadata={"toml": False})
    #: Base case file, relative to the sweep file.
    case: Path
    #: Full grid: key path -> list of values (in the key's unit); every combination is a point.
    grid: dict = field(default_factory=dict)
    #: Explicit points: ``[[points]]`` tables of key path -> value (in the key's unit), all with the
    #: same keys.
    points: list = field(default_factory=list)
    #: ``[sample]`` table: Latin hypercube or Sobol points within bounds.
    sample: SampleConfig | None = None
    #: Key path -> value set for every point (``"output.frames" = 0``, ``"mesh.params.size" = 3e-3``).
    fixed: dict = field(default_factory=dict)
    #: Reference profile file or folder of ``<probe>.csv`` files (relative to the sweep file): each
    #: point reports the eigenvalue RMSD (-) per probe and their mean.
    reference: Path | None = None
    #: Times (-) a point is run again on another Dask worker after its worker died (local cluster).
    retries: int = field(default=2, metadata=valid(ge=0))


@dataclass
class LoadedSweep:
    """A checked sweep (:func:`load_sweep`); nothing of it has run."""

    #: The sweep file's settings.
    sweep: Sweep
    #: The base case file (absolute).
    case_path: Path
    #: The base case file as parsed (the mapping each point's values are set into).
    base: dict
    #: The varied key paths, in the order of the table's columns.
    keys: list
    #: The points: ``{"id", "values", "case"}`` with the checked :class:`~moldfiber.pipeline.case.Case`.
    points: list
    #: The design: ``kind`` (grid, points, sample; for a sample its method, n, seed, bounds) and ``fixed``.
    design: dict
    #: The reference profiles (position -> profile), or None.
    reference: dict | None
    #: SHA-256 hash of the base case file.
    case_sha256: str


# ------------------------------------------------------------------ key paths


def _flatten(table, prefix=""):
    """Nested tables -> dotted key paths (a quoted ``"a.b"`` key and ``a.b`` tables are the same)."""
    out = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, f"{name}."))
        else:
            out[name] = v
    return out


def _free(tp):
    """Whether a schema field is a free table (``dict`` or a union with ``dict``)."""
    import types
    import typing

    opts = typing.get_args(tp) if typing.get_origin(tp) in (typing.Union, types.UnionType) else (tp,)
    return any((typing.get_origin(t) or t) is dict for t in opts)


def _resolve(base, key, where):
    """Check the key path ``key`` against the case schema and the base case mapping ``base``."""
    from moldfiber.pipeline.case_config import Case
    from moldfiber.pipeline.config import _table_class

    parts = key.split(".")
    cls, node, done = Case, base, []
    for k, part in enumerate(parts):
        last = k == len(parts) - 1
        here = ".".join(done) or "the case file's top level"
        if cls is not None:
            fields = table_fields(cls)
            if part not in fields:
                raise ConfigError(f"{where}: key {key!r}: {part!r} is no key of [{here}]; valid keys: "
                                  f"{', '.join(sorted(fields))}" if done else
                                  f"{where}: key {key!r}: {part!r} is no table of a case file; valid tables: "
                                  f"{', '.join(fields)}")
            tp = fields[part]
            sub = _table_class(tp)
            if last:
                if sub is not None:
                    raise ConfigError(f"{where}: key {key!r} is the table [{key}]; name one of its keys: "
                                      f"{', '.join(table_fields(sub))}")
                if not done:
                    raise ConfigError(f"{where}: key {key!r} is no key path of a case file (give "
                                      "table.key, e.g. process.flow_rate)")
                return
            if sub is not None:
                cls, node = sub, (node.get(part) if isinstance(node, dict) else None)
            elif _free(tp):
                cls, node = None, (node.get(part) if isinstance(node, dict) else None)
                if not isinstance(node, dict):
                    raise ConfigError(f"{where}: key {key!r}: the base case sets no table [{'.'.join(done + [part])}] "
                                      "to vary a key of")
            else:
                raise ConfigError(f"{where}: key {key!r}: [{here}] {part} is a value, not a table")
        else:
            if not isinstance(node, dict) or part not in node:
                have = ", ".join(node) if isinstance(node, dict) and node else "none"
                raise ConfigError(f"{where}: key {key!r}: the base case sets no {part!r} in "
                                  f"[{'.'.join(done)}] (it sets: {have}); a sweep varies keys the case sets there")
            if not last:
                node = node[part]
                if not isinstance(node, dict):
                    raise ConfigError(f"{where}: key {key!r}: {'.'.join(done + [part])} is a value, not a table")
        done.append(part)


def _apply(data, key, value):
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value


def _show(values):
    return ", ".join(f"{k} = {_literal(v)}" for k, v in values.items())


def _literal(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, str):
        return f'"{v}"'
    return repr(v)


def _is_number(v):
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


# ------------------------------------------------------------------ designs


def _grid(sw, where):
    keys, lists = [], []
    for key, vals in _flatten(sw.grid).items():
        if not isinstance(vals, list) or not vals:
            raise ConfigError(f"{where}: [grid] {key!r} must be a non-empty array of values, got {_literal(vals)}")
        keys.append(key)
        lists.append(vals)
    return keys, [dict(zip(keys, combo)) for combo in itertools.product(*lists)], {"kind": "grid"}


def _points(sw, where):
    pts = []
    for k, p in enumerate(sw.points, start=1):
        if not isinstance(p, dict) or not p:
            raise ConfigError(f"{where}: [[points]] entry {k} must be a table of key path = value, got {p!r}")
        pts.append(_flatten(p))
    keys = list(pts[0])
    for k, p in enumerate(pts, start=1):
        if set(p) != set(keys):
            raise ConfigError(f"{where}: [[points]] entry {k} sets {', '.join(p)}; every point must set the "
                              f"same keys as the first ({', '.join(keys)})")
    return keys, [{key: p[key] for key in keys} for p in pts], {"kind": "points"}


def _sample(sw, where):
    from scipy.stats import qmc

    s = sw.sample
    bounds = _flatten(s.bounds)
    if not bounds:
        raise ConfigError(f"{where}: [sample] needs bounds = {{ \"table.key\" = [low, high], ... }}")
    for key, b in bounds.items():
        if not (isinstance(b, list) and len(b) == 2 and all(_is_number(x) and math.isfinite(x) for x in b)
                and b[0] < b[1]):
            raise ConfigError(f"{where}: [sample] bounds {key!r} must be [low, high], finite numbers with "
                              f"low < high, got {_literal(b)}")
    keys = list(bounds)
    lo = np.array([bounds[k][0] for k in keys], dtype=float)
    hi = np.array([bounds[k][1] for k in keys], dtype=float)
    if s.method == "lhs":
        engine = qmc.LatinHypercube(d=len(keys), rng=np.random.default_rng(s.seed))
    else:
        engine = qmc.Sobol(d=len(keys), scramble=True, rng=np.random.default_rng(s.seed))
    with warnings.catch_warnings():   # Sobol's note that n is no power of two: documented
        warnings.simplefilter("ignore", UserWarning)
        unit = engine.random(s.n)
    x = qmc.scale(unit, lo, hi)
    integer = [all(isinstance(v, int) and not isinstance(v, bool) for v in bounds[k]) for k in keys]
    pts = [{k: (int(round(v)) if integer[j] else float(v)) for j, (k, v) in enumerate(zip(keys, row))} for row in x]
    return keys, pts, {"kind": "sample", "method": s.method, "n": s.n, "seed": s.seed,
                       "bounds": {k: bounds[k] for k in keys}}


def _sha256(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_sweep(path) -> LoadedSweep:
    """Read a sweep file and build and check every point's case (module notes); nothing is run.

    Raises ``ValueError`` (one line naming the sweep file, the point, the key, the value and what
    is valid) for a bad sweep file or a point whose case is not valid.
    """
    from moldfiber.io.materials import read_toml
    from moldfiber.pipeline.case import case_from_mapping, load_case

    path = Path(path)
    sw = load_config(path, Sweep, kind=KIND).value
    sw = dataclasses.replace(sw, path=path)
    where = f"{KIND} {path}"
    designs = [name for name, given in (("grid", bool(sw.grid)), ("points", bool(sw.points)),
                                         ("sample", sw.sample is not None)) if given]
    if len(designs) != 1:
        raise ConfigError(f"{where}: give exactly one design: [grid], [[points]] or [sample]"
                          + (f" (it gives {', '.join(designs)})" if designs else ""))
    case_path = (path.parent / sw.case).resolve()
    if not case_path.is_file():
        raise ConfigError(f"{where}: case = \"{sw.case}\": no case file {case_path}")
    base_case = load_case(case_path)   # the base case's own errors first, naming its file
    base = read_toml(case_path, "case file")
    keys, values, design = {"grid": _grid, "points": _points, "sample": _sample}[designs[0]](sw, where)
    table = {"grid": "[grid]", "points": "[[points]]", "sample": "[sample] bounds"}[designs[0]]
    fixed = _flatten(sw.fixed)
    for key in fixed:
        _resolve(base, key, f"{where}: [fixed]")
    for key in keys:
        _resolve(base, key, f"{where}: {table}")
        if key in fixed:
            raise ConfigError(f"{where}: key {key!r} is both varied ({table}) and in [fixed]; give it once")
    width = max(3, len(str(len(values))))
    points = []
    for k, vals in enumerate(values, start=1):
        pid = f"p{k:0{width}d}"
        data = copy.deepcopy(base)
        for key, v in {**fixed, **vals}.items():
            _apply(data, key, v)
        try:
            case = case_from_mapping(data, case_path)
        except (ValueError, FileNotFoundError) as exc:
            msg = " ".join(str(exc).split())
            raise ConfigError(f"{where}: point {pid} ({_show(vals)}): {msg}") from exc
        points.append({"id": pid, "values": vals, "case": case})
    refs = None
    if sw.reference is not None:
        from moldfiber.io.reference import read_reference
        from moldfiber.pipeline.compare import check_positions

        ref_path = (path.parent / sw.reference).resolve()
        if not ref_path.exists():
            raise ConfigError(f"{where}: reference = \"{sw.reference}\": no file or folder {ref_path}")
        refs = read_reference(ref_path)
        check_positions(base_case, refs, str(ref_path))
    design["fixed"] = fixed
    return LoadedSweep(sweep=sw, case_path=case_path, base=base, keys=keys, points=points, design=design,
                       reference=refs, case_sha256=_sha256(case_path))


# ------------------------------------------------------------------ one point (runs on a worker)


def _identity(meta):
    return json.dumps({k: meta.get(k) for k in ("values", "fixed", "case_sha256")}, sort_keys=True, default=str)


def _read_json(path):
    try:
        d = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) else None


def _one_line(exc):
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def _run_point(case, run_dir, meta):
    """Run one point's case into ``run_dir`` (a complete run of the same point is kept); return
    ``{"status", "error", "attempts"}``. A failing run is a record, not an exception."""
    from moldfiber.pipeline.case import run_case

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    prev = _read_json(run_dir / POINT)
    same = prev is not None and _identity(prev) == _identity(meta)
    if same and read_status(run_dir)[0] == "complete":   # run again after a worker died with the result
        return {"status": "complete", "error": None, "attempts": prev.get("attempts", 1)}
    attempts = (prev.get("attempts", 0) if same else 0) + 1
    atomic_write_text(run_dir / POINT, json.dumps({**meta, "attempts": attempts, "host": socket.gethostname(),
                                                    "pid": os.getpid()}, indent=1, default=str))
    try:
        run_case(case, run_dir, progress=False, overwrite=True)
    except Exception as exc:
        logger.warning("sweep point %s failed: %s", meta.get("id"), _one_line(exc))
        return {"status": "failed", "error": _one_line(exc), "attempts": attempts}
    return {"status": "complete", "error": None, "attempts": attempts}


# ------------------------------------------------------------------ the table


class _Table:
    """The sweep's state: one record per point, written as ``sweep.json`` and ``sweep.csv``."""

    def __init__(self, out, loaded):
        self.out, self.loaded = out, loaded
        self.refs = loaded.reference
        self.records = {p["id"]: {"id": p["id"], "dir": f"runs/{p['id']}", "values": p["values"],
                                  "status": "pending", "error": None, "attempts": 0} for p in loaded.points}

    def meta(self, p):
        return {"id": p["id"], "values": p["values"], "fixed": self.loaded.design["fixed"],
                "case": str(self.loaded.case_path), "case_sha256": self.loaded.case_sha256,
                "sweep": str(self.loaded.sweep.path)}

    def collect(self, pid, result=None):
        """Fill the record of ``pid`` from its run folder (and the worker's ``result``)."""
        rec = self.records[pid]
        run_dir = self.out / rec["dir"]
        rec.update({k: None for k in OUTPUTS})
        if self.refs is not None:
            rec["rmsd"] = None
        status, error = read_status(run_dir)
        point = _read_json(run_dir / POINT) or {}
        rec["attempts"] = point.get("attempts", rec.get("attempts", 0))
        if result is not None and result.get("status") == "failed":
            status, error = "failed", result.get("error") or error
        if status != "complete":
            rec["status"] = "failed" if result is not None or status == "failed" else "pending"
            rec["error"] = error if rec["status"] == "failed" else None
            return rec
        s = _read_json(run_dir / SUMMARY) or {}
        rec.update(status="complete", error=None, **{k: s.get(k) for k in OUTPUTS})
        if self.refs is not None:
            from moldfiber.post.rmsd import compare_results

            try:
                rec["rmsd"] = compare_results(run_dir, self.refs)
            except ValueError as exc:
                rec["rmsd"] = None
                rec["error"] = f"RMSD: {' '.join(str(exc).split())}"
        return rec

    def fail(self, pid, error):
        rec = self.records[pid]
        point = _read_json(self.out / rec["dir"] / POINT) or {}
        rec.update(status="failed", error=error, attempts=point.get("attempts", rec.get("attempts", 0)))

    def counts(self):
        c = {"complete": 0, "failed": 0, "pending": 0}
        for r in self.records.values():
            c[r["status"]] += 1
        return c

    def columns(self):
        cols = ["id", *self.loaded.keys, "status", *OUTPUTS]
        if self.refs is not None:
            cols += [f"rmsd_{p}" for p in self.refs] + ["rmsd_mean"]
        return cols + ["error"]

    def rows(self):
        out = []
        for r in self.records.values():
            row = {"id": r["id"], **r["values"], "status": r["status"], "error": r.get("error")}
            row.update({k: r.get(k) for k in OUTPUTS})
            if self.refs is not None:
                rm = r.get("rmsd") or {}
                row.update({f"rmsd_{p}": rm.get(p) for p in self.refs})
                row["rmsd_mean"] = rm.get("mean")
            out.append(row)
        return out

    def write(self, status):
        cols = self.columns()
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(cols)
        for row in self.rows():
            w.writerow([_cell(row.get(c)) for c in cols])
        atomic_write_text(self.out / "sweep.csv", buf.getvalue())
        doc = {"status": status, "sweep": str(self.loaded.sweep.path), "case": str(self.loaded.case_path),
               "case_sha256": self.loaded.case_sha256, "keys": self.loaded.keys, "outputs": list(OUTPUTS),
               "design": self.loaded.design, "counts": self.counts(),
               "reference_positions": list(self.refs) if self.refs is not None else None,
               "points": list(self.records.values())}
        atomic_write_text(self.out / "sweep.json", json.dumps(doc, indent=1, default=str))


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


# ------------------------------------------------------------------ the sweep


def _todo(out, table, loaded, overwrite):
    """The points to run: every point without a complete run of its own values (module notes)."""
    import shutil

    todo = []
    for p in loaded.points:
        run_dir = out / "runs" / p["id"]
        prev = _read_json(run_dir / POINT) if run_dir.is_dir() else None
        if run_dir.is_dir() and overwrite:
            shutil.rmtree(run_dir)
            todo.append(p)
            continue
        if prev is not None and _identity(prev) != _identity(table.meta(p)):
            was = _show(prev.get("values") or {})
            why = "the base case changed" if prev.get("values") == p["values"] else \
                f"it was {was or '?'}, now {_show(p['values'])}"
            raise ValueError(f"output folder {out}: {run_dir} holds another point of a sweep ({why}); choose "
                             "another output folder or pass --overwrite (overwrite=True) to run every point afresh")
        if prev is not None and read_status(run_dir)[0] == "complete":
            table.collect(p["id"])
        else:
            todo.append(p)
    return todo


def _bar(total, initial, progress):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, disable=not progress, unit="point", desc="sweep", dynamic_ncols=True)


def _postfix(bar, table, running):
    c = table.counts()
    bar.set_postfix_str(f"running {running}, done {c['complete']}, failed {c['failed']}")


def run_sweep(path, out_dir, *, workers=0, scheduler=None, runner=None, progress=True, overwrite=False,
              plots=True) -> dict:
    """Run a sweep file into ``out_dir``; return the ``sweep.json`` mapping.

    Parameters
    ----------
    path : str or Path
        The sweep file (module notes).
    out_dir : str or Path
        The output folder: ``runs/<id>/``, ``sweep.csv``, ``sweep.json``, ``plots/``.
    workers : int
        Local Dask worker processes (0: every point in this process, one after the other).
    scheduler : str or None
        Address of a Dask scheduler to run the points on instead.
    runner : moldfiber.pipeline.sweep.Runner or None
        An existing runner (its client is used, not closed).
    progress : bool
        A progress bar over the points.
    overwrite : bool
        Run every point afresh (replacing the run folders of an earlier sweep).
    plots : bool
        Write the PNG plots at the end.
    """
    loaded = load_sweep(path)   # every point is checked before anything runs
    if workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    out = Path(out_dir).absolute()
    from moldfiber.pipeline import run_folder

    with run_folder.hold(out):
        (out / "runs").mkdir(parents=True, exist_ok=True)
        table = _Table(out, loaded)
        todo = _todo(out, table, loaded, overwrite)
        table.write("running")
        skipped = len(loaded.points) - len(todo)
        if skipped:
            logger.info("sweep %s: %d of %d points complete already, %d to run", path, skipped, len(loaded.points),
                        len(todo))
        own = None
        try:
            if todo and runner is None and (workers or scheduler):
                own = _make_runner(workers, scheduler, loaded.sweep.retries)
            r = runner or own
            if r is None or r.client is None:
                _serial(out, table, todo, progress, skipped)
            else:
                _dask(out, table, todo, progress, skipped, r)
        except BaseException:
            table.write("partial")
            raise
        finally:
            if own is not None:
                own.close()
        c = table.counts()
        status = "complete" if c["complete"] == len(loaded.points) else "partial"
        table.write(status)
        if plots:
            from moldfiber.post.sweep_plots import write_sweep_plots

            write_sweep_plots(out, table.rows(), loaded.keys, [r for r in table.records.values()],
                              reference=list(loaded.reference) if loaded.reference is not None else None)
        return json.loads((out / "sweep.json").read_text())


def _make_runner(workers, scheduler, retries):
    import dask
    import distributed  # noqa: F401  (its config defaults first: a set() before them would drop them on exit)

    from moldfiber.pipeline.sweep import Runner

    if scheduler:
        return Runner(address=scheduler)
    with dask.config.set({"distributed.scheduler.allowed-failures": int(retries)}):
        return Runner("local", n_workers=workers)


def _serial(out, table, todo, progress, skipped):
    bar = _bar(len(table.records), skipped, progress)
    try:
        for p in todo:
            _postfix(bar, table, 1)
            res = _run_point(p["case"], out / "runs" / p["id"], table.meta(p))
            table.collect(p["id"], res)
            table.write("running")
            bar.update(1)
            _postfix(bar, table, 0)
    finally:
        bar.close()


def _dask(out, table, todo, progress, skipped, runner):
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    client = runner.client
    token = uuid.uuid4().hex[:8]
    futures = {}
    for p in todo:
        f = client.submit(_run_point, p["case"], str(out / "runs" / p["id"]), table.meta(p), pure=False,
                          key=f"sweep-point-{p['id']}-{token}")
        futures[f] = p["id"]
    bar = _bar(len(table.records), skipped, progress)
    left = len(futures)
    try:
        _postfix(bar, table, min(runner.n_workers, left))
        for f in as_completed(futures):
            pid = futures[f]
            try:
                res = f.result()
            except KilledWorker as exc:
                table.collect(pid)
                table.fail(pid, f"its Dask worker died while running it, on every attempt (KilledWorker: "
                                f"{' '.join(str(exc).split())})")
            except Exception as exc:   # the task could not be sent or run
                table.collect(pid)
                table.fail(pid, _one_line(exc))
            else:
                table.collect(pid, res)
            f.release()
            left -= 1
            table.write("running")
            bar.update(1)
            _postfix(bar, table, min(runner.n_workers, left))
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    finally:
        bar.close()
