"""A(t) curves to fit: a generic container, a CSV reader and the public DFS shear data.

A curve is what any virtual or real test produces: the velocity gradient it
ran at (constant, ``L[i, j] = du_i/dx_j``, 1/s), the initial tensor and A at
a list of times. DEM output, experiments and the direct fiber simulations
of Meyer et al. (2020) all enter the fit this way.

CSV layout (comma or whitespace separated, ``#`` comments, an optional
header line): time in s, then either the 9 components
``A11 A12 A13 A21 A22 A23 A31 A32 A33`` or the 6 ``A11 A22 A33 A12 A13 A23``.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from moldfiber.physics.kinetics import check_velocity_gradient
from moldfiber.physics.tensors import FILE_ORDER, unpack_sym
from moldfiber.physics.realizability import check_orientation_tensor

__all__ = ["Curve", "make_curve", "read_curve_csv", "load_meyer2020", "zhang_aspect_ratio",
           "shape_factor_of", "SHEAR_YX", "MEYER2020_XI"]



@dataclass(frozen=True, kw_only=True)
class Curve:
    """One A(t) curve.

    ``times`` (nt,) s, increasing, >= 0; ``A`` (nt, 3, 3); ``L`` (3, 3) constant
    velocity gradient in 1/s; ``A0`` (3, 3) the tensor at t = 0; ``name`` a label.
    """

    times: np.ndarray
    A: np.ndarray
    L: np.ndarray
    A0: np.ndarray
    name: str = "curve"


def _tensors(values, where):
    v = np.asarray(values, dtype=float)
    if v.ndim == 3 and v.shape[1:] == (3, 3):
        return v
    if v.ndim == 2 and v.shape[1] == 9:
        return v.reshape(-1, 3, 3)
    if v.ndim == 2 and v.shape[1] == 6:
        return unpack_sym(v, FILE_ORDER)
    raise ValueError(f"{where}: A must have shape (nt, 3, 3), (nt, 9) or (nt, 6), got {v.shape}")


def make_curve(times, A, L, A0=None, name="curve") -> Curve:
    """Validated :class:`Curve`; ``A`` as (nt, 3, 3), (nt, 9) or (nt, 6) (A11 A22 A33 A12 A13 A23).

    ``A0`` defaults to ``A[0]``, which then needs ``times[0] == 0``.
    """
    where = f"curve {name!r}"
    t = np.asarray(times, dtype=float)
    A = _tensors(A, where)
    if t.ndim != 1 or t.size != A.shape[0] or t.size == 0:
        raise ValueError(f"{where}: times must be 1-D with one entry per row of A, got {t.shape} and {A.shape[0]} rows")
    if not np.all(np.isfinite(t)) or t[0] < 0 or np.any(np.diff(t) <= 0):
        raise ValueError(f"{where}: times must be finite, >= 0 s and strictly increasing")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{where}: A contains NaN or inf")
    L = check_velocity_gradient(L, name=f"L of {where}")
    if L.shape != (3, 3):
        raise ValueError(f"{where}: L must be one constant (3, 3) velocity gradient, got {L.shape}")
    if A0 is None:
        if t[0] != 0.0:
            raise ValueError(f"{where}: the first time is {t[0]:g} s, not 0: give A0")
        A0 = A[0]
    A0 = check_orientation_tensor(np.asarray(A0, dtype=float), name=f"A0 of {where}")
    return Curve(times=t, A=A, L=L.copy(), A0=A0.copy(), name=str(name))


def read_curve_csv(path, L, A0=None, name=None) -> Curve:
    """Read a curve from CSV (time, then 9 or 6 components; see the module docstring)."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"curve file {path} does not exist")
    text = path.read_text().splitlines()
    rows = [ln for ln in text if ln.strip() and not ln.lstrip().startswith("#")]
    delim = "," if rows and "," in rows[0] else None
    try:
        float((rows[0].split(delim) if rows else ["x"])[0])
        skip = 0
    except ValueError:  # a header line
        skip = 1
    try:
        data = np.loadtxt(rows[skip:], delimiter=delim, ndmin=2)
    except ValueError as exc:
        raise ValueError(f"curve file {path}: not a numeric table ({exc})") from None
    if data.shape[0] == 0 or data.shape[1] not in (7, 10):
        raise ValueError(f"curve file {path}: expected 10 columns (t, A11 A12 A13 A21 A22 A23 A31 A32 A33) or "
                         f"7 columns (t, A11 A22 A33 A12 A13 A23), got {data.shape[1] if data.size else 0}")
    try:
        return make_curve(data[:, 0], data[:, 1:], L, A0=A0, name=name or path.stem)
    except ValueError as exc:
        raise ValueError(f"curve file {path}: {exc}") from None


def zhang_aspect_ratio(r):
    """Equivalent ellipsoid aspect ratio of a bead-chain / cylinder of aspect ratio ``r``.

    Reference: Zhang, Smith, Jack, Montgomery-Smith, J. Manuf. Sci. Eng. 133 (2011)
    051002, doi:10.1115/1.4004831 (the cubic fit used by Meyer et al. 2020).
    """
    return 0.000035 * r ** 3 - 0.00467 * r ** 2 + 0.764 * r + 0.404


def shape_factor_of(r):
    """Shape factor ``xi = (r^2 - 1)/(r^2 + 1)`` of an (equivalent) aspect ratio."""
    return (r * r - 1.0) / (r * r + 1.0)


#: velocity gradient of the DFS data: L[1, 0] = G = 1/s (flow in y, gradient in x)
SHEAR_YX = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
#: shape factor of the DFS fibers: Zhang's equivalent aspect ratio of r_p = 4.431135 (xi = 0.8639)
MEYER2020_XI = shape_factor_of(zhang_aspect_ratio(4.431135))


def load_meyer2020(volfrac, root) -> list:
    """The seed curves of one volume fraction (1, 10 or 30 %) of the public DFS shear data.

    ``root`` is the data folder (``dfs_shear_meyer2020``, holding ``volfrac1``,
    ``volfrac10``, ``volfrac30``); the caller knows where it lies.

    Meyer et al., J. Compos. Sci. 4 (2020) 77, doi:10.3390/jcs4020077 (data from
    the fiberoripy repository, MIT). Time in s with G = 1/s, flow ``SHEAR_YX``.
    The authors' published CI used ``G = sqrt(D:D)`` in the diffusion term (the
    fiberoripy ``rsc_ode`` of 2020); moldfiber's ``sqrt(2 D:D)`` is sqrt(2) larger
    in shear, so their CI is CI / sqrt(2) here.
    """
    folder = Path(root) / f"volfrac{int(volfrac)}"
    if not folder.is_dir():
        raise ValueError(f"DFS data folder {folder} does not exist (root: the dfs_shear_meyer2020 folder); "
                         "valid volume fractions: 1, 10, 30")
    files = sorted(folder.glob("*/A.csv"), key=lambda p: int(p.parent.name) if p.parent.name.isdigit() else 0)
    if not files:
        raise ValueError(f"DFS data folder {folder} holds no */A.csv")
    return [read_curve_csv(f, SHEAR_YX, name=f"volfrac{int(volfrac)}/{f.parent.name}") for f in files]
