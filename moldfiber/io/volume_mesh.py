"""Volume meshes of the Stokes solver: 2D sections (x-z, plane strain) and 3D cavities.

A mesh source is a gmsh-API script ``build(*, size, **params)`` (as in
``meshes/``) that draws into the current gmsh model, a ``.geo`` or a ``.msh``
file (read by :func:`moldfiber.io.gmsh_loader.load_gmsh`), with the contract

* every triangle (2D) or tetrahedron (3D) belongs to a physical group of the
  top dimension: a cavity region (any name, e.g. ``plate``, ``sprue``);
* a boundary group named ``gate`` (curves in 2D, surfaces in 3D) where the
  melt enters;
* optional boundary group ``vent``: always open to the air (the rest of the
  boundary is wall; the walls the melt has not reached yet are open too, see
  :mod:`.fill`);
* optional boundary group ``symmetry``: planes of symmetry, free slip (``u.n = 0``)
  for good;
* physical points: named probes (a mesh node sits on each).

A 2D section is drawn in gmsh's x-y plane and read as the part's x-z plane
(``axes = (0, 2)``): mesh coordinates ``(x, z)``.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from skfem import MeshTet, MeshTri

from moldfiber.io.gmsh_loader import GmshMesh, load_gmsh

__all__ = ["StokesCavity", "load_volume_mesh", "cavity_from_arrays"]

GATE, VENT, SYMMETRY = "gate", "vent", "symmetry"


@dataclass(frozen=True, kw_only=True, eq=False)
class StokesCavity:
    """A triangle (section) or tetrahedron mesh with gate, vents, regions and probes.

    Attributes
    ----------
    mesh : skfem.MeshTri or skfem.MeshTet
        Coordinates in m.
    axes : tuple of int
        The part's axes of the mesh coordinates: ``(0, 2)`` for an x-z section, ``(0, 1, 2)`` in 3D.
    gate_facets, vent_facets, symmetry_facets : int arrays
        Boundary facets (indices into ``mesh.facets``) of the gate, the vents and the symmetry planes.
    region : int array (E,)
        Region index of every element into ``region_names``.
    points : dict name -> node index
        Probes.
    source : str
    """

    mesh: object
    axes: tuple
    gate_facets: np.ndarray
    vent_facets: np.ndarray
    region: np.ndarray
    region_names: tuple
    points: dict = field(default_factory=dict)
    source: str = ""
    symmetry_facets: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def dim(self):
        return self.mesh.dim()

    @property
    def n_nodes(self):
        return self.mesh.p.shape[1]

    def gate_nodes(self):
        return np.unique(self.mesh.facets[:, self.gate_facets])

    def element_volumes(self):
        """Element areas (2D, m^2 per m of width) or volumes (3D, m^3)."""
        p, t = self.mesh.p, self.mesh.t
        J = np.stack([p[:, t[k]] - p[:, t[0]] for k in range(1, t.shape[0])], axis=1)  # (d, d, E)
        return np.abs(np.linalg.det(J.transpose(2, 0, 1))) / (2.0 if self.dim == 2 else 6.0)

    def nodal_volumes(self):
        """Lumped (vertex-share) control volumes, m^2 (2D, per m of width) or m^3."""
        w = self.element_volumes() / self.mesh.t.shape[0]
        return np.bincount(self.mesh.t.ravel(), weights=np.tile(w, self.mesh.t.shape[0]), minlength=self.n_nodes)


def cavity_from_arrays(points, cells, *, gate, vent=None, region=None, region_names=("cavity",), probes=None,
                       axes=None, source="arrays", symmetry=None):
    """Build a :class:`StokesCavity` from node coordinates (d, N), cells (d+1, E) and facet node lists.

    ``gate``, ``vent`` and ``symmetry`` are (d, F) arrays of facet vertex indices (any order).
    """
    points = np.ascontiguousarray(points, dtype=float)
    cells = np.ascontiguousarray(cells, dtype=np.int64)
    dim = points.shape[0]
    mesh = (MeshTri if dim == 2 else MeshTet)(points, cells)
    axes = tuple(axes) if axes is not None else ((0, 2) if dim == 2 else (0, 1, 2))
    gf = _facet_index(mesh, gate, GATE, source)
    vf = _facet_index(mesh, vent, VENT, source) if vent is not None and len(np.asarray(vent).T) else np.zeros(0, int)
    sf = (_facet_index(mesh, symmetry, SYMMETRY, source) if symmetry is not None and len(np.asarray(symmetry).T)
          else np.zeros(0, int))
    if np.intersect1d(gf, sf).size:
        raise ValueError(f"{source}: the groups {GATE!r} and {SYMMETRY!r} share facets")
    region = np.zeros(mesh.t.shape[1], dtype=int) if region is None else np.asarray(region)
    return StokesCavity(mesh=mesh, axes=axes, gate_facets=gf, vent_facets=vf, region=region,
                        region_names=tuple(region_names), points=dict(probes or {}), source=source,
                        symmetry_facets=sf)


def _facet_index(mesh, nodes, name, source):
    nodes = np.sort(np.asarray(nodes, dtype=np.int64), axis=0)
    if nodes.size == 0:
        raise ValueError(f"{source}: the boundary group {name!r} has no facets")
    fac = np.sort(mesh.facets, axis=0)
    lookup = {tuple(c): i for i, c in enumerate(fac[:, mesh.boundary_facets()].T)}
    bf = mesh.boundary_facets()
    idx = [lookup.get(tuple(c)) for c in nodes.T]
    if any(i is None for i in idx):
        raise ValueError(f"{source}: {sum(i is None for i in idx)} facet(s) of the group {name!r} are not "
                         "on the boundary of the mesh; expected boundary curves (2D) or surfaces (3D)")
    return bf[np.asarray(idx)]


def load_volume_mesh(path, *, dim, params=None):
    """Mesh a gmsh-API script (``build(*, size, **params)``), a ``.geo`` or read a ``.msh``: a :class:`StokesCavity`.

    Parameters
    ----------
    path : str or Path
    dim : {2, 3}
        2: a section drawn in gmsh's x-y plane, read as x-z; 3: tetrahedra.
    params : dict, optional
        Keyword arguments of the script's ``build`` (``size`` in m, ...).

    Raises
    ------
    FileNotFoundError, ValueError
        As :func:`moldfiber.io.gmsh_loader.load_gmsh` for a missing or bad file; ``ValueError``
        naming the file for a bad ``dim`` or a contract violation.
    """
    path = Path(path)
    if dim not in (2, 3):
        raise ValueError(f"{path}: dim must be 2 (x-z section) or 3, got {dim}")
    g = load_gmsh(path, dim=dim, params=params)
    return _extract(g, dim, g.source)


def _extract(g: GmshMesh, dim, src):
    xyz = g.nodes.T
    cell_type, facet_type = (2, 1) if dim == 2 else (4, 2)
    cells, region, names = [], [], []
    gate = vent = sym = None
    probes = {}
    for grp in g.groups:
        d, name = grp.dim, grp.name
        if d == dim:
            for blocks in grp.elements:
                for ty, c in blocks:
                    if ty == cell_type:
                        c = c.reshape(-1, dim + 1).T
                        cells.append(c)
                        region.append(np.full(c.shape[1], len(names)))
            names.append(name)
        elif d == dim - 1 and name in (GATE, VENT, SYMMETRY):
            fl = [c.reshape(-1, dim).T for blocks in grp.elements for ty, c in blocks if ty == facet_type]
            if name == GATE:
                gate = np.concatenate(fl, axis=1)
            elif name == VENT:
                vent = np.concatenate(fl, axis=1)
            else:
                sym = np.concatenate(fl, axis=1)
        elif d == 0:
            probes[name] = int(grp.nodes[0])
    if not cells:
        raise ValueError(f"{src}: no {'triangles' if dim == 2 else 'tetrahedra'} in physical groups of dimension {dim}")
    if gate is None:
        raise ValueError(f"{src}: no physical group named 'gate' of dimension {dim - 1} (where the melt enters)")
    cells = np.concatenate(cells, axis=1)
    used = np.unique(cells)
    renum = np.full(xyz.shape[1], -1, dtype=np.int64)
    renum[used] = np.arange(used.size)
    pts = xyz[:dim, used]
    cells = renum[cells]
    if dim == 2:  # counter-clockwise triangles
        a, b, c = (pts[:, cells[k]] for k in range(3))
        neg = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) < 0
        cells[1:, neg] = cells[1:, neg][::-1]
    probes = {k: int(renum[v]) for k, v in probes.items() if renum[v] >= 0}
    return cavity_from_arrays(pts, cells, gate=renum[gate], vent=None if vent is None else renum[vent],
                              region=np.concatenate(region), region_names=names, probes=probes, source=src,
                              symmetry=None if sym is None else renum[sym])
