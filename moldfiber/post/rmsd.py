"""Eigenvalue RMSD between simulated and measured through-thickness orientation profiles.

:func:`eigenvalue_rmsd` compares two profiles, :func:`compare_results` a
run's ``profile_<position>.csv`` files with a reference (see
:mod:`moldfiber.io.reference` for the file format).

Reference: Sharma et al., J. Compos. Sci. 2020, 4, 96, doi:10.3390/jcs4030096, section 5.
"""

import logging
from pathlib import Path

import numpy as np

from moldfiber.io.reference import read_orientation_profile, read_reference
from moldfiber.io.run_files import require_complete

logger = logging.getLogger(__name__)

__all__ = ["eigenvalue_rmsd", "component_rmsd", "points_in_range", "compare_results"]

_RANGE_TOL = 1e-9


def _matched(sim, ref):
    """Reference rows inside the simulated z/h range and the simulated eigenvalues interpolated there."""
    zs = sim.z_over_h
    inside = (ref.z_over_h >= zs[0] - _RANGE_TOL) & (ref.z_over_h <= zs[-1] + _RANGE_TOL)
    z = ref.z_over_h[inside]
    lam_sim = np.stack([np.interp(z, zs, sim.eigenvalues[:, k]) for k in range(3)], axis=1)
    return lam_sim, ref.eigenvalues[inside]


def points_in_range(sim, ref) -> int:
    """Number of reference positions inside the z/h range of the simulated profile."""
    return len(_matched(sim, ref)[1])


def eigenvalue_rmsd(sim, ref) -> float:
    """Root mean squared deviation between simulated and reference eigenvalues through the thickness.

    The seed (section 5) compares "the eigenvalues of the fiber orientation
    tensor obtained from the µCT scans and the eigenvalues of the final fiber
    orientation tensor from simulation" rather than the diagonal entries
    ``A_ii``, because the µCT and simulation axes do not coincide; it does not
    say how points and eigenvalues are pooled. Here the simulated eigenvalues
    (descending) are interpolated linearly in z/h onto the N reference
    positions that lie within the simulated z/h range (others are left out,
    never extrapolated), eigenvalues are paired by rank, and

    ``RMSD = sqrt( 1/(3N) * sum_i sum_k (lambda_k,sim(z_i) - lambda_k,ref(z_i))^2 )``,

    one mean over all N positions and all three eigenvalues. Being built from
    eigenvalues, it is unchanged by any rotation of either tensor field.

    Parameters
    ----------
    sim, ref : moldfiber.io.reference.OrientationProfile
        Simulated and reference profiles (z/h ascending, eigenvalues descending).

    Returns
    -------
    float
        The RMSD (-, eigenvalues are dimensionless).

    Raises
    ------
    ValueError
        If no reference position lies within the simulated range.
    """
    lam_sim, lam_ref = _matched(sim, ref)
    if not len(lam_ref):
        raise ValueError(f"no position of the reference {ref.path} (z/h {ref.z_over_h[0]:g} .. "
                         f"{ref.z_over_h[-1]:g}) lies within the simulated range of {sim.path} "
                         f"(z/h {sim.z_over_h[0]:g} .. {sim.z_over_h[-1]:g})")
    return float(np.sqrt(np.mean((lam_sim - lam_ref) ** 2)))


def component_rmsd(sim, ref) -> float:
    """RMSD of ``a11, a22, a33`` pooled like :func:`eigenvalue_rmsd` (simulated components linear in z/h
    on the reference positions inside the simulated range): where the axes of the simulation and the
    measurement coincide."""
    zs = sim.z_over_h
    inside = (ref.z_over_h >= zs[0] - _RANGE_TOL) & (ref.z_over_h <= zs[-1] + _RANGE_TOL)
    z = ref.z_over_h[inside]
    a_sim = np.stack([np.interp(z, zs, sim.components[:, k]) for k in range(3)], axis=1)
    return float(np.sqrt(np.mean((a_sim - ref.components[inside, :3]) ** 2)))


def _reference(reference):
    return reference if isinstance(reference, dict) else read_reference(reference)


def compare_results(result_dir, reference) -> dict:
    """Eigenvalue RMSD of a run's profiles against a reference, per position and averaged.

    Parameters
    ----------
    result_dir : str or Path
        A run's output folder with ``profile_<position>.csv`` files.
    reference : str, Path or dict
        A reference file or folder (:func:`moldfiber.io.reference.read_reference`)
        or its already-read dict position -> profile.

    Returns
    -------
    dict
        Position -> RMSD (:func:`eigenvalue_rmsd`) in reference order, and
        ``"mean"``: the arithmetic mean over positions, as the seed's
        "averaged" rows (Table 8: MRD in the housing, 0.14, 0.06, 0.04 ->
        0.08, the arithmetic mean; an RMS over positions would give 0.09).

    Raises
    ------
    ValueError
        If the folder's run did not end ``complete`` (``run.json``, :mod:`moldfiber.io.run_files`), or a
        position's profile is at a probe the melt never reached (``# filled: false``).
    """
    result_dir = Path(result_dir)
    if not result_dir.is_dir():
        raise FileNotFoundError(f"result folder {result_dir} does not exist")
    require_complete(result_dir)
    refs = _reference(reference)
    if "mean" in refs:
        raise ValueError("a reference position may not be called 'mean' (the key of the average)")
    out = {}
    for pos, ref in refs.items():
        f = result_dir / f"profile_{pos}.csv"
        if not f.is_file():
            have = sorted(p.name for p in result_dir.glob("profile_*.csv"))
            raise ValueError(f"reference position {pos!r} ({ref.path}) has no simulated profile {f}; the run has "
                             f"{', '.join(have) if have else 'no profile_<probe>.csv files'}")
        sim = read_orientation_profile(f)
        if not sim.filled:
            raise ValueError(f"simulated profile {f} is at a probe the melt never reached ('# filled: false', a "
                             f"short shot): it holds the initial orientation, not a result; leave position "
                             f"{pos!r} out of the reference or fill the part")
        n, n_ref = points_in_range(sim, ref), len(ref.z_over_h)
        if n < n_ref:
            logger.info("%s: %d of %d reference positions lie outside the simulated z/h range and are left out",
                        pos, n_ref - n, n_ref)
        out[pos] = eigenvalue_rmsd(sim, ref)
    out["mean"] = float(np.mean(list(out.values())))
    return out
