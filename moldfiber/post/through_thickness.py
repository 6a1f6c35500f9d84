"""Nodal fields of a Stokes mesh binned through the thickness at an in-plane point."""

import numpy as np

__all__ = ["through_thickness"]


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
