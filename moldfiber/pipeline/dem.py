"""Virtual shear and elongation tests from a TOML case (``cases/dem/*.toml``).

Run: ``python -c "from moldfiber.solvers.dem import run_virtual_test; run_virtual_test('cases/dem/shear_small.toml', 'out/dem')"``.
Tables of the case file (all lengths m, rates 1/s, viscosity Pa s):

* ``[fiber]``: fields of :class:`FiberSpec`;
* ``[rve]``: ``size`` (fiber region x, y, z), ``volume_fraction``, ``A`` (3x3), ``seed``,
  ``wall_clearance`` (elongation: gap between the fiber region and each y wall, default 2e-4),
  ``method`` ("sam", "grow" or "layers", see :func:`generate_rve`), ``n_layers`` (layers only),
  ``xi``, ``beta``, ``max_recoveries``, ``attempts``, ``max_iter`` (grow only: correlation length in
  fiber lengths, independent share, jam recoveries, fresh starts, iteration cap; 30 %:
  ``attempts = 1``, ``max_recoveries = 60``, ``max_iter = 200000``);
* ``[flow]``: ``kind`` ("shear" or "elongation"), ``rate``, ``viscosity``, ``strain`` (imposed
  strain G t or Hencky e t), ``v_wall_min`` (elongation, optional);
* ``[interactions]``: fields of :class:`InteractionParams`; ``[control]``: fields of :class:`StepControl`;
* ``[output]``: ``n_out``, ``n_layers`` (5), ``vtk_every`` (write fibers every k-th output, 0: first and last).
"""

import dataclasses
import logging
import time
import tomllib
from pathlib import Path

import numpy as np

from moldfiber.solvers.dem.flows import PlanarElongation, SimpleShear
from moldfiber.post.dem_plots import (
    plot_orientation,
    write_fibers_vtk,
    write_layers_csv,
    write_orientation_csv,
    write_pvd,
)
from moldfiber.solvers.dem.params import FiberSpec, InteractionParams
from moldfiber.solvers.dem.rve import RVESettings, generate_rve
from moldfiber.solvers.dem.simulate import OutputControl, StepControl, simulate

log = logging.getLogger(__name__)

_TABLES = {"fiber", "rve", "flow", "interactions", "control", "output"}
_GROW_KEYS = ("xi", "beta", "max_recoveries", "attempts", "max_iter")  # passed on to generate_rve when given
_RVE_KEYS = {"size", "volume_fraction", "A", "seed", "wall_clearance", "min_gap", "method", "n_layers",
             *_GROW_KEYS}
_FLOW_KEYS = {"kind", "rate", "viscosity", "strain", "v_wall_min"}
_OUT_KEYS = {"n_out", "n_layers", "vtk_every"}


def _check_keys(table, allowed, where):
    bad = set(table) - set(allowed)
    if bad:
        raise ValueError(f"{where}: unknown key(s) {sorted(bad)}; valid: {sorted(allowed)}")


def _dataclass_from(cls, table, where):
    _check_keys(table, {f.name for f in dataclasses.fields(cls) if f.init}, where)
    return cls(**table)


