"""End-gated strip: L x W rectangle, melt enters through the whole edge x = 0.

Analytic reference (DESIGN.md section 6): front ``x_f = Q t / (W H)``, gate
pressure ``12 mu Q x_f / (W H^3)`` (Newtonian). Run
``python meshes/strip.py --size 1e-3 --out strip.msh`` to look at it in gmsh.
"""

import gmsh

THICKNESS = {"cavity": 2.0e-3}  # m


def build(*, size=1.0e-3, L=0.1, W=0.01, structured=True, arrangement="Alternate"):
    """Draw the strip into the current gmsh model; return default thicknesses (m).

    Parameters: ``size`` element size, ``L`` length, ``W`` width (m);
    ``structured`` gives a transfinite mesh of right triangles, otherwise a
    Delaunay mesh; ``arrangement`` is gmsh's diagonal pattern for it:
    ``"Alternate"`` (control volumes of 2/3 and 4/3 h^2 side by side: the front
    is ragged within an element) or ``"Right"`` (all diagonals one way: every
    inner control volume is h^2, so a front across the strip fills every node
    of a column alike; the mesh of the closed-form checks).
    """
    occ = gmsh.model.occ
    s = occ.addRectangle(0.0, 0.0, 0.0, L, W)
    occ.synchronize()
    curves = [c for _, c in gmsh.model.getBoundary([(2, s)], oriented=False)]
    gate = [c for c in curves if abs(gmsh.model.occ.getCenterOfMass(1, c)[0]) < 1e-12]
    if structured:
        nx, ny = max(1, round(L / size)), max(1, round(W / size))
        for c in curves:
            x0, y0, _, x1, y1, _ = gmsh.model.getBoundingBox(1, c)
            n = nx if abs(x1 - x0) > abs(y1 - y0) else ny
            gmsh.model.mesh.setTransfiniteCurve(c, n + 1)
        gmsh.model.mesh.setTransfiniteSurface(s, arrangement=arrangement)
    else:
        gmsh.option.setNumber("Mesh.MeshSizeMin", size)
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.model.addPhysicalGroup(2, [s], name="cavity")
    gmsh.model.addPhysicalGroup(1, gate, name="gate")
    return dict(THICKNESS)


if __name__ == "__main__":
    from moldfiber.io.mesh import script_main

    script_main(build, default_size=1.0e-3, default_out="strip.msh", doc=__doc__)
