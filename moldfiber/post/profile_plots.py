"""Through-thickness profiles of a Stokes run as PNG (object-oriented matplotlib)."""

import numpy as np

from moldfiber.io.run_files import atomic_target

__all__ = ["plot_profile"]


def plot_profile(path, z, series, *, xlabel, title):
    """Plot each ``series`` (label -> values at ``z``, z/h) against z/h into ``path``; return ``path``.

    Bins without a node (NaN) are left out.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.5, 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for label, v in series.items():
        ok = np.isfinite(v)
        ax.plot(np.asarray(v)[ok], np.asarray(z)[ok], "o-", ms=3, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("z / h")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_target(path) as tmp:
        fig.savefig(tmp, dpi=120)
    return path
