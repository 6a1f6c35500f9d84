"""Midsurface cavity meshes: gmsh sources or other tools' files -> triangles in 3D + thickness + gate.

The contract (``meshes/README.md``):

* every triangle belongs to one **region** (a gmsh physical surface; in other
  files an element set, a region cell field, else the whole part); each region
  has a full gap thickness ``h`` (m), or each triangle has its own from a field;
* a physical **curve or point named** ``gate`` (a node or element set ``gate``),
  or the case's gate coordinates, says where melt enters;
* other physical **points** (one-node node sets) are named probe positions (optional);
* physical **curves** named in the case's ``[feed]`` table are the feed system (sprue, runners,
  gates: line elements with a cross-section, :mod:`moldfiber.solvers.hele_shaw.feed`), which can
  also be a polyline of the case; the ``gate`` is then the feed's free end. Other curves are ignored.

A region's thickness comes from the case (one number, or ``[mesh.thickness]``,
name -> m) or, for gmsh-API scripts and Nastran files, from the defaults their
``build`` function returns or their PSHELL cards; the case wins. A cell or point
field of the file can give it instead. Sources: a gmsh-API Python script (``.py``
defining ``build(*, size, **params) -> dict | None`` that draws into the current
gmsh model), a ``.geo`` or ``.msh`` file, or a file meshio reads
(:mod:`moldfiber.io.mesh_import`). Every contract violation raises a
``ValueError`` starting ``mesh <file>:`` and naming the group, field or cell.
"""

import logging
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Mapping

import numpy as np
from skfem import MeshTri

from moldfiber.io.gmsh_loader import GmshMesh, load_gmsh

logger = logging.getLogger(__name__)

GATE = "gate"


