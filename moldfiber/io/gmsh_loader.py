"""The one gmsh loader: a gmsh-API script, ``.geo`` or ``.msh`` file -> nodes, elements, physical groups.

Both mesh readers of moldfiber (:func:`moldfiber.io.mesh.load_mesh`, midplane
triangles; :func:`moldfiber.io.volume_mesh.load_volume_mesh`, sections and
tetrahedra) go through :func:`load_gmsh`, so that a source is run the same
way and a missing or bad file raises the same error: :class:`MeshFileNotFoundError`
(a ``FileNotFoundError`` and a ``ValueError``) for a missing file, a
``ValueError`` naming the file for anything else. A script's parameters are
checked against the signature of its ``build`` (:func:`check_script_params`)
before it runs; a syntax error, a ``ValueError`` of ``build`` or a gmsh
failure is a :class:`moldfiber.io.errors.MeshScriptError` naming the file.

A gmsh-API script is a ``.py`` file defining ``build(*, size, **params)``
that draws into the current gmsh model and may return a dict of defaults
(e.g. region thicknesses).
"""

import importlib.util
import inspect
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from moldfiber.io.errors import MeshScriptError, UserError

__all__ = ["GmshMesh", "PhysicalGroup", "MeshFileNotFoundError", "load_gmsh", "check_script_params",
           "physical_groups",            "SOURCE_SUFFIXES"]

#: The sources :func:`load_gmsh` reads.
SOURCE_SUFFIXES = (".py", ".geo", ".msh")


class MeshFileNotFoundError(FileNotFoundError, ValueError):
    """A mesh source that does not exist (caught as ``FileNotFoundError`` or ``ValueError``)."""


@dataclass(frozen=True, eq=False)
class PhysicalGroup:
    """One physical group of a gmsh model.

    Attributes
    ----------
    dim : int
        Dimension of the group (0 points, 1 curves, 2 surfaces, 3 volumes).
    name : str
        Its name ("" if unnamed).
    tag : int
        Its gmsh tag.
    elements : list of list of (int, ndarray)
        Per entity of the group, ``(gmsh element type, node indices)`` blocks; the node
        indices (flat, ``nodes_per_element`` per element) index :attr:`GmshMesh.nodes`.
    entity_nodes : list of ndarray
        Points only: per entity, the indices of its nodes (the point's node).
    nodes : ndarray
        Indices of every node of the group (gmsh's ``getNodesForPhysicalGroup``), points only.
    """

    dim: int
    name: str
    tag: int
    elements: list
    entity_nodes: list
    nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


@dataclass(frozen=True, eq=False)
class GmshMesh:
    """The nodes and physical groups of a meshed gmsh model.

    Attributes
    ----------
    nodes : ndarray (n, 3)
        Node coordinates in gmsh's node order, m.
    groups : list of PhysicalGroup
        In gmsh's order.
    defaults : dict
        What a script's ``build`` returned (empty for files).
    source : str
        The file (for messages).
    """

    nodes: np.ndarray
    groups: list
    defaults: dict
    source: str


