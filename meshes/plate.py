"""The seed paper's 2 mm plate (J. Compos. Sci. 2020, 4, 96, Fig. 13a), as a midplane model.

An 80 x 80 mm plate fed through a tab gate at the middle of the edge x = 0:
the melt enters the tab (``gate_width`` wide, ``tab_length`` long) through its
outer end and spreads into the plate, so the flow is elongational near the
gate and shear-dominated further on. Three measuring positions along the flow
path (near the gate, middle, end) are physical points ``pos1``, ``pos2``,
``pos3`` with mesh nodes on them. Dimensions are a stand-in: the paper shows
the plate but does not give its size.
"""

import gmsh

THICKNESS = {"plate": 2.0e-3, "tab": 2.0e-3}  # m
PROBES = {"pos1": (0.010, 0.040), "pos2": (0.040, 0.040), "pos3": (0.070, 0.040)}  # m


def build(*, size=1.0e-3, Lx=0.08, Ly=0.08, gate_width=0.01, tab_length=0.005):
    """Draw the plate into the current gmsh model; return default thicknesses (m)."""
    occ = gmsh.model.occ
    plate = occ.addRectangle(0.0, 0.0, 0.0, Lx, Ly)
    tab = occ.addRectangle(-tab_length, 0.5 * (Ly - gate_width), 0.0, tab_length, gate_width)
    out, _ = occ.fragment([(2, plate)], [(2, tab)])
    pts = {name: occ.addPoint(x, y, 0.0) for name, (x, y) in PROBES.items()}
    occ.synchronize()
    surfs = [t for d, t in out if d == 2]
    com = {s: occ.getCenterOfMass(2, s) for s in surfs}
    s_plate = next(s for s in surfs if com[s][0] > 0)
    s_tab = next(s for s in surfs if com[s][0] < 0)
    gmsh.model.mesh.embed(0, list(pts.values()), 2, s_plate)
    gate = [c for _, c in gmsh.model.getBoundary([(2, s_tab)], oriented=False)
            if abs(occ.getCenterOfMass(1, c)[0] + tab_length) < 1e-9]
    gmsh.option.setNumber("Mesh.MeshSizeMin", size)
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.model.addPhysicalGroup(2, [s_plate], name="plate")
    gmsh.model.addPhysicalGroup(2, [s_tab], name="tab")
    gmsh.model.addPhysicalGroup(1, gate, name="gate")
    for name, tag in pts.items():
        gmsh.model.addPhysicalGroup(0, [tag], name=name)
    return dict(THICKNESS)


if __name__ == "__main__":
    from moldfiber.io.mesh import script_main

    script_main(build, default_size=1.0e-3, default_out="plate.msh", doc=__doc__)
