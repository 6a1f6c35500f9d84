"""Gate pressure and front of the end-gated strip against the closed form, per mesh and step count.

Run: ``python benchmarks/strip_accuracy.py [--out DIR]`` (about 20 s; the table also goes to
``DIR/strip_accuracy.txt``, default ``out/benchmarks/strip_accuracy``). The strip of DESIGN.md section 6
(100 x 10 x 2 mm, 1 mm elements, 1e-6 m^3/s; Newtonian 500 Pa s and a power law m = 2e4,
n = 0.4) on the structured mesh with uniform control volumes (``arrangement = "Right"``), on
alternating diagonals and on a Delaunay mesh; prints per run the largest relative gate-pressure
error over all steps (and where), beyond 6 elements, as a share of the final pressure, and the
largest distance of the front (fill fraction 1/2) from the exact front, in elements.
"""

import argparse
from pathlib import Path

import numpy as np

from moldfiber.solvers.hele_shaw import FillSettings, fill
from moldfiber.io.mesh import load_mesh
from moldfiber.physics.rheology import make_viscosity

from _output import add_out, tee

MESH = Path(__file__).resolve().parents[1] / "meshes" / "strip.py"
L, W, H, Q, SIZE = 0.1, 0.01, 2.0e-3, 1.0e-6, 1.0e-3
LAWS = {"newtonian": dict(law="newtonian", mu=500.0), "power law": dict(law="power_law", m=2.0e4, n=0.4)}


def slit_gradient(law, q):
    """Closed-form |dp/dx| (Pa/m) of a slit of gap H at flow per width q (m^2/s)."""
    b = H / 2
    if law["law"] == "newtonian":
        return 3.0 * law["mu"] * q / (2.0 * b**3)
    m, n = law["m"], law["n"]
    return m * ((2 * n + 1) * q / (2 * n * b ** (2 + 1 / n))) ** n


def run(params, law, steps):
    cav = load_mesh(MESH, params=params)
    a, b = cav.mesh.facets
    rows = []

    def record(s):
        f = s.fill
        cross = (f[a] - 0.5) * (f[b] - 0.5) < 0
        r = (0.5 - f[a][cross]) / (f[b][cross] - f[a][cross])
        xc = cav.mesh.p[0, a[cross]] * (1 - r) + cav.mesh.p[0, b[cross]] * r
        x_f = Q * s.time / (W * H)
        rows.append((x_f, s.gate_pressure / (slit_gradient(law, Q / W) * x_f) - 1,
                     np.max(np.abs(xc - x_f), initial=0.0)))

    fill(cav, make_viscosity(law), flow_rate=Q, switchover=1.0,
         settings=FillSettings(steps=steps, kinematics=False), callback=record)
    return np.array(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_out(ap, "strip_accuracy")
    args = ap.parse_args(argv)
    with tee(args.out, "strip_accuracy.txt"):
        _run()


def _run():
    meshes = {"structured Right": dict(size=SIZE, structured=True, arrangement="Right"),
              "alternating": dict(size=SIZE, structured=True, arrangement="Alternate"),
              "Delaunay": dict(size=SIZE, structured=False)}
    print("| mesh | law | steps | max error | at (elements) | beyond 6 elements | of final pressure | front lag (elements) |")
    print("|---|---|---|---|---|---|---|---|")
    for mesh, params in meshes.items():
        for name, law in LAWS.items():
            for steps in (57, 100, 150):
                x_f, err, lag = run(params, law, steps).T
                k = int(np.argmax(np.abs(err)))
                far = x_f >= 6 * SIZE
                print(f"| {mesh} | {name} | {steps} | {abs(err[k]):.2e} | {x_f[k] / SIZE:.2f} | "
                      f"{np.abs(err[far]).max():.2e} | {(np.abs(err) * x_f / L).max():.2e} | "
                      f"{lag.max() / SIZE:.2f} |", flush=True)


if __name__ == "__main__":
    main()
