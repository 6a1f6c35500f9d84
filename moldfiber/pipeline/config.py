"""TOML -> nested frozen keyword-only dataclasses, the one loader of every moldfiber input file.

A schema is a frozen, keyword-only dataclass whose fields are the keys of a
table (a field with ``metadata={"toml": False}`` is not read from the file). A field whose type is a dataclass (or ``X | None`` of one) is a
sub-table; a field typed ``dict`` is a free table (its keys are not checked
here). Every unknown key or table is an error that names it, the table and
the file; so is a value of the wrong type and a missing required key. The
loader records which keys the file set, as dotted names (``"orientation.tol"``),
so that a caller can tell a user's setting from a default it left untouched.
Values keep their TOML type (an integer given for a float field stays an int); a
string is never read as a number, a float never as an integer, and only ``true``
or ``false`` as a boolean.

A field's valid values sit next to it, as ``metadata=valid(...)`` (a range, a
set of choices, finiteness): the loader checks every key the file sets against
them, and the error names the file, the ``[table] key``, the value and what is
valid, in one line.

Defaults live in the schema only; field docs are ``#:`` comments directly
above each field, with the unit in the text.
"""

import dataclasses
import numbers
import types
import typing
from pathlib import Path

import numpy as np

from moldfiber.io.materials import read_toml

__all__ = ["ConfigError", "Loaded", "Valid", "valid", "field_valid", "load_config", "from_dict", "table_fields"]


class ConfigError(ValueError):
    """A bad input file: the message names the key, the table and the file."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Valid:
    """The valid values of a field: bounds (``gt``, ``ge``, ``lt``, ``le``), ``choices``, ``finite``, and
    optionally ``what`` is valid in words.

    A bound of None is no bound; ``finite`` rejects inf and NaN (a bound rejects NaN anyway).
    """

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple | None = None
    finite: bool = False
    #: What is valid, in words, for the message (default: built from the bounds).
    what: str | None = None

    def ok(self, value) -> bool:
        """Whether ``value`` is valid (None, the unset value of an optional key, always is)."""
        if value is None:
            return True
        if self.choices is not None:
            return value in self.choices
        if not isinstance(value, numbers.Real) or isinstance(value, bool):
            return True   # lists and tables: only their type is checked here
        v = float(value)
        if self.finite and not np.isfinite(v):
            return False
        return ((self.gt is None or v > self.gt) and (self.ge is None or v >= self.ge)
                and (self.lt is None or v < self.lt) and (self.le is None or v <= self.le))

    def text(self) -> str:
        """What is valid, in words: ``> 0``, ``in (0, 1]``, ``one of 'a', 'b'``, ``finite, > 0``."""
        if self.what is not None:
            return self.what
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        lo = (f"({self.gt:g}" if self.gt is not None else f"[{self.ge:g}" if self.ge is not None else None)
        hi = (f"{self.lt:g})" if self.lt is not None else f"{self.le:g}]" if self.le is not None else None)
        if lo and hi:
            rng = f"in {lo}, {hi}"
        elif lo:
            rng = (">" if lo[0] == "(" else ">=") + f" {lo[1:]}"
        elif hi:
            rng = ("<" if hi[-1] == ")" else "<=") + f" {hi[:-1]}"
        else:
            rng = ""
        return ", ".join(x for x in ("finite" if self.finite else "", rng) if x) or "any"


def valid(**kw) -> dict:
    """Field metadata that declares the valid values: ``field(default=1, metadata=valid(ge=1))``."""
    return {"valid": Valid(**kw)}


def field_valid(f) -> Valid | None:
    """The :class:`Valid` of a dataclass field, or None."""
    return f.metadata.get("valid")


@dataclasses.dataclass(frozen=True)
class Loaded:
    """A loaded file: ``value`` (the schema instance), ``given`` (dotted names of the keys the file set)."""

    value: typing.Any
    given: frozenset


def _options(tp):
    """The members of a union type (``X | None``), or ``(tp,)``."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return typing.get_args(tp)
    return (tp,)


def _table_class(tp):
    """The dataclass of a sub-table field (``Cls`` or ``Cls | None``), else None."""
    for t in _options(tp):
        if dataclasses.is_dataclass(t):
            return t
    return None


