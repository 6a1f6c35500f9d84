"""A Stokes mesh (x-z section or tetrahedra) with nodal fields as a ``.vtu`` file."""

from pathlib import Path

import numpy as np

from moldfiber.io.vtk import write_unstructured

__all__ = ["write_stokes_vtu", "stokes_frame"]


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


def stokes_frame(cav):
    """The frame function of a Stokes fill (:class:`moldfiber.io.fill_output.FrameWriter`).

    Point fields ``fill_fraction``, ``fill_time`` (s, -1 before filling), ``pressure`` (Pa),
    ``velocity`` (m/s), ``mz``; ``fill`` replaces the step's fill fraction, other keywords are
    extra point fields.
    """

    def write(path, s, fill_time, *, fill=None, **extra):
        write_stokes_vtu(path, cav, fill_fraction=s.fill if fill is None else fill, fill_time=fill_time,
                         pressure=s.pressure, velocity=s.u[:, 0], mz=s.mz[:, 0], **extra)

    return write
