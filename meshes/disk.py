"""Center-gated disk: annulus r0 < r < R, melt enters through the inner circle.

Element size grows linearly from ``size_gate`` at the gate to ``size`` (m),
because the pressure varies like ln r. Analytic reference (DESIGN.md
section 6): ``R_f = sqrt(r0^2 + Q t / (2 pi b))``,
``p_gate = (3 mu Q / (4 pi b^3)) ln(R_f / r0)``.
"""

import gmsh

THICKNESS = {"cavity": 2.0e-3}  # m


def build(*, size=1.5e-3, R=0.05, r0=0.002, size_gate=None, grading=None):
    """Draw the disk into the current gmsh model; return default thicknesses (m).

    Parameters: ``size`` element size far from the gate, ``size_gate`` at the
    gate (default ``size / 4``), ``grading`` growth of the size with distance
    from the gate (m per m, default ``size / 0.015`` so that halving ``size``
    halves every element), ``R`` outer and ``r0`` gate radius (m).
    """
    if not r0 > 0 or not R > r0:
        raise ValueError(f"the outer radius R = {R} m must be larger than the gate radius r0 = {r0} m (> 0)")
    size_gate = size / 4.0 if size_gate is None else size_gate
    grading = size / 0.015 if grading is None else grading
    occ = gmsh.model.occ
    outer = occ.addDisk(0, 0, 0, R, R)
    inner = occ.addDisk(0, 0, 0, r0, r0)
    (s,), _ = occ.cut([(2, outer)], [(2, inner)])
    occ.synchronize()
    curves = [c for _, c in gmsh.model.getBoundary([s], oriented=False)]
    gate = [c for c in curves if gmsh.model.getBoundingBox(1, c)[3] < 1.5 * r0]
    f = gmsh.model.mesh.field.add("MathEval")
    expr = f"Min({size}, {size_gate} + {grading} * (Sqrt(x*x + y*y) - {r0}))"
    gmsh.model.mesh.field.setString(f, "F", expr)
    gmsh.model.mesh.field.setAsBackgroundMesh(f)
    for opt in ("Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints", "Mesh.MeshSizeFromCurvature"):
        gmsh.option.setNumber(opt, 0)
    gmsh.model.addPhysicalGroup(2, [s[1]], name="cavity")
    gmsh.model.addPhysicalGroup(1, gate, name="gate")
    return dict(THICKNESS)


if __name__ == "__main__":
    from moldfiber.io.mesh import script_main

    script_main(build, default_size=1.5e-3, default_out="disk.msh", doc=__doc__)
