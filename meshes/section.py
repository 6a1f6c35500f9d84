"""Cross-section (x-z, plane strain) of the seed paper's 2 mm plate with its sprue, for the Stokes solver.

Drawn in gmsh's x-y plane and read as the part's x-z plane: the plate is
``length`` long and ``h`` thick (z in [-h/2, h/2]); with ``sprue_length > 0`` a
sprue of width ``sprue_width`` stands on the plate's upper face at its start
(x in [0, sprue_width]) and the gate is the sprue's top, else the gate is the
plate's end face x = 0 (a film gate). Physical groups: surfaces ``plate`` and
``sprue``, curve ``gate``, points ``pos1``, ``pos2``, ``pos3`` on the mid-plane
(x = 10, 40, 70 mm as in ``plate.py``, those inside the plate). Dimensions are a
stand-in (the seed paper, Fig. 13-14, gives no drawing).

Run on its own: ``python meshes/section.py --size 2.5e-4 --out section.msh`` (2D mesh).
"""

import gmsh

PROBES = {"pos1": 0.010, "pos2": 0.040, "pos3": 0.070}  # m, x on the mid-plane


def build(*, size=2.5e-4, length=0.08, h=2.0e-3, sprue_length=0.0, sprue_width=4.0e-3):
    """Draw the section into the current gmsh model (x-y plane read as x-z)."""
    occ = gmsh.model.occ
    b = 0.5 * h
    plate = occ.addRectangle(0.0, -b, 0.0, length, h)
    ents = [(2, plate)]
    if sprue_length > 0:
        sprue = occ.addRectangle(0.0, b, 0.0, sprue_width, sprue_length)
        ents, _ = occ.fragment([(2, plate)], [(2, sprue)])
    pts = {k: occ.addPoint(x, 0.0, 0.0) for k, x in PROBES.items() if x < length}
    occ.synchronize()
    surfs = [t for d, t in ents if d == 2]
    s_plate = next(s for s in surfs if occ.getCenterOfMass(2, s)[1] < b)
    s_sprue = [s for s in surfs if s != s_plate]
    gmsh.model.mesh.embed(0, list(pts.values()), 2, s_plate)
    if sprue_length > 0:
        y_gate = b + sprue_length
        gate = [c for _, c in gmsh.model.getEntitiesInBoundingBox(-1e-7, y_gate - 1e-7, -1, sprue_width + 1e-7,
                                                                    y_gate + 1e-7, 1, dim=1)]
    else:
        gate = [c for _, c in gmsh.model.getEntitiesInBoundingBox(-1e-7, -b - 1e-7, -1, 1e-7, b + 1e-7, 1, dim=1)]
    gmsh.option.setNumber("Mesh.MeshSizeMin", size)
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.model.addPhysicalGroup(2, [s_plate], name="plate")
    if s_sprue:
        gmsh.model.addPhysicalGroup(2, s_sprue, name="sprue")
    gmsh.model.addPhysicalGroup(1, gate, name="gate")
    for name, tag in pts.items():
        gmsh.model.addPhysicalGroup(0, [tag], name=name)


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=float, default=2.5e-4)
    ap.add_argument("--sprue-length", type=float, default=0.01)
    ap.add_argument("--out", default="section.msh")
    a = ap.parse_args()
    gmsh.initialize()
    build(size=a.size, sprue_length=a.sprue_length)
    gmsh.model.mesh.generate(2)
    gmsh.write(a.out)
    gmsh.finalize()