@dataclass(frozen=True, kw_only=True, eq=False)
class CavityMesh:
    """A midsurface triangle mesh with the data the filling solver needs.

    Attributes
    ----------
    mesh : skfem.MeshTri
        Midsurface triangles: ``mesh.p`` node coordinates in m, (2, n_nodes) for a planar mesh in
        z = 0, (3, n_nodes) otherwise (:attr:`xyz` is always 3D); ``mesh.t`` (3, n_elements).
    thickness : ndarray, shape (n_elements,)
        Full gap ``h`` per triangle, m.
    region : ndarray of int, shape (n_elements,)
        Index into ``region_names`` per triangle.
    region_names : tuple of str
        Physical surface names.
    gate_nodes : ndarray of int
        Nodes of the ``gate`` group.
    gate_weights : ndarray, shape (len(gate_nodes),)
        Share of the gate flow rate each gate node takes (sums to 1): by
        length along a gate curve, equal shares for gate points.
    points : dict of str -> ndarray, shape (2,) or (3,) (as ``mesh.p``)
        Named physical points (probes), m.
    source : str
        The file the mesh came from (for messages).
    warnings : tuple of str
        What the loader found doubtful but usable (a gate point off its nearest node, pieces the
        gate does not reach); a run adds them to its summary's warnings.
    lines : ndarray of int, shape (2, n_lines), optional
        Feed-system line elements (sprue, runners, gates: :mod:`moldfiber.solvers.hele_shaw.feed`),
        node indices into the same node array as the triangles; the gate nodes are then the
        feed's free end.
    line_sections : moldfiber.solvers.hele_shaw.feed.LineSections, optional
        Cross-section of each line element (with ``lines``).
    """

    mesh: MeshTri
    thickness: np.ndarray
    region: np.ndarray
    region_names: tuple
    gate_nodes: np.ndarray
    gate_weights: np.ndarray
    points: dict = field(default_factory=dict)
    source: str = ""
    warnings: tuple = ()
    lines: np.ndarray | None = None
    line_sections: object = None

    @property
    def n_lines(self) -> int:
        return 0 if self.lines is None else self.lines.shape[1]

    @property
    def inlet_nodes(self) -> np.ndarray:
        """Nodes held at the inlet orientation: the gate nodes, or with a feed all nodes of its line
        elements (the cavity's entry nodes among them; the feed's own orientation is not computed)."""
        if not self.n_lines:
            return np.asarray(self.gate_nodes)
        return np.unique(np.concatenate([self.lines.ravel(), self.gate_nodes]))

    def line_lengths(self) -> np.ndarray:
        """Length of each line element, m."""
        if not self.n_lines:
            return np.zeros(0)
        x = self.xyz
        return np.linalg.norm(x[self.lines[1]] - x[self.lines[0]], axis=1)

    @property
    def n_nodes(self) -> int:
        return self.mesh.p.shape[1]

    @property
    def xyz(self) -> np.ndarray:
        """Node coordinates (n_nodes, 3), m (z = 0 on a planar mesh)."""
        p = np.asarray(self.mesh.p, dtype=float)
        return p.T if p.shape[0] == 3 else np.column_stack([p.T, np.zeros(p.shape[1])])

    @cached_property
    def geometry(self):
        """The :class:`moldfiber.solvers.surface.SurfaceGeometry` of the triangles (normals, sheets, junctions)."""
        from moldfiber.solvers.surface import surface_geometry

        return surface_geometry(self.xyz, self.mesh.t.T, thickness=self.thickness, src=self.source)

    @property
    def planar(self) -> bool:
        """A flat midplane in z = 0 (``mesh.p`` has two rows)."""
        return self.mesh.p.shape[0] == 2

    def element_areas(self) -> np.ndarray:
        """Triangle areas, m^2."""
        p, t = self.mesh.p, self.mesh.t
        a, b, c = p[:, t[0]], p[:, t[1]], p[:, t[2]]
        if p.shape[0] == 2:
            return 0.5 * np.abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
        return 0.5 * np.linalg.norm(np.cross((b - a).T, (c - a).T), axis=1)

    def nodal_volumes(self) -> np.ndarray:
        """Control volume of every node, ``sum_e h_e A_e / 3`` (m^3, median-dual, lumped), plus
        ``A_section length / 2`` of each line element at each of its nodes."""
        w = self.element_areas() * self.thickness / 3.0
        V = np.bincount(self.mesh.t.ravel(), weights=np.repeat(w[None, :], 3, 0).ravel(), minlength=self.n_nodes)
        if self.n_lines:
            wl = 0.5 * self.line_sections.area * self.line_lengths()
            V += np.bincount(self.lines.ravel(), weights=np.tile(wl, 2), minlength=self.n_nodes)
        return V

    def nodal_thickness(self) -> np.ndarray:
        """Area-weighted mean gap of the triangles around each node, m (at a node of line elements
        only: the mean hydraulic diameter ``4 A / P`` of its lines)."""
        a = self.element_areas()
        t = self.mesh.t.ravel()
        num = np.bincount(t, weights=np.tile(a * self.thickness, 3), minlength=self.n_nodes)
        den = np.bincount(t, weights=np.tile(a, 3), minlength=self.n_nodes)
        if self.n_lines:
            dh = 2.0 * self.line_sections.hydraulic_radius
            only = den == 0
            ln = self.lines.ravel()
            num_l = np.bincount(ln, weights=np.tile(dh, 2), minlength=self.n_nodes)
            den_l = np.bincount(ln, minlength=self.n_nodes).astype(float)
            num, den = np.where(only, num_l, num), np.where(only, den_l, den)
        return num / den


