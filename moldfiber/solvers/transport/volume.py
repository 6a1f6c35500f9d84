"""Orientation transport on a Stokes fill, and its output (VTK, profiles through the thickness).

In 3D, :class:`VolumeOrientation` runs the tetrahedral SUPG of
:mod:`moldfiber.solvers.transport.tet` (explicit, Strang-split kinetics). On an x-z section the nodes are the material points of the whole thickness:
the section is one "layer" of the Hele-Shaw transport's P1 SUPG
(:class:`moldfiber.solvers.transport.orientation.OrientationTransport`) in the x-z
plane, advected with ``(u_x, u_z)`` and driven by the full 3x3 gradient with
the flow-dependent source; the fountain flow carries the front's orientation
to the walls (the skin).
"""

import time
from pathlib import Path

import numpy as np

from moldfiber.io.vtk import write_unstructured
from moldfiber.solvers.transport.orientation import OrientationTransport
from moldfiber.solvers.transport.tet import TetTransport

__all__ = ["SectionOrientation", "VolumeOrientation", "make_orientation", "write_stokes_vtu", "through_thickness"]


class VolumeOrientation:
    """Fill-step callback transporting A (N, 3, 3) on a 3D Stokes mesh (:class:`TetTransport`)."""

    def __init__(self, cav, *, model="flow_dependent", closure="ibof", params=None, inlet=None, settings=None,
                 then=None):
        self.cav = cav
        kw = {k: v for k, v in (settings or {}).items() if k in ("cfl", "rtol", "atol")}
        self.tr = TetTransport(cav.mesh.p, cav.mesh.t, model=model, closure=closure, params=params, inlet=inlet,
                               **kw)
        self.gate = cav.gate_nodes()
        self.then = then
        self.time_s = 0.0

    @property
    def A(self):
        return self.tr.A

    def stats(self):
        return {"advection_substeps": self.tr.substeps, "projections": self.tr.projections}

    def __call__(self, s):
        t0 = time.perf_counter()
        self.tr.step(s.dt, s.u[:, 0], s.L[:, 0], s.filled, gate=self.gate)
        self.time_s += time.perf_counter() - t0
        if self.then is not None:
            self.then(s)


def make_orientation(cav, **kw):
    """The orientation callback of a cavity: :class:`SectionOrientation` (2D) or :class:`VolumeOrientation` (3D)."""
    return (SectionOrientation if cav.dim == 2 else VolumeOrientation)(cav, **kw)


class SectionOrientation:
    """Fill-step callback transporting A (N, 3, 3) on a 2D section.

    Parameters
    ----------
    cav : StokesCavity (2D)
    model, closure, params, inlet : orientation model, closure, parameters, inlet tensor (3, 3).
    settings : dict, optional
        Keywords of :class:`OrientationTransport` (``coupling``, ``tol``, ...).
    then : callable, optional
        Next callback in the chain.
    """

    def __init__(self, cav, *, model="flow_dependent", closure="ibof", params=None, inlet=None, settings=None,
                 then=None):
        if cav.dim != 2:
            raise ValueError(f"{cav.source}: SectionOrientation needs a 2D section; use VolumeOrientation in 3D")
        self.cav = cav
        self.tr = OrientationTransport(cav.mesh.p, cav.mesh.t, 1, model=model, closure=closure,
                                       params=params or {}, inlet=inlet, settings=settings)
        self.gate = cav.gate_nodes()
        self.ax = list(cav.axes)
        self.then = then
        self.time_s = 0.0
        self.last = None

    def stats(self):
        return self.tr.stats.as_dict()

    @property
    def A(self):
        """Orientation per node (N, 3, 3)."""
        return self.tr.A[:, 0]

    def __call__(self, s):
        t0 = time.perf_counter()
        self.tr.step(s.dt, s.u[:, :, self.ax], s.L, s.filled, gate=self.gate, potential=s.pressure)
        self.time_s += time.perf_counter() - t0
        self.last = s
        if self.then is not None:
            self.then(s)


def write_stokes_vtu(path, cav, **point_data):
    """Write a Stokes mesh (section as x, 0, z; or tetrahedra) with nodal fields to ``path`` (.vtu).

    Tensors (n, 3, 3) are written as 9 components; vectors (n, 3) as they are.
    """
    n = cav.n_nodes
    pts = np.zeros((n, 3))
    pts[:, list(cav.axes)] = cav.mesh.p.T
    pd = {}
    for k, v in point_data.items():
        v = np.asarray(v, dtype=float)
        pd[k] = v.reshape(n, -1) if v.ndim > 1 else v
    kind = "triangle" if cav.dim == 2 else "tetra"
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_unstructured(path, pts, [(kind, cav.mesh.t.T.astype(np.int64))], point_data=pd)


def through_thickness(cav, values, x0, *, half_width, bins=10, thickness=None):
    """Bin a nodal field over the thickness (the last mesh coordinate, z) at an in-plane point.

    ``x0``: x (m) on a section, or (x, y) in 3D. Nodes within ``half_width`` (m) of it in
    every in-plane coordinate and with z in ``[-h/2, h/2]`` about the middle of the
    gap there (``thickness`` h, m; default the range of z there) are grouped into
    ``bins`` equal z bins.

    Returns
    -------
    z_over_h : (bins,) bin centres / h; mean : (bins, ...) the bin means (NaN in empty bins).
    """
    P = cav.mesh.p
    z = P[-1]
    x0 = np.atleast_1d(np.asarray(x0, dtype=float))
    sel = np.all(np.abs(P[:x0.size] - x0[:, None]) < half_width, axis=0)
    if not np.any(sel):
        raise ValueError(f"{cav.source}: no mesh node within {half_width} m of {x0.tolist()}")
    if thickness is None:
        lo, hi = z[sel].min(), z[sel].max()
    else:
        mid = 0.5 * (z[sel].min() + z[sel].max())
        lo, hi = mid - 0.5 * thickness, mid + 0.5 * thickness
    sel &= (z >= lo) & (z <= hi)
    edges = np.linspace(lo, hi, bins + 1)
    k = np.clip(np.searchsorted(edges, z[sel], side="right") - 1, 0, bins - 1)
    v = np.asarray(values)[sel]
    out = np.full((bins,) + v.shape[1:], np.nan)
    for b in range(bins):
        if np.any(k == b):
            out[b] = np.nanmean(v[k == b], axis=0)
    return (0.5 * (edges[:-1] + edges[1:]) - 0.5 * (lo + hi)) / (hi - lo), out
