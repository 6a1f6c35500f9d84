"""Simulated against measured fiber orientation: eigenvalue RMSD and the seed's model comparison (Table 8).

:func:`eigenvalue_rmsd` compares two profiles, :func:`compare_results` a
run's ``profile_<position>.csv`` files with a reference (see
:mod:`moldfiber.io.reference` for the file format), and
:func:`model_comparison` runs one case with the five models of the seed's
Table 8 and writes ``table8.csv`` / ``table8.md``.

Reference: Sharma et al., J. Compos. Sci. 2020, 4, 96, doi:10.3390/jcs4030096, section 5.
"""

import dataclasses
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

from moldfiber.io.reference import read_orientation_profile, read_reference

logger = logging.getLogger(__name__)

__all__ = ["eigenvalue_rmsd", "points_in_range", "compare_results", "comparison_models", "model_comparison",
           "TABLE8_COLUMNS"]

#: Column labels of the seed's Table 8, in its order, with the run folder of each model.
TABLE8_COLUMNS = {"RSC": "rsc", "MRD": "mrd", "Shear": "pard_rsc_shear", "Elongation": "pard_rsc_elongation",
                  "Flow-Dependent": "flow_dependent"}
_META = ("source", "note")  # descriptive keys of a material's parameter tables, not parameters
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
    """
    result_dir = Path(result_dir)
    if not result_dir.is_dir():
        raise FileNotFoundError(f"result folder {result_dir} does not exist")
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
        n, n_ref = points_in_range(sim, ref), len(ref.z_over_h)
        if n < n_ref:
            logger.info("%s: %d of %d reference positions lie outside the simulated z/h range and are left out",
                        pos, n_ref - n, n_ref)
        out[pos] = eigenvalue_rmsd(sim, ref)
    out["mean"] = float(np.mean(list(out.values())))
    return out


def pard_rsc_params(branch: dict, *, xi=None, where="") -> tuple:
    """Registry model and parameters of pARD-RSC with a branch table ``CI, kappa`` and ``omega`` or ``D1-D3``.

    The registry's ``pard_rsc`` takes ``D = (1, omega, 1 - omega)`` scaled by
    ``CI``; ``D = (D1, D2, D3)`` with ``D2 + D3 = D1`` is that with
    ``CI D1`` and ``omega = D2 / D1``. ``D1 = D2 = D3`` (the seed's elongation
    set, D = (1, 1, 1)) makes the diffusion tensor ``CI D1 I``: pARD-RSC is then
    exactly the ``rsc`` model with ``CI D1`` and the same kappa (the packed
    kernel row is the same; ``models.pack_branch`` makes this reduction itself).

    Returns
    -------
    (str, dict)
        Model name and its parameters.
    """
    p = {k: v for k, v in branch.items() if k not in _META}
    extra = {} if xi is None else {"xi": xi}
    need = ("CI", "kappa", "omega") if "omega" in p else ("CI", "kappa", "D1", "D2", "D3")
    missing = [k for k in need if k not in p]
    if missing:
        raise ValueError(f"{where}: pARD-RSC parameters need CI, kappa and omega or D1, D2, D3; "
                         f"missing {', '.join(missing)}")
    if "omega" in p:
        return "pard_rsc", {"CI": p["CI"], "omega": p["omega"], "kappa": p["kappa"], **extra}
    ci, kappa, d1, d2, d3 = (float(p[k]) for k in need)
    if math.isclose(d1, d2) and math.isclose(d2, d3):
        return "rsc", {"CI": ci * d1, "kappa": kappa, **extra}
    if d1 > 0 and math.isclose(d2 + d3, d1):
        return "pard_rsc", {"CI": ci * d1, "omega": d2 / d1, "kappa": kappa, **extra}
    raise ValueError(f"{where}: D = ({d1:g}, {d2:g}, {d3:g}) is neither isotropic nor of the pARD form "
                     "D2 + D3 = D1 that the registry's pard_rsc takes")


def comparison_models(material) -> dict:
    """The five models of the seed's Table 8 with their parameters from a material preset.

    Parameters
    ----------
    material : str or Path
        A preset name or TOML file with ``[orientation.shear]``,
        ``[orientation.elongation]``, ``[orientation.comparison.rsc]`` and
        ``[orientation.comparison.mrd]``.

    Returns
    -------
    dict of str -> dict
        Column label (:data:`TABLE8_COLUMNS`) -> ``{"dir", "model", "params"}``.
    """
    from moldfiber.io.materials import load_material, orientation_sets

    data = load_material(material)
    where = f"material file {data['_file']}"
    ori = data.get("orientation", {})
    comp = ori.get("comparison", {})
    missing = [t for t, d in (("orientation.shear", ori), ("orientation.elongation", ori),
                              ("orientation.comparison.rsc", comp), ("orientation.comparison.mrd", comp))
               if t.rsplit(".", 1)[1] not in d]
    if missing:
        raise ValueError(f"{where}: the model comparison needs the table(s) {', '.join(f'[{t}]' for t in missing)}")
    xi = {"xi": ori["xi"]} if "xi" in ori else {}

    def params(table):
        return {**{k: v for k, v in table.items() if k not in _META}, **xi}

    shear = pard_rsc_params(ori["shear"], xi=ori.get("xi"), where=f"{where}, [orientation.shear]")
    elong = pard_rsc_params(ori["elongation"], xi=ori.get("xi"), where=f"{where}, [orientation.elongation]")
    runs = {"RSC": ("rsc", params(comp["rsc"])), "MRD": ("mrd", params(comp["mrd"])), "Shear": shear,
            "Elongation": elong, "Flow-Dependent": ("flow_dependent", orientation_sets(material))}
    return {label: {"dir": TABLE8_COLUMNS[label], "model": m, "params": p} for label, (m, p) in runs.items()}


def _material_of(case):
    preset = case.material.preset
    if preset is None:
        raise ValueError(f"case file {case.path}: the model comparison needs a [material] preset with the "
                         "model parameter tables (e.g. preset = \"pbt_gf30\")")
    if preset.endswith(".toml"):
        return str((case.path.parent / preset).resolve())
    return preset


def _write_tables(out, geometry, positions, table, decimals):
    labels = list(TABLE8_COLUMNS)
    rows = [(p, [table[m][p] for m in labels]) for p in positions] + \
           [("averaged", [table[m]["mean"] for m in labels])]
    csv = ["position," + ",".join(labels)] + [f"{p}," + ",".join(f"{v:.{decimals}f}" for v in vals)
                                              for p, vals in rows]
    (out / "table8.csv").write_text("\n".join(csv) + "\n", encoding="utf-8")
    md = [f"RMSD of the orientation-tensor eigenvalues, simulation against reference ({geometry}; layout of "
          "Sharma et al. 2020, Table 8)", "",
          "| Geometry | Position | " + " | ".join(labels) + " |", "|---|---|" + "---:|" * len(labels)]
    for k, (p, vals) in enumerate(rows):
        md.append(f"| {geometry if k == 0 else ''} | {p} | " + " | ".join(f"{v:.{decimals}f}" for v in vals) + " |")
    text = "\n".join(md) + "\n"
    (out / "table8.md").write_text(text, encoding="utf-8")
    return text


def model_comparison(case, reference, out_dir, *, runner=None, progress=False, decimals=3) -> dict:
    """Run a case with the five models of the seed's Table 8 and tabulate their RMSD against a reference.

    The models (columns): RSC and MRD with ``[orientation.comparison.rsc|mrd]``
    of the case's material, pARD-RSC with the shear parameters only, pARD-RSC
    with the elongation parameters only (:func:`pard_rsc_params`), and the
    flow-dependent model (the case's preset's sets). Each run goes to
    ``out_dir/<dir>/`` (:data:`TABLE8_COLUMNS`); then ``table8.csv``,
    ``table8.md`` and ``model_comparison.json`` are written to ``out_dir``.

    Parameters
    ----------
    case : str, Path or moldfiber.pipeline.case.Case
        The case; its ``[orientation]`` closure and inlet are kept, model and
        parameters replaced.
    reference : str, Path or dict
        Reference file/folder or dict position -> profile; its positions name
        the probes to compare.
    out_dir : str or Path
    runner : callable, optional
        ``runner(case, out_dir, progress=...)`` writing ``profile_<probe>.csv``
        files; default :func:`moldfiber.pipeline.case.run_case`.
    progress : bool
        Passed to the runner.
    decimals : int
        Decimals in the tables (the seed prints two).

    Returns
    -------
    dict
        ``table`` (label -> position -> RMSD, with ``"mean"``), ``positions``,
        ``models`` (label -> dir, model, params, wall_time_s), ``csv``, ``md``.
    """
    from moldfiber.pipeline.case import Case, OrientationConfig, load_case, run_case

    runner = run_case if runner is None else runner
    case = case if isinstance(case, Case) else load_case(case)
    refs = _reference(reference)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = case.orientation if case.orientation is not None else OrientationConfig()
    models = comparison_models(_material_of(case))
    table = {}
    for label, m in models.items():
        run = dataclasses.replace(case, orientation=dataclasses.replace(base, model=m["model"], params=m["params"]))
        logger.info("model comparison: %s (%s, %s)", label, m["model"], m["params"])
        t0 = time.perf_counter()
        runner(run, out / m["dir"], progress=progress)
        m["wall_time_s"] = time.perf_counter() - t0
        table[label] = compare_results(out / m["dir"], refs)
    text = _write_tables(out, Path(case.path).stem, list(refs), table, decimals)
    result = {"case": str(case.path), "table": table, "positions": list(refs), "models": models,
              "csv": str(out / "table8.csv"), "md": str(out / "table8.md"), "text": text}
    (out / "model_comparison.json").write_text(json.dumps(result, indent=1, default=str), encoding="utf-8")
    return result