def load_mesh(path, *, params: Mapping | None = None, thickness=None, thickness_field: str | None = None,
              region_field: str | None = None, gate=None, msh_out=None, feed: Mapping | None = None) -> CavityMesh:
    """Read a midsurface mesh (gmsh source or another tool's file) and check the contract.

    Parameters
    ----------
    path : str or Path
        ``.py`` gmsh-API script, ``.geo`` or ``.msh`` file (gmsh), or a file of
        :data:`moldfiber.io.mesh_import.MESHIO_SUFFIXES` (meshio: ``.vtu``, ``.vtk``, ``.inp``,
        ``.stl``, ``.obj``, ``.bdf``/``.nas``).
    params : Mapping, optional
        Keyword arguments of the script's ``build`` (lengths in m, e.g. ``size``).
    thickness : float or Mapping, optional
        Full gap thickness, m: one number for the whole part, or region name -> m (overrides the
        script's defaults and a Nastran file's PSHELL thicknesses).
    thickness_field : str, optional
        A cell field (per triangle) or point field (per node, averaged over each triangle) of a
        meshio file holding the full gap, m; excludes ``thickness``.
    region_field : str, optional
        An integer cell field of a meshio file whose values are the regions.
    gate : list or dict, optional
        The gate by coordinates, replacing the file's ``gate`` group: ``[[x, y, z], ...]`` (m) or
        ``{"line": [[x0, y0, z0], [x1, y1, z1]], "tol": m}`` (:mod:`moldfiber.io.mesh_locate`).
    msh_out : str or Path, optional
        Also write the generated mesh there (gmsh format), for inspection (gmsh sources only).
    feed : Mapping, optional
        The feed system (the case's ``[feed]`` table), name -> ``{"section": kind, sizes...}`` with the
        sizes of the kind in m (``diameter``; ``width``, ``height``; ``top``, ``bottom``, ``height``):
        a physical curve of that name (gmsh sources) becomes line elements, or, with ``points``
        (``[[x, y, z], ...]``, m) and ``size`` (m), a polyline meshed into line elements that ends at
        the cavity node nearest its last point. The melt enters at the feed's free end: the
        polyline's first point, else the ``gate`` group (which must then lie on the feed's curves).

    Raises
    ------
    FileNotFoundError, ValueError
        As :func:`moldfiber.io.gmsh_loader.load_gmsh` for a missing or bad file; ``ValueError``
        starting ``mesh <file>:`` and naming the group, field, cell or point for a contract
        violation. Warnings (a gate point off its nearest node, pieces the gate does not reach)
        are in :attr:`CavityMesh.warnings`.
    """
    from moldfiber.io.gmsh_loader import MeshFileNotFoundError, SOURCE_SUFFIXES
    from moldfiber.io.mesh_import import MESHIO_SUFFIXES, read_meshio

    path = Path(path)
    src = str(path)
    suffix = path.suffix.lower()
    if not path.exists():
        raise MeshFileNotFoundError(f"mesh file {path} does not exist")
    if suffix not in SOURCE_SUFFIXES + MESHIO_SUFFIXES:
        raise ValueError(f"mesh file {path}: unknown type {path.suffix!r} (use "
                         f"{', '.join(SOURCE_SUFFIXES + MESHIO_SUFFIXES)})")
    if thickness_field is not None and thickness is not None and (not isinstance(thickness, Mapping)
                                                                  or thickness):
        raise ValueError(f"mesh {src}: thickness_field {thickness_field!r} and thickness are both given; "
                         "give one")
    if suffix in MESHIO_SUFFIXES:
        for key, v in (("params", params), ("msh_out", msh_out)):
            if v:
                raise ValueError(f"mesh {src}: {key} is for gmsh sources (.py, .geo, .msh), not a "
                                 f"{path.suffix} file")
        raw = read_meshio(path, region_field=region_field, thickness_field=thickness_field)
        defaults = raw["defaults"]
    else:
        for key, v in (("thickness_field", thickness_field), ("region_field", region_field)):
            if v is not None:
                raise ValueError(f"mesh {src}: {key} {v!r} needs a mesh file with fields "
                                 f"({', '.join(MESHIO_SUFFIXES)}); a gmsh source has physical groups")
        g = load_gmsh(path, dim=2, params=params, msh_out=msh_out)
        raw, defaults = _extract(g, g.source), g.defaults
    if isinstance(thickness, Mapping) or thickness is None:
        thickness = {**defaults, **dict(thickness or {})}
    warnings = []
    if gate is not None:
        from moldfiber.io.mesh_locate import gate_from_coordinates

        tri = np.vstack(list(raw["surfaces"].values())) if raw["surfaces"] else np.zeros((0, 3), int)
        if tri.size:
            planar = not np.any(raw["xyz"][np.unique(tri), 2])
            if raw["gate"] is not None:
                logger.info("mesh %s: [mesh] gate replaces the file's gate group", src)
            raw["gate"] = gate_from_coordinates(gate, raw["xyz"], tri, src, warnings, planar=planar)
    if feed:
        _feed_lines(raw, feed, src)
    return _build(raw, thickness, src, warnings=warnings)


_SECTION_KEYS = {"circular": ("diameter",), "rectangular": ("width", "height"),
                 "trapezoidal": ("top", "bottom", "height")}


