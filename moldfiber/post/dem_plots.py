"""Outputs of a virtual test: A(t) CSV (whole RVE and by layers), plots, VTK fibers."""

import csv
from pathlib import Path

import numpy as np

from moldfiber.physics.tensors import FILE_NAMES as COMPONENTS
from moldfiber.physics.tensors import FILE_ORDER as _IDX


def write_orientation_csv(path, result):
    """CSV with time (s), strain (-), the six components of A and the smallest gap (m)."""
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "strain", *COMPONENTS, "min_gap"])
        for k in range(len(result.t)):
            w.writerow([f"{result.t[k]:.9g}", f"{result.strain[k]:.9g}",
                        *(f"{result.A[k][i, j]:.9g}" for i, j in _IDX), f"{result.min_gap[k]:.6g}"])
    return path


def write_layers_csv(path, result):
    """CSV of A by layers in y: time, strain, layer index (0 = lowest y), six components."""
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "strain", "layer", *COMPONENTS])
        for k in range(len(result.t)):
            for m in range(result.A_layers.shape[1]):
                w.writerow([f"{result.t[k]:.9g}", f"{result.strain[k]:.9g}", m,
                            *(f"{result.A_layers[k, m][i, j]:.9g}" for i, j in _IDX)])
    return path


def read_orientation_csv(path):
    """(header, array) of a CSV written by :func:`write_orientation_csv`."""
    with Path(path).open() as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], float)


def plot_orientation(path, result, title=""):
    """PNG: A11, A22, A33 over strain (whole RVE), and the final A_ii over the layers (seed Fig. 5)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4))
    FigureCanvasAgg(fig)
    ax = fig.subplots(1, 2)
    for c, (i, j) in zip(COMPONENTS[:3], _IDX[:3]):
        ax[0].plot(result.strain, result.A[:, i, j], label=c)
    ax[0].set_xlabel("strain (-)")
    ax[0].set_ylabel("A_ii (-)")
    ax[0].set_ylim(0, 1)
    ax[0].legend()
    ax[0].set_title(title or "whole RVE")
    nl = result.A_layers.shape[1]
    ypos = (np.arange(nl) + 0.5) / nl
    for c, (i, j) in zip(COMPONENTS[:3], _IDX[:3]):
        ax[1].plot(result.A_layers[-1, :, i, j], ypos, "o-", label=c)
    ax[1].set_xlabel("A_ii at the end (-)")
    ax[1].set_ylabel("normalised thickness position y (-)")
    ax[1].set_xlim(0, 1)
    ax[1].legend()
    ax[1].set_title(f"{nl} layers through the thickness")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)


def write_fibers_vtk(path, x, p, length):
    """Fibers as VTK line cells (``.vtu``) with the direction and fiber id as cell data."""
    import meshio

    hl = 0.5 * length
    pts = np.concatenate([x - hl * p, x + hl * p])
    n = len(x)
    lines = np.stack([np.arange(n), np.arange(n) + n], axis=1)
    mesh = meshio.Mesh(pts, [("line", lines)],
                       cell_data={"direction": [np.asarray(p, float)], "fiber": [np.arange(n)]})
    mesh.write(str(path))
    return Path(path)


def write_pvd(path, entries):
    """A ParaView collection (``.pvd``) of (time, file name) entries."""
    body = "\n".join(f'    <DataSet timestep="{t:.9g}" file="{Path(f).name}"/>' for t, f in entries)
    Path(path).write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                          f"  <Collection>\n{body}\n  </Collection>\n</VTKFile>\n")
    return Path(path)