def _load_script(path: Path):
    spec = importlib.util.spec_from_file_location(f"_moldfiber_mesh_{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(mod)
    except SyntaxError as exc:
        raise MeshScriptError(f"mesh script {path}: syntax error at line {exc.lineno}: {exc.msg}; fix the "
                              "script") from exc
    except ImportError as exc:
        raise MeshScriptError(f"mesh script {path}: cannot import {exc.name or exc}; install it or fix the "
                              "script") from exc
    if not callable(getattr(mod, "build", None)):
        raise MeshScriptError(f"mesh file {path}: a mesh script must define build(*, size, **params)")
    return mod


def _type_name(value):
    return {bool: "a boolean", int: "a number", float: "a number", str: "a string"}.get(type(value),
                                                                                    type(value).__name__)


def check_script_params(path, params, build=None) -> None:
    """Check the parameters of a mesh script against the signature of its ``build`` function.

    Every parameter must be one ``build`` takes (else the error lists the valid ones), of the type
    of its default (a number for a number, a string for a string, a boolean for a boolean), and
    every number finite, ``size`` (and every ``size*``) > 0.

    Raises
    ------
    MeshScriptError
        Naming the file, the parameter, its value and what is valid.
    """
    path = Path(path)
    build = _load_script(path).build if build is None else build
    sig = inspect.signature(build)
    taken = {n: p for n, p in sig.parameters.items() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return
    missing = [n for n, p in taken.items() if p.default is inspect.Parameter.empty and n not in params]
    if missing:
        raise MeshScriptError(f"mesh script {path}: parameter(s) {', '.join(missing)} have no default; give "
                              "them in [mesh] params")
    for key, value in params.items():
        if key not in taken:
            raise MeshScriptError(f"mesh script {path}: unknown parameter {key!r}; valid parameters: "
                                  f"{', '.join(taken)}")
        default = taken[key].default
        is_num = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
        if is_num and key.startswith("size") and not (math.isfinite(value) and value > 0):
            raise MeshScriptError(f"mesh script {path}: parameter {key} = {value!r} must be a finite "
                                  "element size > 0 (m)")
        if is_num and not math.isfinite(value):
            raise MeshScriptError(f"mesh script {path}: parameter {key} = {value!r} must be finite")
        if default is inspect.Parameter.empty or default is None:
            continue
        number = isinstance(default, numbers.Real) and not isinstance(default, (bool, np.bool_))
        if number and not is_num:
            raise MeshScriptError(f"mesh script {path}: parameter {key!r} must be a number "
                                  f"(like its default {default!r}), got {_type_name(value)} {value!r}")
        if (isinstance(default, str) and not isinstance(value, str)) or \
                (isinstance(default, bool) and not isinstance(value, (bool, np.bool_))):
            raise MeshScriptError(f"mesh script {path}: parameter {key!r} must be {_type_name(default)} "
                                  f"(like its default {default!r}), got {_type_name(value)} {value!r}")


def load_gmsh(path, *, dim, params=None, suffixes=SOURCE_SUFFIXES, msh_out=None) -> GmshMesh:
    """Run a gmsh source and return its nodes and physical groups.

    Parameters
    ----------
    path : str or Path
        A gmsh-API script (``.py``), a ``.geo`` or a ``.msh`` file.
    dim : {2, 3}
        Dimension to mesh in (scripts, ``.geo`` files, and ``.msh`` files without nodes).
    params : Mapping, optional
        Keyword arguments of a script's ``build`` (lengths in m, e.g. ``size``); only scripts take them.
    suffixes : tuple of str
        The sources the caller accepts (a subset of :data:`SOURCE_SUFFIXES`).
    msh_out : str or Path, optional
        Also write the meshed model there (gmsh format).

    Raises
    ------
    MeshFileNotFoundError
        ``path`` does not exist.
    ValueError
        An unknown file type, parameters for a file, a script without ``build``, or a file gmsh
        cannot read; the message names the file.
    moldfiber.io.errors.MeshScriptError
        (a ``ValueError``) a script's parameters that its ``build`` does not take, of the wrong
        type or out of range (:func:`check_script_params`), a syntax error, a ``ValueError`` of
        ``build`` or a gmsh failure; the message names the file.
    """
    import gmsh

    path = Path(path)
    if not path.exists():
        raise MeshFileNotFoundError(f"mesh file {path} does not exist")
    if path.suffix not in suffixes:
        raise ValueError(f"mesh file {path}: unknown type {path.suffix!r} (use {', '.join(suffixes)})")
    params = dict(params or {})
    if params and path.suffix != ".py":
        raise ValueError(f"mesh file {path}: parameters {sorted(params)} need a gmsh-API .py script")
    own = not gmsh.isInitialized()
    if own:
        gmsh.initialize(["-noenv"], interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.Verbosity", 1)
    defaults = {}
    try:
        gmsh.model.add(f"moldfiber_{path.stem}")
        if path.suffix == ".py":
            build = _load_script(path).build
            check_script_params(path, params, build)
            defaults = _run_build(path, build, params, gmsh, dim)
        else:
            try:
                gmsh.open(str(path))
            except Exception as exc:
                what = "not a gmsh mesh file: " if path.suffix == ".msh" else ""
                raise UserError(f"mesh file {path}: {what}gmsh cannot read it ({exc}); give a mesh gmsh "
                                "writes (.msh) or its source (.geo, .py)") from exc
            if gmsh.model.mesh.getNodes()[0].size == 0 or path.suffix == ".geo":
                gmsh.model.mesh.generate(dim)
        if msh_out is not None:
            gmsh.write(str(msh_out))
        return _extract(gmsh, dict(defaults), str(path))
    finally:
        gmsh.model.remove()
        if own:
            gmsh.finalize()


def physical_groups(path, *, params=None) -> list:
    """``(dim, name)`` of every physical group of a gmsh source, without meshing it.

    Checks the file and a script's parameters as :func:`load_gmsh` does; a ``.msh`` is read whole.
    """
    import gmsh

    path = Path(path)
    if not path.exists():
        raise MeshFileNotFoundError(f"mesh file {path} does not exist")
    params = dict(params or {})
    own = not gmsh.isInitialized()
    if own:
        gmsh.initialize(["-noenv"], interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.Verbosity", 1)
    try:
        gmsh.model.add(f"moldfiber_groups_{path.stem}")
        if path.suffix == ".py":
            build = _load_script(path).build
            check_script_params(path, params, build)
            try:
                build(**params)
            except ValueError as exc:
                raise MeshScriptError(f"mesh script {path}: {exc}") from exc
        else:
            try:
                gmsh.open(str(path))
            except Exception as exc:
                raise UserError(f"mesh file {path}: gmsh cannot read it ({exc})") from exc
        return [(int(d), gmsh.model.getPhysicalName(d, t)) for d, t in gmsh.model.getPhysicalGroups()]
    finally:
        gmsh.model.remove()
        if own:
            gmsh.finalize()


def _run_build(path, build, params, gmsh, dim):
    """``build(**params)`` and the meshing; a ``ValueError`` of the script or a gmsh error names the file."""
    try:
        defaults = build(**params) or {}
    except UserError:
        raise
    except ValueError as exc:
        raise MeshScriptError(f"mesh script {path}: {exc}") from exc
    except Exception as exc:
        if type(exc) is not Exception:   # gmsh raises plain Exception; anything else is a bug of the script
            raise
        raise MeshScriptError(f"mesh script {path}: gmsh failed ({exc}); check the parameters") from exc
    try:
        gmsh.model.mesh.generate(dim)
    except Exception as exc:
        if type(exc) is not Exception:
            raise
        raise MeshScriptError(f"mesh script {path}: gmsh cannot mesh it ({exc}); check the parameters "
                              f"{dict(params)}") from exc
    return defaults


def _extract(gmsh, defaults, src) -> GmshMesh:
    tags, coords, _ = gmsh.model.mesh.getNodes()
    index = np.full(int(tags.max()) + 1 if tags.size else 1, -1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(tags.size)
    groups = []
    for d, ptag in gmsh.model.getPhysicalGroups():
        elements, entity_nodes = [], []
        for e in gmsh.model.getEntitiesForPhysicalGroup(d, ptag):
            types, _, conn = gmsh.model.mesh.getElements(d, e)
            elements.append([(int(ty), index[c.astype(np.int64)]) for ty, c in zip(types, conn)])
            if d == 0:
                entity_nodes.append(index[gmsh.model.mesh.getNodes(d, e)[0].astype(np.int64)])
        nodes = (index[gmsh.model.mesh.getNodesForPhysicalGroup(d, ptag)[0].astype(np.int64)] if d == 0
                 else np.zeros(0, dtype=np.int64))
        groups.append(PhysicalGroup(d, gmsh.model.getPhysicalName(d, ptag), int(ptag), elements, entity_nodes,
                                    nodes))
    return GmshMesh(coords.reshape(-1, 3), groups, defaults, src)
