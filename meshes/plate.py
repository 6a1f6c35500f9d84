"""The seed paper's 2 mm plate (J. Compos. Sci. 2020, 4, 96, Fig. 13a), as a midplane model.

An 80 x 80 mm plate fed through a tab gate at the middle of the edge x = 0:
the melt enters the tab (``gate_width`` wide, ``tab_length`` long) through its
outer end and spreads into the plate, so the flow is elongational near the
gate and shear-dominated further on. Three measuring positions along the flow
path (near the gate, middle, end) are physical points ``pos1``, ``pos2``,
``pos3`` with mesh nodes on them. Dimensions are a stand-in: the paper shows
the plate but does not give its size.
"""

THICKNESS = {"plate": 2.0e-3, "tab": 2.0e-3}  # m
PROBES = {"pos1": (0.010, 0.040), "pos2": (0.040, 0.040), "pos3": (0.070, 0.040)}  # m


def build(*, size=1.0e-3, Lx=0.08, Ly=0.08, gate_width=0.01, tab_length=0.005):
    """Draw the plate into the current gmsh model; return default thicknesses (m)."""
    from moldfiber.io.mesh import plate_with_inlet_strip

    plate_with_inlet_strip(Lx=Lx, Ly=Ly, strip_length=tab_length, strip_y0=0.5 * (Ly - gate_width),
                           strip_width=gate_width, probes=PROBES, size=size, size_min=size, names=("plate", "tab"))
    return dict(THICKNESS)


if __name__ == "__main__":
    from moldfiber.io.mesh import script_main

    script_main(build, default_size=1.0e-3, default_out="plate.msh", doc=__doc__)
