"""Plots of a sweep (:mod:`moldfiber.pipeline.case_sweep`) as PNG, into ``DIR/plots/``.

* ``<output>.png`` for each output (fill time, max gate pressure, and the mean
  eigenvalue RMSD where a reference is given) against each varied input: with
  one input a line over it; with two, one panel per input with a line for each
  value of the other (a colour scale when the other takes more than
  :data:`MAX_LINES` values); with more, a main-effects plot: the output's mean
  at each level of each input (inputs with more than :data:`MAX_LEVELS` values
  are binned into quantile bins), against the overall mean.
* ``a11_spread_<probe>.png`` for each probe with an orientation profile: A11
  through the thickness of every complete point, their mean and the band
  between the smallest and the largest value at each z/h.

Only complete points are plotted; an output that is missing (a short shot's
fill time) is left out.
"""

from pathlib import Path

import numpy as np

from moldfiber.io.run_files import atomic_target

__all__ = ["write_sweep_plots", "main_effects", "MAX_LINES", "MAX_LEVELS"]

#: Largest number of values of the other input drawn as separate lines (two inputs).
MAX_LINES = 6
#: Largest number of levels of an input in a main-effects plot before it is binned.
MAX_LEVELS = 6

_LABELS = {"fill_time_s": "fill time (s)", "max_pressure_Pa": "max gate pressure (Pa)",
           "rmsd_mean": "eigenvalue RMSD, mean over probes (-)"}


def _figure(n_panels):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2 * n_panels, 3.6))
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, n_panels, k + 1) for k in range(n_panels)]


def _save(fig, path):
    fig.tight_layout()
    with atomic_target(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return path


def _spans_decades(x):
    x = np.asarray(x, dtype=float)
    return x.size > 1 and np.all(x > 0) and x.max() / x.min() > 20


def _levels(x, max_levels=MAX_LEVELS):
    """(level value per point, level centres): the distinct values, or quantile bins beyond ``max_levels``."""
    x = np.asarray(x, dtype=float)
    uniq = np.unique(x)
    if uniq.size <= max_levels:
        return x, uniq
    edges = np.quantile(x, np.linspace(0, 1, max_levels + 1))
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, max_levels - 1)
    centres = np.array([x[idx == k].mean() if np.any(idx == k) else np.nan for k in range(max_levels)])
    return centres[idx], centres[np.isfinite(centres)]


def main_effects(x, y, max_levels=MAX_LEVELS):
    """The main effect of one input: (level centres, mean of ``y`` at each level)."""
    lv, centres = _levels(x, max_levels)
    y = np.asarray(y, dtype=float)
    return centres, np.array([y[lv == c].mean() for c in centres])


def _plot_output(path, name, X, y, keys):
    n = len(keys)
    if n > 2:
        fig, axes = _figure(n)
        for j, (ax, key) in enumerate(zip(axes, keys)):
            c, m = main_effects(X[:, j], y)
            ax.plot(c, m, "o-")
            ax.axhline(y.mean(), color="0.5", lw=0.8, ls="--", label="overall mean")
            ax.set_xlabel(key)
            if _spans_decades(X[:, j]):
                ax.set_xscale("log")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel(f"mean {_LABELS.get(name, name)}")
        axes[0].legend(fontsize=7)
        fig.suptitle(f"main effects on {name} ({len(y)} points)", fontsize=9)
        return _save(fig, path)
    fig, axes = _figure(n)
    for j, (ax, key) in enumerate(zip(axes, keys)):
        x = X[:, j]
        if n == 1:
            order = np.argsort(x)
            ax.plot(x[order], y[order], "o-")
        else:
            other = X[:, 1 - j]
            uniq = np.unique(other)
            if uniq.size <= MAX_LINES:
                for v in uniq:
                    sel = other == v
                    order = np.argsort(x[sel])
                    ax.plot(x[sel][order], y[sel][order], "o-", label=f"{keys[1 - j]} = {v:.6g}")
                ax.legend(fontsize=7)
            else:
                sc = ax.scatter(x, y, c=other, cmap="viridis", s=18)
                fig.colorbar(sc, ax=ax, label=keys[1 - j])
        ax.set_xlabel(key)
        ax.set_ylabel(_LABELS.get(name, name))
        if _spans_decades(x):
            ax.set_xscale("log")
        ax.grid(alpha=0.3)
    return _save(fig, path)


def _a11_spread(path, probe, profiles):
    """A11 against z/h of every point, the mean and the min-max band on a common z/h grid."""
    fig, (ax,) = _figure(1)
    z = np.linspace(max(p[0][0] for p in profiles.values()), min(p[0][-1] for p in profiles.values()), 101)
    a = np.array([np.interp(z, zz, aa) for zz, aa in profiles.values()])
    for zz, aa in profiles.values():
        ax.plot(aa, zz, color="0.6", lw=0.7)
    ax.fill_betweenx(z, a.min(axis=0), a.max(axis=0), color="C0", alpha=0.25, label="min .. max")
    ax.plot(a.mean(axis=0), z, color="C0", lw=2, label="mean")
    ax.set_xlabel("A11")
    ax.set_ylabel("z / h")
    ax.set_title(f"A11 through the thickness at {probe}: {len(profiles)} points, largest spread "
                 f"{np.max(a.max(axis=0) - a.min(axis=0)):.3f}", fontsize=8)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def write_sweep_plots(out, rows, keys, records, *, reference=None) -> list:
    """Write the plots of a sweep into ``out/plots/`` (module notes); return their paths.

    ``rows``: the table rows (``id``, the keys, the outputs, ``status``); ``records``: the points'
    records (``id``, ``dir``, ``status``) whose ``profile_<probe>.csv`` files are read.
    """
    from moldfiber.io.reference import read_orientation_profile

    out = Path(out)
    plots = out / "plots"
    done = [r for r in rows if r["status"] == "complete"]
    paths = []
    if not done:
        return paths
    plots.mkdir(parents=True, exist_ok=True)
    numeric = [k for k in keys if all(isinstance(r[k], (int, float)) and not isinstance(r[k], bool) for r in done)]
    names = ["fill_time_s", "max_pressure_Pa"] + (["rmsd_mean"] if reference else [])
    for name in names:
        sel = [r for r in done if isinstance(r.get(name), (int, float))]
        if len(sel) < 2 or not numeric:
            continue
        X = np.array([[float(r[k]) for k in numeric] for r in sel])
        y = np.array([float(r[name]) for r in sel])
        paths.append(_plot_output(plots / f"{name}.png", name, X, y, numeric))
    profiles = {}
    for rec in records:
        if rec["status"] != "complete":
            continue
        for f in sorted((out / rec["dir"]).glob("profile_*.csv")):
            prof = read_orientation_profile(f)
            if not prof.filled or prof.components is None:
                continue
            profiles.setdefault(f.stem.removeprefix("profile_"), {})[rec["id"]] = (prof.z_over_h,
                                                                                 prof.components[:, 0])
    for probe, per_point in profiles.items():
        if len(per_point) >= 2:
            paths.append(_a11_spread(plots / f"a11_spread_{probe}.png", probe, per_point))
    return paths
