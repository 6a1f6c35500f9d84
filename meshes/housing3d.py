"""The housing stand-in of ``housing.py`` as a volume (tetrahedra), for the Stokes solver (stokes_3d).

A 120 x 80 mm base, 2.5 mm thick (z in [-1.25, 1.25] mm), fed through a 10 x 3 mm tab
gate on the middle of its left edge (gate: the tab's outer face x = -3 mm), with two
through holes (r = 6 mm) in the flow path, a boss (a ring r = 3 to 8 mm standing 1.5 mm
proud of the upper face around a screw hole), two ribs (1.2 mm thick, 5 mm high walls
standing on the upper face, 45 mm long: the walls the midplane model could only draw as
strips) and a thin wall (the last 15 mm are 1.5 mm thick). Physical volume ``housing``,
surface ``gate``, probe point ``weld`` (behind the holes, mid-plane). ``size`` is the
element size (m): 1.5e-3 gives 40k tetrahedra (12.6k nodes), 2.5e-3 14k.
Run on its own: ``python meshes/housing3d.py --size 2.5e-3 --out housing3d.msh``.
"""

import gmsh


def build(*, size=2.5e-3, gate_width=0.01, tab_length=0.003):
    occ = gmsh.model.occ
    W, H, t = 0.12, 0.08, 2.5e-3
    b = 0.5 * t
    base = occ.addBox(0.0, 0.0, -b, W, H, t)
    tab = occ.addBox(-tab_length, 0.5 * (H - gate_width), -b, tab_length, gate_width, t)
    boss = occ.addCylinder(0.090, 0.040, b, 0, 0, 1.5e-3, 0.008)
    ribs = [occ.addBox(0.060, y, b, 0.045, 1.2e-3, 5.0e-3) for y in (0.0129, 0.0659)]
    body, _ = occ.fuse([(3, base)], [(3, tab), (3, boss)] + [(3, r) for r in ribs])
    holes = [occ.addCylinder(0.045, y, -2 * t, 0, 0, 4 * t, 0.006) for y in (0.025, 0.055)]
    holes.append(occ.addCylinder(0.090, 0.040, -2 * t, 0, 0, 8 * t, 0.003))
    thin = occ.addBox(W - 0.015, -0.001, b - 1.0e-3, 0.016, H + 0.002, 1.0e-3 + 1e-4)
    body, _ = occ.cut(body, [(3, h) for h in holes] + [(3, thin)])
    weld = occ.addPoint(0.075, 0.040, 0.0)
    occ.synchronize()
    vols = [tg for d, tg in body if d == 3]
    gmsh.model.mesh.embed(0, [weld], 3, vols[0])
    gate = [s for _, s in gmsh.model.getEntitiesInBoundingBox(-tab_length - 1e-5, 0.5 * (H - gate_width) - 1e-5,
                                                              -b - 1e-5, -tab_length + 1e-5,
                                                              0.5 * (H + gate_width) + 1e-5, b + 1e-5, dim=2)]
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.4 * size)
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.model.addPhysicalGroup(3, vols, name="housing")
    gmsh.model.addPhysicalGroup(2, gate, name="gate")
    gmsh.model.addPhysicalGroup(0, [weld], name="weld")


if __name__ == "__main__":
    from moldfiber.io.mesh import script_main

    script_main(build, default_size=2.5e-3, default_out="housing3d.msh", doc=__doc__, dim=3)
