"""Flow-type number of Manas-Zloczower (seed eqs. 40-43).

``Mz = |D| / (|D| + |W|)`` with ``|X| = sqrt(X:X)``: 1 in planar and uniaxial
elongation, 0.5 in simple shear, 0 in rigid rotation. Where ``L = 0`` there is
no flow and Mz is defined as 0.5 (the shear branch of the flow-dependent
model); its rate is zero there whatever the branch.

References
----------
Manas-Zloczower, Cheng, "Analysis of mixing efficiency in polymer processing
equipment", Macromol. Symp. 112 (1996) 77-84.
Seed paper: J. Compos. Sci. 2020, 4, 96, doi:10.3390/jcs4030096, eqs. 40-43.
"""

import numpy as np

from moldfiber.jit import jit, pjit, prange


@jit
def mz_point(L, clip):
    """Mz of one 3x3 velocity gradient ``L`` (1/s); clipped below at 0.5 if ``clip``."""
    dd = 0.0
    ww = 0.0
    for i in range(3):
        for j in range(3):
            d = 0.5 * (L[i, j] + L[j, i])
            w = 0.5 * (L[i, j] - L[j, i])
            dd += d * d
            ww += w * w
    nd = np.sqrt(dd)
    nw = np.sqrt(ww)
    s = nd + nw
    if s <= 0.0:
        return 0.5
    mz = nd / s
    if clip and mz < 0.5:
        return 0.5
    return mz


@pjit
def _mz_field(L, clip, out):
    for n in prange(L.shape[0]):
        out[n] = mz_point(L[n], clip)


def manas_zloczower(L, *, clip=False, check=True):
    """Flow-type number of every velocity gradient in a field.

    Parameters
    ----------
    L : array_like, shape (..., 3, 3)
        Velocity gradients, ``L[..., i, j] = du_i/dx_j`` in 1/s.
    clip : bool
        Clip below at 0.5, as the flow-dependent model does (seed eq. 44).
    check : bool
        Reject NaN and inf (the fill loop, whose L is finite by construction, skips the
        scan: 20 ms a step on the 52k-node plate).

    Returns
    -------
    ndarray, shape (...)
        Mz in [0, 1] (in [0.5, 1] when clipped); 0.5 where L = 0.
    """
    L = np.asarray(L, dtype=float)
    if L.shape[-2:] != (3, 3):
        raise ValueError(f"velocity gradient L must have shape (..., 3, 3), got {L.shape}")
    if check and not np.all(np.isfinite(L)):
        raise ValueError("velocity gradient L contains NaN or inf")
    flat = np.ascontiguousarray(L.reshape(-1, 3, 3))
    out = np.empty(flat.shape[0])
    _mz_field(flat, bool(clip), out)
    return out.reshape(L.shape[:-2])


def manas_zloczower_numpy(L, *, clip=False):
    """Plain numpy twin of :func:`manas_zloczower` (for tests)."""
    L = np.asarray(L, dtype=float)
    D = 0.5 * (L + np.swapaxes(L, -1, -2))
    W = 0.5 * (L - np.swapaxes(L, -1, -2))
    nd = np.sqrt(np.einsum("...ij,...ij->...", D, D))
    nw = np.sqrt(np.einsum("...ij,...ij->...", W, W))
    s = nd + nw
    mz = np.where(s > 0, nd / np.where(s > 0, s, 1.0), 0.5)
    return np.maximum(mz, 0.5) if clip else mz
