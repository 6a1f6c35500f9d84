"""The seed paper's 2 mm plate with its sprue as a volume (tetrahedra), for the Stokes solver (stokes_3d).

An ``Lx x Ly`` plate, ``h`` thick (z in [-h/2, h/2]), with a cylindrical sprue
(radius ``sprue_radius``, ``sprue_length`` long) standing on its upper face at
``(sprue_x, Ly/2)``; the gate is the sprue's top disk. Probe points ``pos1``,
``pos2``, ``pos3`` on the mid-plane at x = 10, 40, 70 mm (scaled with ``Lx / 80 mm``),
y = Ly/2. Physical volumes ``plate`` and ``sprue``, surface ``gate``. Dimensions are
a stand-in (seed Fig. 13 gives no drawing); ``size`` is the element size (m),
``size_gap`` the size towards the faces (default ``h / 2``: two P2 elements across the gap).
Run on its own: ``python meshes/plate3d.py --size 2e-3 --out plate3d.msh``.
"""

import gmsh

PROBES = {"pos1": 0.010, "pos2": 0.040, "pos3": 0.070}  # m, x of the 80 mm plate


def build(*, size=2.0e-3, Lx=0.08, Ly=0.08, h=2.0e-3, sprue_x=5.0e-3, sprue_radius=2.0e-3, sprue_length=0.01,
          size_gap=None):
    occ = gmsh.model.occ
    b = 0.5 * h
    plate = occ.addBox(0.0, 0.0, -b, Lx, Ly, h)
    sprue = occ.addCylinder(sprue_x, 0.5 * Ly, b, 0.0, 0.0, sprue_length, sprue_radius)
    out, _ = occ.fragment([(3, plate)], [(3, sprue)])
    scale = Lx / 0.08
    pts = {k: occ.addPoint(x * scale, 0.5 * Ly, 0.0) for k, x in PROBES.items()}
    occ.synchronize()
    vols = [t for d, t in out if d == 3]
    v_plate = next(v for v in vols if occ.getCenterOfMass(3, v)[2] < b)
    v_sprue = [v for v in vols if v != v_plate]
    gmsh.model.mesh.embed(0, list(pts.values()), 3, v_plate)
    z_top = b + sprue_length
    gate = [s for _, s in gmsh.model.getEntitiesInBoundingBox(sprue_x - sprue_radius - 1e-6, 0.5 * Ly - sprue_radius - 1e-6,
                                                              z_top - 1e-7, sprue_x + sprue_radius + 1e-6,
                                                              0.5 * Ly + sprue_radius + 1e-6, z_top + 1e-7, dim=2)]
    gmsh.option.setNumber("Mesh.MeshSizeMin", min(size, size_gap or b))
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    # finer through the gap: a box field of size_gap over the plate's thickness would be uniform, so
    # the gap is resolved by the global size; size_gap bounds the sprue's elements
    gmsh.model.mesh.setSize(gmsh.model.getBoundary([(3, v) for v in v_sprue], recursive=True), size_gap or b)
    gmsh.model.addPhysicalGroup(3, [v_plate], name="plate")
    gmsh.model.addPhysicalGroup(3, v_sprue, name="sprue")
    gmsh.model.addPhysicalGroup(2, gate, name="gate")
    for name, tag in pts.items():
        gmsh.model.addPhysicalGroup(0, [tag], name=name)


if __name__ == "__main__":
    from moldfiber.io.mesh import script_main

    script_main(build, default_size=2.0e-3, default_out="plate3d.msh", doc=__doc__, dim=3)
