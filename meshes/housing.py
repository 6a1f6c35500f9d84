"""A housing-like midplane part: a stand-in for the seed paper's window gear lift housing.

A 120 x 80 mm base (2.5 mm) gated on the middle of its left edge, with

* two holes (r = 6 mm) in the flow path, behind which weld lines form;
* a boss: a 4 mm thick ring (r = 3 to 8 mm) around a screw hole;
* two ribs, 3 mm wide and 1.2 mm thick strips (their midplane footprint:
  the solver is planar, so a rib is a thin strip in the plane, where it acts
  as a flow hesitation line, not a wall standing out of the plane);
* a thin wall: the last 15 mm of the part are 1.5 mm thick.

Physical surfaces: ``base``, ``boss``, ``rib``, ``thin_wall``; the gate is a
10 mm segment of the left edge; ``weld`` is a probe point behind the holes.
"""

import gmsh

THICKNESS = {"base": 2.5e-3, "boss": 4.0e-3, "rib": 1.2e-3, "thin_wall": 1.5e-3}  # m


def build(*, size=1.5e-3, gate_width=0.01):
    """Draw the housing into the current gmsh model; return default thicknesses (m)."""
    occ = gmsh.model.occ
    W, H = 0.12, 0.08
    y0, y1 = 0.5 * (H - gate_width), 0.5 * (H + gate_width)
    corners = [(0, 0), (W, 0), (W, H), (0, H), (0, y1), (0, y0)]
    p = [occ.addPoint(x, y, 0) for x, y in corners]
    lines = [occ.addLine(p[i], p[(i + 1) % len(p)]) for i in range(len(p))]
    outer = occ.addPlaneSurface([occ.addCurveLoop(lines)])
    holes = [occ.addDisk(0.045, 0.025, 0, 0.006, 0.006), occ.addDisk(0.045, 0.055, 0, 0.006, 0.006),
             occ.addDisk(0.090, 0.040, 0, 0.003, 0.003)]
    body, _ = occ.cut([(2, outer)], [(2, h) for h in holes])
    boss = occ.addDisk(0.090, 0.040, 0, 0.008, 0.008)
    boss_hole = occ.addDisk(0.090, 0.040, 0, 0.003, 0.003)
    boss, _ = occ.cut([(2, boss)], [(2, boss_hole)])
    ribs = [occ.addRectangle(0.060, 0.012, 0, 0.045, 0.003), occ.addRectangle(0.060, 0.065, 0, 0.045, 0.003)]
    thin = occ.addRectangle(W - 0.015, 0.0, 0, 0.015, H)
    tools = boss + [(2, r) for r in ribs] + [(2, thin)]
    out, _ = occ.fragment(body, tools)
    weld = occ.addPoint(0.075, 0.040, 0)
    occ.synchronize()
    groups = {k: [] for k in THICKNESS}
    for d, s in out:
        if d != 2:
            continue
        x, y, _ = occ.getCenterOfMass(2, s)
        xmin, ymin, _, xmax, ymax, _ = gmsh.model.getBoundingBox(2, s)
        if abs(x - 0.090) < 1e-3 and abs(y - 0.040) < 1e-3 and xmax - xmin < 0.0161:
            groups["boss"].append(s)
        elif ymax - ymin < 0.0031 and xmax - xmin < 0.0451:
            groups["rib"].append(s)
        elif xmin > W - 0.0151:
            groups["thin_wall"].append(s)
        else:
            groups["base"].append(s)
    base_surf = groups["base"][0]
    gmsh.model.mesh.embed(0, [weld], 2, base_surf)
    gate = [c for _, c in gmsh.model.getEntitiesInBoundingBox(-1e-6, y0 - 1e-6, -1, 1e-6, y1 + 1e-6, 1, dim=1)]
    gmsh.option.setNumber("Mesh.MeshSizeMin", size / 3.0)
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 24)   # 24 elements round a hole: 0.8 mm at the boss's 3 mm screw hole
    for name, ents in groups.items():
        gmsh.model.addPhysicalGroup(2, ents, name=name)
    gmsh.model.addPhysicalGroup(1, gate, name="gate")
    gmsh.model.addPhysicalGroup(0, [weld], name="weld")
    return dict(THICKNESS)


if __name__ == "__main__":
    from moldfiber.io.mesh import script_main

    script_main(build, default_size=1.5e-3, default_out="housing.msh", doc=__doc__)
