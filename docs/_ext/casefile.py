"""Generate the case-file reference from the configuration dataclasses.

Every TOML file moldfiber reads is loaded into frozen keyword-only dataclasses.
This module walks them and writes one table per TOML table (key, type,
default, the values the loader accepts (a field's ``valid(...)`` metadata),
description with unit) into ``docs/_generated/casefile/*.rst``.

* Field descriptions come from ``#:`` comments above each field (read with
  :meth:`sphinx.pycode.ModuleAnalyzer.find_attr_docs`). Where a field has none,
  the description falls back to the class docstring (a numpydoc
  ``name : text`` entry or a ````name````: clause); set
  ``MOLDFIBER_DOCS_STRICT=1`` (or ``casefile_strict = True`` in ``conf.py``)
  to turn every missing ``#:`` comment into a warning.
* Classes are discovered, not listed: each file format below names a root
  dataclass; fields typed with another dataclass are TOML tables, followed
  recursively. If the root is not found (the loader has no root dataclass
  yet), the ``tables`` fallback maps table names to dataclasses directly.
* If a pipeline module exposes a solver registry (``SOLVERS``: name ->
  object with a ``tables`` attribute), the tables each solver honours are
  listed too.

Run standalone: ``python docs/_ext/casefile.py`` (from the repository root,
with the package importable); Sphinx runs it from ``conf.py`` at build time.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import os
import pkgutil
import re
import sys
import types
import typing
from pathlib import Path

# The file formats documented: edit this table when a loader gains or moves a root dataclass.
# slug: output file; root: "module:Class" candidates, tried in order (a bare class name is searched
# for in every module of moldfiber.pipeline; "module:*" takes the one dataclass of that module that
# has table fields and is no other's table); tables: fallback table -> "module:Class";
# exclude: root fields that are not TOML keys.
ROOTS = [
    dict(slug="case", title="Part case (``moldfiber run``)",
         intro="A part case: mesh, material, process, numerics, orientation and output. "
               "Complete examples: ``cases/plate.toml``, ``cases/plate_thermal.toml``, "
               "``cases/plate_section.toml``.",
         root=["moldfiber.pipeline.case:Case", "Case", "moldfiber.pipeline.case:*"], exclude={"path"}),
    dict(slug="dem", title="DEM virtual test (``moldfiber dem``)",
         intro="A virtual shear or planar-elongation test of a fiber RVE. "
               "Examples: ``cases/dem/*.toml``.",
         root=["moldfiber.pipeline.dem:DemCase", "DemCase", "DEMCase", "moldfiber.pipeline.dem:*"],
         tables={"fiber": "moldfiber.solvers.dem.params:FiberSpec",
                 "interactions": "moldfiber.solvers.dem.params:InteractionParams",
                 "control": "moldfiber.solvers.dem.simulate:StepControl"},
         module="moldfiber.pipeline.dem", exclude={"path"}),
    dict(slug="workflow", title="Workflow (``moldfiber workflow``)",
         intro="The whole chain: DEM tests, the fit of the flow-dependent model, the part case. "
               "Example: ``cases/workflow/plate_chain.toml``.",
         root=["moldfiber.pipeline.workflow:Workflow", "WorkflowConfig", "moldfiber.pipeline.workflow:*"],
         module="moldfiber.pipeline.workflow", exclude={"path"}),
    dict(slug="calibration", title="Calibration (``moldfiber calibrate``)",
         intro="A fit of orientation-model parameters to A(t) curves. "
               "Examples: ``cases/calibration/*.toml``.",
         root=["moldfiber.pipeline.calibrate:Calibration", "CalibrationConfig",
               "moldfiber.pipeline.calibrate:*"],
         tables={"data": "moldfiber.pipeline.calibrate:DataConfig",
                 "fit": "moldfiber.pipeline.calibrate:FitConfig"},
         module="moldfiber.pipeline.calibrate", exclude={"path"}),
    dict(slug="sweep", title="Sweep (``moldfiber sweep``)",
         intro="A base case run at the points of a grid, a list or a Latin hypercube / Sobol sample. "
               "Example: ``cases/plate_window.toml``; how-to: the sweeps page.",
         root=["moldfiber.pipeline.case_sweep:Sweep", "moldfiber.pipeline.case_sweep:*"],
         module="moldfiber.pipeline.case_sweep", exclude={"path"}),
]
#: attribute names under which a solver object may list the case tables it honours
SOLVER_TABLE_ATTRS = ("tables", "honours", "supported_tables")

STRICT_ENV = "MOLDFIBER_DOCS_STRICT"
OUT = Path(__file__).resolve().parents[1] / "_generated" / "casefile"


def _warn_default(msg):
    print(f"casefile: warning: {msg}", file=sys.stderr)


# ------------------------------------------------------------------ discovery


def _pipeline_modules():
    import moldfiber.pipeline as pkg

    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        try:
            yield importlib.import_module(info.name)
        except Exception:  # a module under construction must not break the docs
            continue


def _resolve(spec):
    """A class from ``module:Class``, ``module:*`` (the module's root dataclass, see
    :func:`_auto_root`), or a bare class name searched for in moldfiber.pipeline."""
    if spec.endswith(":*"):
        return _auto_root(spec[:-2])
    if ":" in spec:
        mod, name = spec.split(":")
        try:
            return getattr(importlib.import_module(mod), name, None)
        except ImportError:
            return None
    for mod in _pipeline_modules():
        obj = getattr(mod, spec, None)
        if dataclasses.is_dataclass(obj):
            return obj
    return None


def _auto_root(modname):
    """The one dataclass in ``modname``'s namespace that has table fields and is no other's table."""
    try:
        mod = importlib.import_module(modname)
    except ImportError:
        return None
    dcs = {obj for obj in vars(mod).values() if isinstance(obj, type) and dataclasses.is_dataclass(obj)}
    tables = {c: {_unwrap(t)[0] for t in _hints(c).values()} - {None} for c in dcs}
    used = set().union(*tables.values()) if tables else set()
    roots = [c for c, t in tables.items() if t and c not in used]
    return roots[0] if len(roots) == 1 else None


def _unwrap(tp):
    """(dataclass or None, optional?) for a field type such as ``X``, ``X | None``."""
    args = typing.get_args(tp) if typing.get_origin(tp) in (typing.Union, types.UnionType) else (tp,)
    optional = type(None) in args
    dcs = [a for a in args if dataclasses.is_dataclass(a)]
    return (dcs[0] if len(dcs) == 1 else None), optional


def _hints(cls):
    try:
        return typing.get_type_hints(cls)
    except Exception:
        return {f.name: f.type for f in dataclasses.fields(cls)}


def walk(cls, prefix="", exclude=()):
    """[(table name, dataclass, how the table is optional, the parent's field doc)] below ``cls``.

    The root table is named ''.
    """
    out, hints = [], _hints(cls)
    parent_docs = field_docs(cls, False, None)
    keys = [f for f in dataclasses.fields(cls) if f.init and f.name not in exclude]
    if any(_unwrap(hints.get(f.name))[0] is None for f in keys):
        out.append((prefix, cls, None, ""))
    for f in keys:
        sub, optional = _unwrap(hints.get(f.name))
        if sub is None:
            continue
        name = f"{prefix}.{f.name}" if prefix else f.name
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            how = "required"
        elif optional and f.default is None:
            how = "optional: leave the table out to switch this off"
        else:
            how = "optional: every key has a default"
        rows = walk(sub, name)
        out.append((name, sub, how, parent_docs.get(f.name, "")))
        out.extend(r for r in rows if r[0] != name)
    return out


# ------------------------------------------------------------------ formatting


_TOML_TYPES = {str: "string", int: "integer", float: "float", bool: "boolean", dict: "table",
               list: "array", Path: "path (string)"}


def type_name(tp):
    if tp is None:
        return ""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        names = " or ".join(type_name(a) for a in args)
        return names + (", optional" if len(args) < len(typing.get_args(tp)) else "")
    if origin is not None:
        return _TOML_TYPES.get(origin, getattr(origin, "__name__", str(origin)))
    if isinstance(tp, str):
        return tp
    return _TOML_TYPES.get(tp, getattr(tp, "__name__", str(tp)))


def toml_literal(v):
    if v is None:
        return "unset"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, (int,)):
        return str(v)
    if isinstance(v, (str, Path)):
        return f'"{v}"'
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_literal(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_literal(x) for x in v) + "]"
    if dataclasses.is_dataclass(v):
        return "(table)"
    return str(v)


def default_of(f):
    if f.default is not dataclasses.MISSING:
        return f"``{toml_literal(f.default)}``"
    if f.default_factory is not dataclasses.MISSING:
        try:
            return f"``{toml_literal(f.default_factory())}``"
        except Exception:
            return "(computed)"
    return "**required**"


def _numpydoc_entries(doc):
    """name -> text of a numpydoc ``name : text`` list (Attributes / Parameters)."""
    out, cur = {}, None
    for line in doc.splitlines():
        m = re.match(r"^(\w+)\s*:\s*(.*)$", line.strip()) if not line.startswith((" " * 8, "\t\t")) else None
        if m and not line.startswith(" " * 5):
            cur = m.group(1)
            out[cur] = [m.group(2)]
        elif cur and line.strip():
            out[cur].append(line.strip())
        elif not line.strip():
            cur = None
    return {k: " ".join(v).strip() for k, v in out.items()}


def _clause(doc, name):
    """The clause of a prose docstring that describes ````name````, or ''."""
    text = " ".join(doc.split())
    for part in re.split(r"(?<=[;.])\s+(?=[`A-Z(])", text):
        if re.search(rf"``{re.escape(name)}``", part):
            return re.sub(rf"^``{re.escape(name)}``:\s*", "", part.rstrip(";"))
    return ""


def class_summary(cls):
    doc = (cls.__doc__ or "").strip()
    if doc.startswith(cls.__name__ + "("):  # dataclass' generated signature
        return ""
    para = doc.split("\n\n")[0]
    return " ".join(para.split())


def field_docs(cls, strict, warn, keys=None):
    """name -> description; ``#:`` comments first, then the class docstring.

    With ``strict``, a field in ``keys`` (default: all) without a ``#:`` comment is a warning.
    """
    from sphinx.pycode import ModuleAnalyzer

    attr = {}
    for klass in reversed(cls.__mro__):   # a field inherited from a base dataclass keeps the base's doc
        try:
            docs = ModuleAnalyzer.for_module(klass.__module__).find_attr_docs()
        except Exception:
            continue
        attr.update({name: lines for (q, name), lines in docs.items() if q == klass.__qualname__})
    qual = cls.__qualname__
    doc = cls.__doc__ or ""
    entries = _numpydoc_entries(doc)
    out = {}
    for f in dataclasses.fields(cls):
        lines = attr.get(f.name)
        if lines:
            out[f.name] = " ".join(" ".join(lines).split())
            continue
        if strict and (keys is None or f.name in keys):
            warn(f"{cls.__module__}.{qual}.{f.name} has no '#:' field doc")
        out[f.name] = entries.get(f.name) or _clause(doc, f.name)
    return out


def rst_safe(text):
    """Docstring prose made safe for an rst table cell: ``literals`` and :roles:`x` kept,
    ``|``, ``*`` and a trailing ``_`` escaped elsewhere (``|A - B|`` is a norm, not a substitution)."""
    parts = re.split(r"(``.+?``|(?::[\w.]+)+:`[^`]+`)", str(text))
    for k in range(0, len(parts), 2):
        p = parts[k].replace("\\", "\\\\")
        p = re.sub(r"([|*])", r"\\\1", p)
        parts[k] = re.sub(r"(\w)_(?=\W|$)", r"\1\\_", p)
    return "".join(parts)


def _cell(text):
    return " ".join(str(text).split()) or " "


def valid_of(f):
    """What the loader accepts for a field (its ``valid(...)`` metadata), or ''."""
    v = f.metadata.get("valid")
    text = v.text() if v is not None and hasattr(v, "text") else ""
    return f"``{text}``" if text and "`" not in text else text


def _list_table(rows, header):
    widths = "18 14 14 14 40" if len(header) == 5 else "18 16 16 50"
    lines = [".. list-table::", "   :header-rows: 1", f"   :widths: {widths}", ""]
    for row in [header, *rows]:
        lines.append(f"   * - {_cell(row[0])}")
        lines.extend(f"     - {_cell(c)}" for c in row[1:])
    return lines + [""]


def _solver_tables():
    """{solver: [tables]} from a SOLVERS registry in moldfiber.pipeline, if there is one."""
    for mod in _pipeline_modules():
        reg = getattr(mod, "SOLVERS", None)
        if not isinstance(reg, typing.Mapping):
            continue
        out = {}
        for name, obj in reg.items():
            for a in SOLVER_TABLE_ATTRS:
                t = getattr(obj, a, None)
                if t is not None:
                    out[name] = sorted(t)
                    break
        if out:
            return out
    return {}


# ------------------------------------------------------------------ pages


def _tables_of(spec, warn):
    root = None
    for cand in spec["root"]:
        root = _resolve(cand)
        if dataclasses.is_dataclass(root):
            break
        root = None
    if root is not None:
        return root, walk(root, exclude=spec.get("exclude", ()))
    tables = []
    for name, target in spec.get("tables", {}).items():
        cls = _resolve(target)
        if dataclasses.is_dataclass(cls):
            tables.append((name, cls, None, ""))
        else:
            warn(f"{spec['slug']}: {target} not found")
    return None, tables


def page(spec, strict=False, warn=_warn_default):
    title = spec["title"]
    lines = [title, "=" * len(title), "", spec["intro"], ""]
    root, tables = _tables_of(spec, warn)
    if root is not None:
        lines += [f"Loaded into :class:`{root.__module__}.{root.__qualname__}`.", ""]
    if spec.get("module"):
        lines += [f"The loader's own description (:mod:`{spec['module']}`) lists every table, "
                  "including any that have no dataclass yet:", "",
                  f".. automodule:: {spec['module']}", "   :no-members:", "   :no-index:", ""]
    if not tables:
        lines += ["No configuration dataclass describes this file yet: the description above is the "
                  "reference.", ""]
    if spec["slug"] == "case":
        solvers = _solver_tables()
        if solvers:
            lines += ["Tables each solver honours (a key a solver cannot honour is an error):", ""]
            lines += [f"* ``{s}``: " + ", ".join(f"``[{t}]``" for t in ts) for s, ts in solvers.items()]
            lines.append("")
    warned = set()

    def warn_once(msg):
        if msg not in warned:
            warned.add(msg)
            warn(msg)

    for name, cls, how, table_doc in tables:
        head = f"[{name}]" if name else "Top-level keys"
        lines += [head, "-" * len(head), ""]
        summary = class_summary(cls)
        if how:
            lines += [f"*{how.capitalize()}.*", ""]
        if table_doc and table_doc != summary:
            lines += [rst_safe(table_doc), ""]
        if summary:
            lines += [rst_safe(summary), ""]
        hints = _hints(cls)
        keys = [f.name for f in dataclasses.fields(cls)
                if f.init and not (not name and f.name in spec.get("exclude", ()))
                and _unwrap(hints.get(f.name))[0] is None]  # sub-tables are documented on their own
        docs = field_docs(cls, strict, warn_once, keys)
        rows = []
        for f in dataclasses.fields(cls):
            if f.name not in keys:
                continue
            rows.append((f"``{f.name}``", type_name(hints.get(f.name)), default_of(f), valid_of(f),
                         rst_safe(docs.get(f.name, ""))))
        if rows:
            lines += _list_table(rows, ("key", "type", "default", "valid", "description (unit)"))
        else:
            lines += ["No keys of its own: its sub-tables follow.", ""]
        lines += [f"Dataclass: :class:`{cls.__module__}.{cls.__qualname__}`.", ""]
    return "\n".join(lines) + "\n"


def generate(out_dir=OUT, strict=None, warn=_warn_default):
    """Write one ``<slug>.rst`` per file format into ``out_dir``; return the paths."""
    if strict is None:
        strict = os.environ.get(STRICT_ENV, "") not in ("", "0")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for spec in ROOTS:
        p = out_dir / f"{spec['slug']}.rst"
        text = page(spec, strict, warn)
        if not p.exists() or p.read_text() != text:  # unchanged files keep their time stamps
            p.write_text(text)
        paths.append(p)
    return paths


def setup(app):
    from sphinx.util import logging as sphinx_logging

    log = sphinx_logging.getLogger(__name__)
    app.add_config_value("casefile_strict", None, "env")

    def run(app):
        generate(strict=app.config.casefile_strict, warn=lambda m: log.warning(m, type="casefile"))

    app.connect("builder-inited", run)
    return {"parallel_read_safe": True, "version": "1"}


if __name__ == "__main__":
    for p in generate():
        print(p)
