"""The one summary of a case run, written as ``summary.json``, and its console digest.

Every solver fills the same top-level keys (SI units): ``solver``, ``case``,
``mesh``, ``viscosity_law``, ``fill_time_s`` (None for a short shot),
``time_s`` and ``gate_pressure_Pa`` (one entry per step), ``max_pressure_Pa``,
``filled_fraction``, ``short_shot``, ``n_nodes``, ``n_elements``, ``n_layers``
(gap-wise layers; None for a solver that resolves the thickness with its
mesh), ``n_steps``, ``n_solves`` (flow solves), ``max_mass_error``
(relative), ``probes``, ``orientation`` (a table, or a string saying why it was
not computed), ``vtk`` (the fill series), ``wall_time_s`` and ``time_split_s``
(``flow``, ``kinematics``, ``orientation``, ``total`` and what else the
solver measures, s), ``warnings`` (results outside a plausible range), ``status``
(``complete``). A solver's own results sit in named sub-tables:
``hele_shaw`` (``flow_rate_m3s`` per step, ``unfilled_regions``,
``solve_time_s``, ``kinematics_time_s``), ``stokes`` (``flow_rate`` and its
unit, ``unknowns``, ``linear_iterations``, ``max_linear_residual``,
``final_vtu``), ``weld_lines``, ``thermal``, ``packing``.
"""

import dataclasses
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from moldfiber.io.jsonable import to_jsonable
from moldfiber.io.run_files import atomic_write_text

__all__ = ["Summary", "digest", "plausibility_warnings", "PLAUSIBLE_FILL_TIME_S", "MIN_GATE_PRESSURE_PA"]

logger = logging.getLogger(__name__)

#: Fill times (s) of a plausible injection: outside them the settings are probably off by units.
PLAUSIBLE_FILL_TIME_S = (1e-3, 1e3)
#: Lowest plausible gate pressure (Pa) of a fill.
MIN_GATE_PRESSURE_PA = 1.0


