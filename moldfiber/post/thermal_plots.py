"""Plots of a thermal run: temperatures through the gap at the probes, and the packing history."""

import numpy as np

from moldfiber.io.run_files import atomic_target

__all__ = ["plot_thermal"]


def plot_thermal(path, summary):
    """Write a PNG: layer temperatures through the thickness at each probe (with the no-flow and mold
    temperatures) at the end of the run, and, after packing, holding pressure, gate flow and cavity
    mass over time. ``summary`` is the run's summary dict (``thermal``, ``packing``)."""
    from matplotlib.figure import Figure

    th = summary["thermal"]
    pk = summary.get("packing")
    packed = isinstance(pk, dict)
    fig = Figure(figsize=(11 if packed else 5.5, 4.2))
    ax = fig.add_subplot(1, 2 if packed else 1, 1)
    for name, pr in th["probes"].items():
        T = np.asarray(pr["temperature_K"])
        K = T.size
        z = -0.5 * np.cos(np.pi * (np.arange(K) + 0.5) / K)    # z/h of the layer centres
        ax.plot(T - 273.15, z, marker=".", label=f"{name} (frozen {100 * pr['frozen_gap_fraction']:.0f} %)")
    ax.axvline(th["no_flow_temperature_K"] - 273.15, color="k", ls="--", lw=0.8, label="no-flow")
    ax.axvline(th["mold_temperature_K"] - 273.15, color="b", ls=":", lw=0.8, label="mold")
    ax.set_xlabel("temperature, °C")
    ax.set_ylabel("z / h")
    ax.set_title("end of packing" if packed else "end of fill")
    ax.legend(fontsize=7)
    if packed:
        t = np.asarray(pk["time_s"])
        a1 = fig.add_subplot(1, 2, 2)
        a1.plot(t, np.asarray(pk["gate_pressure_Pa"]) / 1e6, "k-", label="holding pressure, MPa")
        a1.plot(t, np.asarray(pk["gate_flow_m3s"]) * 1e6 * 10, "r.-", label="gate flow, 0.1 cm³/s")
        m, full = np.asarray(pk["mass_kg"]), np.asarray(pk["full_cavity_mass_kg"])
        a1.plot(t, (m / pk["mass0_kg"] - 1) * 100, "g.-", label="packed-in mass, % of the fill")
        a1.plot(t, (1 - m / full) * 100, "m.-", label="volumetric shrinkage, %")
        if pk.get("gate_frozen_at_s") is not None:
            a1.axvline(pk["gate_frozen_at_s"], color="b", ls=":", lw=0.8, label="gate frozen")
        a1.set_xlabel("time, s")
        a1.set_title("packing and holding")
        a1.legend(fontsize=7)
    fig.tight_layout()
    with atomic_target(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return path
