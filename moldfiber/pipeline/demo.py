"""Demo: the flow-dependent pARD-RSC model (PBT-GF30) in three homogeneous flows.

Run: ``moldfiber demo --out out/demo`` (about 5 s, most of it numba
compilation on a first run). Writes ``demo_flow_dependent.png`` (A11, A22,
A33 against strain in simple shear, planar elongation and a mixed flow, like
the seed paper's Figure 11) and ``demo_flow_dependent.csv``.
"""

from pathlib import Path

import numpy as np

from moldfiber.io.materials import orientation_sets
from moldfiber.physics.flowtype import manas_zloczower
from moldfiber.solvers.ode import integrate_history


def demo_flows() -> dict:
    """Velocity gradients (1/s) of the three demo flows, each with gamma_dot = 1 1/s."""
    shear = np.zeros((3, 3))
    shear[0, 1] = 1.0
    elong = np.diag([0.5, -0.5, 0.0])
    mixed = shear + np.diag([0.5, -0.5, 0.0])
    mixed /= np.sqrt(2.0 * np.sum((0.5 * (mixed + mixed.T)) ** 2))
    return {"simple shear": shear, "planar elongation": elong, "mixed": mixed}


def run_demo(out_dir, *, strain=50.0, n_out=201, material="pbt_gf30") -> list[Path]:
    """Integrate the flow-dependent model from A = I/3 and plot A11, A22, A33.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    strain : float
        Final strain ``gamma_dot t`` (-).
    n_out : int
        Number of output points.
    material : str
        Material preset with flow-dependent parameters.

    Returns
    -------
    list of Path: the PNG and CSV written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    flows = demo_flows()
    L = np.stack(list(flows.values()))
    mz = manas_zloczower(L, clip=True)
    times = np.linspace(0.0, strain, n_out)  # gamma_dot = 1 1/s: time = strain
    A0 = np.broadcast_to(np.eye(3) / 3.0, L.shape)
    A = integrate_history(A0, L, times, model="flow_dependent", **orientation_sets(material))
    fig = Figure(figsize=(13, 4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3, sharey=True)
    rows = []
    for k, (name, ax) in enumerate(zip(flows, axes)):
        for i, style in zip(range(3), ("-", "--", ":")):
            ax.plot(times, A[:, k, i, i], style, label=f"A{i + 1}{i + 1}")
        ax.set_title(f"{name} (Mz = {mz[k]:.2f})")
        ax.set_xlabel(r"strain $\dot\gamma t$ (-)")
        ax.grid(alpha=0.3)
        rows.append(np.column_stack([np.full(times.size, k), times, A[:, k, 0, 0], A[:, k, 1, 1],
                                     A[:, k, 2, 2], A[:, k, 0, 1]]))
    axes[0].set_ylabel("orientation tensor component (-)")
    axes[0].legend()
    fig.suptitle(f"flow-dependent pARD-RSC, {material}, IBOF closure, from A = I/3")
    fig.tight_layout()
    png = out / "demo_flow_dependent.png"
    fig.savefig(png, dpi=120)
    csv = out / "demo_flow_dependent.csv"
    header = "flow," + ",".join(f"{k}={n}" for k, n in enumerate(flows)) + "\nflow,strain,A11,A22,A33,A12"
    np.savetxt(csv, np.concatenate(rows), delimiter=",", header=header, comments="# ", fmt="%.8g")
    return [png, csv]