def _feed_lines(raw, feed, src):
    """Add ``lines`` (m, 2), ``line_kind`` and ``line_dims`` to ``raw`` from the ``[feed]`` table (polyline
    nodes appended to ``raw["xyz"]``; the gate moved to the polylines' first points)."""
    curves = raw.get("curves", {})
    tri = np.vstack(list(raw["surfaces"].values())) if raw["surfaces"] else np.zeros((0, 3), int)
    cav_nodes = np.unique(tri)
    segs, kinds, dims, inlets = [], [], [], []
    for name, spec in feed.items():
        where = f"mesh {src}: [feed.{name}]"
        if not isinstance(spec, Mapping):
            raise ValueError(f"{where}: expected a table with section and sizes")
        kind = spec.get("section")
        if kind not in _SECTION_KEYS:
            raise ValueError(f"{where}: section {kind!r}; use one of {', '.join(_SECTION_KEYS)}")
        known = {"section", "points", "size", *_SECTION_KEYS[kind]}
        unknown = sorted(set(spec) - known)
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {unknown} for a {kind} section; expected "
                             f"{', '.join(sorted(known))}")
        missing = [k for k in _SECTION_KEYS[kind] if k not in spec]
        if missing:
            raise ValueError(f"{where}: missing size(s) {missing} of a {kind} section, m")
        d = [float(spec[k]) for k in _SECTION_KEYS[kind]]
        if not all(np.isfinite(x) and x > 0 for x in d):
            raise ValueError(f"{where}: section sizes must be positive, m")
        if "points" in spec:
            pts = np.asarray(spec["points"], dtype=float)
            size = float(spec.get("size", 0.0))
            if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] not in (2, 3):
                raise ValueError(f"{where}: points must be at least two [x, y, z] coordinates, m")
            if not size > 0:
                raise ValueError(f"{where}: a polyline needs its element size (size, m)")
            if pts.shape[1] == 2:
                pts = np.column_stack([pts, np.zeros(len(pts))])
            xyz = raw["xyz"]
            end = int(cav_nodes[np.argmin(np.linalg.norm(xyz[cav_nodes, :3] - pts[-1], axis=1))])
            pts[-1] = xyz[end, :3]
            chain = [pts[0]]
            for a, b in zip(pts[:-1], pts[1:]):
                k = max(int(np.ceil(np.linalg.norm(b - a) / size - 1e-9)), 1)
                chain.extend(a + (b - a) * (np.arange(1, k + 1) / k)[:, None])
            new = np.array(chain[:-1])
            n0 = xyz.shape[0]
            raw["xyz"] = np.vstack([xyz, np.column_stack([new, np.zeros((len(new), xyz.shape[1] - 3))])
                                    if xyz.shape[1] > 3 else new])
            ids = np.append(np.arange(n0, n0 + len(new)), end)
            seg = np.column_stack([ids[:-1], ids[1:]])
            inlets.append(n0)
        elif name in curves:
            seg = curves[name]
        else:
            raise ValueError(f"{where}: no physical curve {name!r} in the mesh and no points; the feed's "
                             f"curves: {sorted(curves) or 'none'}")
        segs.append(seg)
        kinds += [kind] * len(seg)
        dims.append(np.tile(np.pad(d, (0, 3 - len(d))), (len(seg), 1)))
    raw["lines"] = np.vstack(segs)
    raw["line_kind"] = np.array(kinds)
    raw["line_dims"] = np.vstack(dims)
    if inlets:
        if raw["gate"] is not None:
            logger.info("mesh %s: the melt enters at the feed polyline's first point, not at the gate group", src)
        raw["gate"] = (0, np.array(inlets))


def _extract(g: GmshMesh, src):
    xyz = g.nodes
    if xyz.shape[0] == 0:
        raise ValueError(f"mesh {src}: gmsh made no nodes (did the 2D meshing fail?)")
    surfaces, gate, points, curves = {}, None, {}, {}
    for grp in g.groups:
        dim = grp.dim
        name = grp.name or f"{dim}:{grp.tag}"
        if dim == 2:
            tri = []
            for blocks in grp.elements:
                for et, en in blocks:
                    if et != 2:
                        raise ValueError(f"mesh {src}: surface {name!r} has non-triangle elements (gmsh type {et})")
                    tri.append(en.reshape(-1, 3))
            surfaces[name] = np.vstack(tri) if tri else np.zeros((0, 3), int)
        elif name == GATE and dim in (0, 1):
            if dim == 1:
                segs = [en.reshape(-1, 2) for blocks in grp.elements for _, en in blocks]
                gate = (dim, np.vstack(segs) if segs else np.zeros((0, 2), int))
            else:
                gate = (dim, np.concatenate(grp.entity_nodes))
        elif dim == 1:   # feed curves (used when the case's [feed] names them)
            segs = [en.reshape(-1, 2) for blocks in grp.elements for _, en in blocks]
            curves[name] = np.vstack(segs) if segs else np.zeros((0, 2), int)
        elif dim == 0:
            points[name] = xyz[grp.entity_nodes[0][0], :3].copy()
    if not np.any(xyz[:, 2]):   # a planar midplane in z = 0: two coordinates
        points = {k: v[:2] for k, v in points.items()}
    return dict(xyz=xyz, surfaces=surfaces, gate=gate, points=points, curves=curves)