def load_case(case):
    """Parse a case (path to TOML or dict) into its parts; errors name the key and file."""
    where = str(case) if not isinstance(case, dict) else "case dict"
    cfg = tomllib.loads(Path(case).read_text()) if not isinstance(case, dict) else case
    _check_keys(cfg, _TABLES, where)
    for t in ("fiber", "rve", "flow"):
        if t not in cfg:
            raise ValueError(f"{where}: missing table [{t}]")
    fiber = _dataclass_from(FiberSpec, cfg["fiber"], f"{where} [fiber]")
    ip = _dataclass_from(InteractionParams, cfg.get("interactions", {}), f"{where} [interactions]")
    control = _dataclass_from(StepControl, cfg.get("control", {}), f"{where} [control]")
    _check_keys(cfg["rve"], _RVE_KEYS, f"{where} [rve]")
    _check_keys(cfg["flow"], _FLOW_KEYS, f"{where} [flow]")
    _check_keys(cfg.get("output", {}), _OUT_KEYS, f"{where} [output]")
    kind = cfg["flow"].get("kind")
    if kind not in ("shear", "elongation"):
        raise ValueError(f"{where} [flow] kind must be 'shear' or 'elongation', got {kind!r}")
    for k in ("rate", "viscosity", "strain"):
        if k not in cfg["flow"]:
            raise ValueError(f"{where} [flow]: missing {k}")
    if cfg["rve"].get("method", "sam") not in ("sam", "grow", "layers"):
        raise ValueError(f"{where} [rve] method must be 'sam', 'grow' or 'layers', got {cfg['rve']['method']!r}")
    for k in ("size", "volume_fraction", "A"):
        if k not in cfg["rve"]:
            raise ValueError(f"{where} [rve]: missing {k}")
    return dict(fiber=fiber, interactions=ip, control=control, rve=cfg["rve"], flow=cfg["flow"],
                output=cfg.get("output", {}), where=where)


def run_virtual_test(case, out_dir):
    """Generate the RVE, run the virtual test and write CSV, PNG and VTK outputs to ``out_dir``.

    Returns the :class:`~moldfiber.solvers.dem.simulate.Result` (``stats`` gains run times in s)."""
    c = load_case(case)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fiber, rv, fl, o = c["fiber"], c["rve"], c["flow"], c["output"]
    size = np.asarray(rv["size"], float)
    t0 = time.perf_counter()
    settings = RVESettings(method=rv.get("method", "sam"), n_layers=rv.get("n_layers"), min_gap=rv.get("min_gap"),
                           **{k: rv[k] for k in _GROW_KEYS if k in rv})
    if fl["kind"] == "shear":
        rve = generate_rve(fiber=fiber, size=size, volume_fraction=rv["volume_fraction"], A=np.asarray(rv["A"]),
                           periodic=(True, True, True), seed=rv.get("seed", 0), settings=settings)
        flow = SimpleShear(rate=fl["rate"], size=tuple(size))
    else:
        clear = rv.get("wall_clearance", 2e-4)
        rve = generate_rve(fiber=fiber, size=size, volume_fraction=rv["volume_fraction"], A=np.asarray(rv["A"]),
                           periodic=(True, False, False), seed=rv.get("seed", 0), settings=settings)
        flow = PlanarElongation(rate=fl["rate"], size=(size[0], size[1] + 2 * clear, size[2]),
                                v_wall_min=fl.get("v_wall_min"))
    t_rve = time.perf_counter() - t0
    n_out = int(o.get("n_out", 41))
    vtk_every = int(o.get("vtk_every", 0)) or n_out - 1
    res = simulate(rve.x, rve.p, fiber=fiber, flow=flow, viscosity=fl["viscosity"], t_end=fl["strain"] / fl["rate"],
                   interactions=c["interactions"], control=c["control"],
                   output=OutputControl(n_out=n_out, n_layers=int(o.get("n_layers", 5)), snapshot_every=vtk_every))
    res.stats.update(t_rve=t_rve, t_run=time.perf_counter() - t0 - t_rve, volume_fraction=rve.volume_fraction)
    write_orientation_csv(out / "orientation.csv", res)
    write_layers_csv(out / "orientation_layers.csv", res)
    plot_orientation(out / "orientation.png", res, title=f"{fl['kind']}, {len(rve.x)} fibers, "
                     f"vf {rve.volume_fraction:.3f}")
    entries = []
    for k, (t, x, p) in enumerate(res.snapshots):
        name = out / f"fibers_{k:04d}.vtu"
        write_fibers_vtk(name, x, p, fiber.segment_length)  # snapshots of chains hold segments
        entries.append((t, name))
    write_pvd(out / "fibers.pvd", entries)
    log.info("%s: %d fibers, %d steps, %.1f s", c["where"], len(rve.x), res.stats["steps"], res.stats["t_run"])
    return res