def table_fields(cls) -> dict:
    """Field name -> resolved type of a schema dataclass (the keys of its table)."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.init and f.metadata.get("toml", True)}


_NAMES = {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
          dict: "a table", Path: "a path (string)", type(None): "absent"}


def _matches(value, tp) -> bool:
    """Whether ``value`` fits ``tp`` (numpy scalars and arrays count, for mappings built in Python)."""
    origin = typing.get_origin(tp) or tp
    if tp is typing.Any:
        return True
    if isinstance(value, (bool, np.bool_)):
        return origin is bool
    if origin is float:
        return isinstance(value, numbers.Real)
    if origin is int:
        return isinstance(value, numbers.Integral)
    if origin is Path:
        return isinstance(value, (str, Path))
    if origin in (list, tuple):
        return isinstance(value, (list, tuple, np.ndarray))
    return isinstance(value, origin)


def _convert(value, tp, where, kind, path, given, prefix):
    sub = _table_class(tp)
    if sub is not None and isinstance(value, dict):
        return _build(sub, value, where, kind, path, given, prefix)
    for t in _options(tp):
        if _matches(value, t):
            if (typing.get_origin(t) or t) is Path:
                return Path(value)
            if (typing.get_origin(t) or t) is tuple:
                return tuple(value)
            return value   # kept as given: an integer for a float field stays an int
    want = " or ".join(_NAMES.get(typing.get_origin(t) or t, getattr(t, "__name__", str(t)))
                       for t in _options(tp) if t is not type(None))
    raise ConfigError(f"{kind} {path}: {where} must be {want}, got {value!r}")


def _toml(value) -> str:
    """A value as the file wrote it (``inf``, ``true``, ``"text"``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value) if not isinstance(value, float) else f"{value:g}"


def _build(cls, table, where, kind, path, given, prefix):
    if not isinstance(table, dict):
        raise ConfigError(f"{kind} {path}: [{where}] must be a table")
    fields = table_fields(cls)
    is_root = prefix == ""
    for key in table:
        if key not in fields:
            if is_root:
                raise ConfigError(f"{kind} {path}: unknown table {key!r}; valid tables: {', '.join(fields)}")
            raise ConfigError(f"{kind} {path}: unknown key {key!r} in [{where}]; valid keys: "
                              f"{', '.join(sorted(fields))}")
    kw = {}
    checks = {f.name: field_valid(f) for f in dataclasses.fields(cls)}
    for name, tp in fields.items():
        dotted = f"{prefix}{name}"
        if name in table:
            given.add(dotted)
            label = name if is_root else f"[{where}] {name}"
            kw[name] = _convert(table[name], tp, dotted if _table_class(tp) else label, kind, path, given,
                                f"{dotted}.")
            check = checks.get(name)
            if check is not None and not check.ok(kw[name]):
                raise ConfigError(f"{kind} {path}: {label} must be {check.text()}, got {_toml(kw[name])}")
    missing = [f.name for f in dataclasses.fields(cls) if f.name in fields and f.name not in kw
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        if is_root:
            raise ConfigError(f"{kind} {path}: missing table [{missing[0]}]")
        raise ConfigError(f"{kind} {path}: [{where}] needs {missing[0]!r}")
    try:
        return cls(**kw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{kind} {path}: [{where or cls.__name__}]: {exc}") from exc


def from_dict(data, schema_cls, *, path="<dict>", kind="case file") -> Loaded:
    """Build ``schema_cls`` from a parsed TOML mapping; see :func:`load_config`."""
    given = set()
    value = _build(schema_cls, data, "", kind, path, given, "")
    return Loaded(value=value, given=frozenset(given))


def load_config(path, schema_cls, *, kind="case file") -> Loaded:
    """Read the TOML file ``path`` into ``schema_cls``.

    Parameters
    ----------
    path : path-like
        The TOML file.
    schema_cls : type
        A frozen keyword-only dataclass: its fields are the file's tables and top-level keys.
    kind : str
        What the file is, for the messages (``"case file"``, ``"workflow file"``, ...).

    Returns
    -------
    Loaded
        The schema instance and the dotted names of the keys the file set.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ConfigError
        (a ``ValueError``) unknown or missing keys and tables, values of the wrong type or outside a
        field's ``valid(...)``; the message names the key, the table, the value and the file.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{kind} {path} does not exist")
    return from_dict(read_toml(path, kind), schema_cls, path=path, kind=kind)