def _rcm(tri, n):
    import scipy.sparse as sp
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    r = np.repeat(tri, 3, axis=1).ravel()
    c = np.tile(tri, (1, 3)).ravel()
    g = sp.csr_matrix((np.ones(r.size), (r, c)), shape=(n, n))
    return np.asarray(reverse_cuthill_mckee(g, symmetric_mode=True))


def _build(raw, thickness, src, *, warnings=()) -> CavityMesh:
    """The checked :class:`CavityMesh` of a raw dict (``xyz``, ``surfaces``, ``gate``, ``points`` and,
    from a file with fields, ``thickness_el`` (region -> per-triangle gap, m) and ``cells`` (region ->
    file cell index of each triangle, for messages)); ``thickness``: one number or region -> m."""
    from moldfiber.io.mesh_checks import check_duplicates, element_thickness, unreached_pieces

    surfaces = raw["surfaces"]
    if not surfaces or not sum(len(v) for v in surfaces.values()):
        raise ValueError(f"mesh {src}: no physical surface; every cavity region must be a named physical surface")
    names = tuple(sorted(surfaces))
    h = element_thickness(raw, thickness, names, src, field_hint="cells" in raw)
    if raw["gate"] is None:
        raise ValueError(f"mesh {src}: no physical curve or point named {GATE!r}; the gate group is required "
                         "(or give the gate by coordinates: [mesh] gate)")
    tri = np.vstack([surfaces[n] for n in names])
    region = np.concatenate([np.full(len(surfaces[n]), i) for i, n in enumerate(names)])
    if np.any(tri < 0) or np.any(tri >= raw["xyz"].shape[0]):
        raise ValueError(f"mesh {src}: triangles reference unknown nodes")
    check_duplicates(tri, region, names, raw.get("cells"), src)
    used, inv = np.unique(tri.ravel(), return_inverse=True)
    renum = np.full(raw["xyz"].shape[0], -1)
    renum[used] = np.arange(used.size)
    tri = inv.reshape(-1, 3)
    order = _rcm(tri, used.size)  # node order with a small bandwidth: cache-friendly sparse work
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    renum[used] = rank
    tri = rank[tri]
    old_of_new = used[order]
    lines = raw.get("lines")
    if lines is not None:   # nodes of the feed's line elements only: numbered after the cavity's
        lines = np.asarray(lines, dtype=np.int64)
        if np.any(lines < 0) or np.any(lines >= raw["xyz"].shape[0]):
            raise ValueError(f"mesh {src}: feed line elements reference unknown nodes")
        extra = np.setdiff1d(np.unique(lines), used)
        renum[extra] = used.size + np.arange(extra.size)
        old_of_new = np.concatenate([old_of_new, extra])
        lines = renum[lines].T.copy()
    dim = 2 if not np.any(raw["xyz"][old_of_new, 2]) else 3
    p = raw["xyz"][old_of_new, :dim].T.copy()
    mesh = MeshTri(p, tri.T.copy())
    gdim, g = raw["gate"]
    g0 = np.asarray(g)
    g = renum[g0]
    if g.size == 0:
        raise ValueError(f"mesh {src}: the {GATE!r} group has no nodes")
    if np.any(g < 0):
        k = np.flatnonzero(g.ravel() < 0)
        x = raw["xyz"][g0.ravel()[k[0]]]
        raise ValueError(f"mesh {src}: {k.size} node(s) of the {GATE!r} group are no nodes of the cavity "
                         f"triangles (first: [{', '.join(f'{c:g}' for c in x)}] m); the gate lies on a surface "
                         "that is not part of the mesh")
    if gdim == 1:
        length = np.linalg.norm(p[:, g[:, 0]] - p[:, g[:, 1]], axis=0)
        w = np.bincount(g.ravel(), weights=np.repeat(length / 2.0, 2), minlength=p.shape[1])
        gate_nodes = np.unique(g)
        gate_w = w[gate_nodes] / w[gate_nodes].sum()
    else:
        gate_nodes = np.unique(g)
        gate_w = np.full(gate_nodes.size, 1.0 / gate_nodes.size)
    reach_from = gate_nodes
    line_sections = None
    if lines is not None:
        from moldfiber.solvers.hele_shaw.feed import sections

        if not np.all(np.isin(gate_nodes, lines)):
            raise ValueError(f"mesh {src}: with a feed the {GATE!r} group is the feed's free end and must lie "
                             "on its curves (or give the feed as a polyline: [feed.<name>] points)")
        line_sections = sections(raw["line_kind"], raw["line_dims"], lines.shape[1])
        reach_from = np.unique(lines[lines < used.size])   # the cavity's entry nodes
    warnings = [*warnings, *unreached_pieces(p[:, :used.size], tri, region, names, reach_from, src)]
    for w_ in warnings:
        logger.warning(w_)
    points = dict(raw["points"])
    if dim == 2:
        points = {k: np.asarray(v)[:2] for k, v in points.items()}
    logger.info("mesh %s: %d nodes, %d triangles, regions %s", src, p.shape[1], tri.shape[0], names)
    cav = CavityMesh(mesh=mesh, thickness=h, region=region, region_names=names, gate_nodes=gate_nodes,
                     gate_weights=gate_w, points=points, source=src, warnings=tuple(warnings), lines=lines,
                     line_sections=line_sections)
    cav.geometry   # checked now: degenerate triangles, a non-orientable sheet
    return cav