@dataclass(kw_only=True)
class Summary:
    """The result of a case run: the keys every solver fills, and its named sub-tables (``extras``)."""

    #: Solver by name (``[numerics] solver``).
    solver: str
    #: The case file.
    case: str
    #: The mesh source.
    mesh: str
    #: Name of the viscosity law.
    viscosity_law: str
    #: Time (s) at which the cavity filled; None for a short shot.
    fill_time_s: float | None
    #: Time (s) at the start of each step.
    time_s: list
    #: Gate pressure (Pa) of each step.
    gate_pressure_Pa: list
    #: Largest gate pressure (Pa).
    max_pressure_Pa: float
    #: Filled share (-) of the cavity volume at the end.
    filled_fraction: float
    #: The melt did not fill the cavity.
    short_shot: bool
    #: Mesh nodes.
    n_nodes: int
    #: Mesh elements.
    n_elements: int
    #: Gap-wise layers; None where the mesh resolves the thickness.
    n_layers: int | None
    #: Time steps.
    n_steps: int
    #: Flow (pressure or Stokes) solves.
    n_solves: int
    #: Largest relative mass error (-) of a step.
    max_mass_error: float
    #: Probe name -> what was sampled there.
    probes: dict
    #: Orientation results, or why none were computed.
    orientation: dict | str
    #: The fill's VTK series (``.pvd``).
    vtk: str
    #: Wall time (s) of the whole run.
    wall_time_s: float = 0.0
    #: Wall time (s) per stage.
    time_split_s: dict = field(default_factory=dict)
    #: Named sub-tables: solver-specific results (``hele_shaw``, ``stokes``, ``weld_lines``, ...).
    extras: dict = field(default_factory=dict)
    #: Results outside a physically plausible range (:func:`plausibility_warnings`), one line each.
    warnings: list = field(default_factory=list)
    #: ``complete`` in the summary of a finished run; a run folder's ``summary.json`` says ``running``
    #: while the run goes on (and after it was killed) and ``failed`` (with ``error``) after an error.
    status: str = "complete"

    def to_dict(self) -> dict:
        """The ``summary.json`` mapping: the common keys, then the sub-tables."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "extras"}
        clash = set(self.extras) & set(d)
        if clash:
            raise ValueError(f"summary sub-table(s) {sorted(clash)} clash with common keys")
        d.update(self.extras)
        return d

    def write(self, out) -> dict:
        """Write ``out/summary.json``; return its mapping."""
        d = self.to_dict()
        atomic_write_text(Path(out) / "summary.json", json.dumps(to_jsonable(d), indent=1))
        return d


def plausibility_warnings(summary, *, max_pressure=float("inf")) -> list:
    """Warnings (one line each) where a run's results leave a physically plausible range: the largest
    gate pressure above the machine limit ``max_pressure`` (Pa) or below :data:`MIN_GATE_PRESSURE_PA`,
    a fill time outside :data:`PLAUSIBLE_FILL_TIME_S`. Each is also logged."""
    out = []
    p = summary.max_pressure_Pa
    if p is not None and np.isfinite(max_pressure) and p > max_pressure * (1 + 1e-9):
        out.append(f"gate pressure {p:.4g} Pa above the machine limit max_pressure = {max_pressure:.4g} Pa")
    if p is not None and not p >= MIN_GATE_PRESSURE_PA:
        out.append(f"gate pressure {p:.4g} Pa below {MIN_GATE_PRESSURE_PA:g} Pa: check the viscosity and the "
                   "melt temperature (K)")
    t, (lo, hi) = summary.fill_time_s, PLAUSIBLE_FILL_TIME_S
    if t is not None and not lo <= t <= hi:
        out.append(f"fill time {t:.4g} s outside {lo:g} .. {hi:g} s: check the flow rate (m^3/s) and the "
                   "part's size (m)")
    for w in out:
        logger.warning("%s: %s", summary.case, w)
    return out


def digest(s, out) -> str:
    """A few console lines of a run's summary mapping (everything else is in ``summary.json``)."""
    fill = "short shot" if s["short_shot"] else f"filled in {s['fill_time_s']:.4g} s"
    size = f"{s['n_nodes']} nodes" + (f" x {s['n_layers']} layers" if s.get("n_layers") else "")
    st = s.get("stokes")
    if st is not None:
        size += f", {st['unknowns']} unknowns"
    lines = [f"{s['solver']}: {fill} ({100 * s['filled_fraction']:.1f} %), max gate pressure "
             f"{s['max_pressure_Pa'] / 1e6:.2f} MPa, {size}, {s['n_steps']} steps, {s['n_solves']} solves, "
             f"mass error {s['max_mass_error']:.1e}"]
    unreached = [k for k, p in s["probes"].items() if p.get("filled") is False]
    if unreached:
        lines.append(f"probes the melt never reached: {', '.join(unreached)} (marked filled: false; "
                     "moldfiber compare refuses their profiles)")
    hs = s.get("hele_shaw") or {}
    if hs.get("unfilled_regions"):
        lines.append(f"unfilled regions: {', '.join(hs['unfilled_regions'])}")
    w = s.get("weld_lines")
    if w and (w["weld_nodes"] or w["meld_nodes"]):
        lines.append(f"weld lines at {w['weld_nodes']} nodes, meld lines at {w['meld_nodes']} "
                     f"(smallest meeting angle {w['min_meeting_angle_deg']:.0f} deg)")
    if "thermal" in s:
        eb = s["thermal"]["energy_balance_fill"]
        lines.append(f"thermal fill: heat to the mold {eb['wall_J']:.4g} J, viscous dissipation "
                     f"{eb['dissipation_J']:.4g} J, energy balance residual {eb['relative_residual']:.1e}")
    pk = s.get("packing")
    if isinstance(pk, dict):
        lines.append(f"packing: {pk['n_steps']} steps, {pk['end_reason']}; mass {pk['mass0_kg'] * 1e3:.3g} "
                     f"-> {pk['mass_kg'][-1] * 1e3:.3g} g, volumetric shrinkage "
                     f"{100 * pk['volumetric_shrinkage']:.1f} %")
    lines += [f"warning: {w}" for w in s.get("warnings", [])]
    t = s["time_split_s"]
    parts = [f"{k.replace('_', ' ')} {v:.1f}" for k, v in t.items() if k not in ("total", "overlap")]
    lines.append(f"wall time {t['total']:.1f} s: " + ", ".join(parts)
                 + (f"; {t['overlap']:.1f} s of it ran side by side (orientation beside the fill)"
                    if t.get("overlap", 0.0) > 0 else ""))
    files = [f"{out}/summary.json", s["vtk"]]
    if st is not None:
        files.append(st["final_vtu"])
    files += [v for p in s["probes"].values() for k, v in p.items() if k.endswith("png")]
    o = s["orientation"]
    if isinstance(o, dict):
        files += [o[k] for k in ("vtk", "map_png") if k in o]
        files += [p for v in o.get("profiles", {}).values() for p in v if p.endswith(".png")]
    lines.append("wrote " + ", ".join(str(f) for f in files))
    return "\n".join(lines)
