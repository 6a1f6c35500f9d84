"""VTK output for ParaView: one ``.vtu`` per frame (meshio) and a ``.pvd`` time series."""

from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

__all__ = ["write_vtu", "PvdSeries"]


def write_vtu(path, points, triangles, *, point_data=None, cell_data=None):
    """Write one triangle mesh with fields as a binary ``.vtu`` file.

    Parameters
    ----------
    path : str or Path
    points : ndarray, shape (n, 2) or (n, 3)
        Node coordinates, m.
    triangles : ndarray of int, shape (ne, 3)
    point_data, cell_data : dict of str -> ndarray
        Nodal fields ``(n,)`` or ``(n, c)``; per-triangle fields ``(ne,)`` or ``(ne, c)``.
        Stored as float32 (ample for viewing).
    """
    pts = np.asarray(points, dtype=float)
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    pd = {k: np.asarray(v, dtype=np.float32) for k, v in (point_data or {}).items()}
    cd = {k: [np.asarray(v, dtype=np.float32)] for k, v in (cell_data or {}).items()}
    mesh = meshio.Mesh(pts, [("triangle", np.asarray(triangles, dtype=np.int64))], point_data=pd, cell_data=cd)
    mesh.write(str(path), file_format="vtu")


class PvdSeries:
    """Collect ``.vtu`` frames and write the ``.pvd`` collection that ParaView opens as a time series.

    Parameters
    ----------
    path : str or Path
        The ``.pvd`` file; frames go beside it as ``<stem>_NNNN.vtu``.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.frames = []

    def add(self, time, points, triangles, **fields):
        """Write frame at ``time`` (s); keyword arguments as in :func:`write_vtu`. Returns its path."""
        name = f"{self.path.stem}_{len(self.frames):04d}.vtu"
        write_vtu(self.path.parent / name, points, triangles, **fields)
        self.frames.append((float(time), name))
        self.write()
        return self.path.parent / name

    def write(self):
        """(Re)write the ``.pvd`` index of the frames written so far."""
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
        lines += [f'    <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(f)}/>' for t, f in self.frames]
        lines += ["  </Collection>", "</VTKFile>", ""]
        self.path.write_text("\n".join(lines))