def plate_with_inlet_strip(*, Lx, Ly, strip_length, strip_y0, strip_width, probes, size, size_min, names):
    """Mesh scripts: an ``Lx x Ly`` plate in z = 0 with an inlet strip (a gate tab or a film land)
    ``strip_length`` long in -x off its edge x = 0, from ``y = strip_y0``, ``strip_width`` wide, drawn into
    the current gmsh model with the physical surfaces ``names = (plate, strip)``, the curve ``gate``
    (the strip's outer end) and the probe points (name -> (x, y), m) as mesh nodes. Returns the gate's
    curve tags (for further groups on the same edge)."""
    import gmsh

    occ = gmsh.model.occ
    plate = occ.addRectangle(0.0, 0.0, 0.0, Lx, Ly)
    strip = occ.addRectangle(-strip_length, strip_y0, 0.0, strip_length, strip_width)
    out, _ = occ.fragment([(2, plate)], [(2, strip)])
    pts = {name: occ.addPoint(x, y, 0.0) for name, (x, y) in probes.items()}
    occ.synchronize()
    surfs = [t for d, t in out if d == 2]
    com = {s: occ.getCenterOfMass(2, s) for s in surfs}
    s_plate = next(s for s in surfs if com[s][0] > 0)
    s_strip = next(s for s in surfs if com[s][0] < 0)
    gmsh.model.mesh.embed(0, list(pts.values()), 2, s_plate)
    gate = [c for _, c in gmsh.model.getBoundary([(2, s_strip)], oriented=False)
            if abs(occ.getCenterOfMass(1, c)[0] + strip_length) < 1e-9]
    gmsh.option.setNumber("Mesh.MeshSizeMin", size_min)
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.model.addPhysicalGroup(2, [s_plate], name=names[0])
    gmsh.model.addPhysicalGroup(2, [s_strip], name=names[1])
    gmsh.model.addPhysicalGroup(1, gate, name=GATE)
    for name, tag in pts.items():
        gmsh.model.addPhysicalGroup(0, [tag], name=name)
    return gate


def script_main(build, *, default_size, default_out, doc=None, argv=None, dim=2):
    """Command line of a mesh script: ``python meshes/X.py --size S --out X.msh``.

    Calls ``build(size=S)`` in a fresh gmsh model, meshes in ``dim`` (2: midplane, 3: volume)
    and writes the file.
    """
    import argparse

    ap = argparse.ArgumentParser(description=doc)
    ap.add_argument("--size", type=float, default=default_size, help="element size, m")
    ap.add_argument("--out", default=default_out, help="output .msh file")
    a = ap.parse_args(argv)
    import gmsh

    gmsh.initialize()
    try:
        build(size=a.size)
        gmsh.model.mesh.generate(dim)
        gmsh.write(a.out)
    finally:
        gmsh.finalize()
