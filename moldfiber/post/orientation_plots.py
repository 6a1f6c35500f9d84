"""Midplane maps of the final orientation: how aligned (lambda1 - lambda2) and along what.

Weld lines show as narrow streaks of changed alignment behind holes and where
fronts meet; the shell/core structure as the difference between a layer near
the wall and the core layer.
"""

import numpy as np

from moldfiber.io.run_files import atomic_target
from moldfiber.physics.tensors import eigh_sym

__all__ = ["plot_orientation_map"]


def plot_orientation_map(path, points, triangles, A, zeta, *, layers=None, title="", weld=None):
    """Write a PNG with, per chosen layer, ``lambda1 - lambda2`` and the principal direction.

    Parameters
    ----------
    path : str or Path
    points : (N, 2) m; triangles : (E, 3)
    A : (N, K, 3, 3) orientation tensor
    zeta : (K,) layer centres z/b in (-1, 1)
    layers : layer indices to show (default: the core, half-way, and next to the upper wall)
    weld : (N,) bool, weld-line nodes, marked in red (:func:`moldfiber.post.weld.weld_lines`)
    """
    from matplotlib.figure import Figure
    from matplotlib.tri import Triangulation

    zeta = np.asarray(zeta)
    K = zeta.size
    if layers is None:
        upper = np.flatnonzero(zeta >= 0)
        layers = sorted({int(upper[0]), int(upper[len(upper) // 2]), int(upper[-1])})
    tri = Triangulation(points[:, 0] * 1e3, points[:, 1] * 1e3, triangles)
    fig = Figure(figsize=(5.2 * len(layers), 4.4))
    step = max(1, len(points) // 900)
    for n, k in enumerate(layers):
        ax = fig.add_subplot(1, len(layers), n + 1)
        lam, vec = eigh_sym(A[:, k])     # descending
        c = ax.tripcolor(tri, lam[:, 0] - lam[:, 1], shading="gouraud", cmap="viridis", vmin=0.0, vmax=1.0)
        d = vec[::step, :2, 0]
        ax.quiver(tri.x[::step], tri.y[::step], d[:, 0], d[:, 1], headwidth=0, headlength=0,
                  headaxislength=0, pivot="mid", scale=45, width=0.0015, color="w")
        if weld is not None and np.any(weld):
            ax.plot(tri.x[weld], tri.y[weld], "o", ms=1.5, color="r", label="weld line")
            ax.legend(loc="upper right", fontsize=7, markerscale=3)
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_title(f"layer {k}, z/h = {0.5 * zeta[k]:+.2f}")
        fig.colorbar(c, ax=ax, shrink=0.8, label="lambda1 - lambda2 (white: principal direction)")
    if title:
        fig.suptitle(title)
    with atomic_target(path) as tmp:
        fig.savefig(tmp, dpi=90, bbox_inches="tight")
    return path
