"""The film-gated 80 x 80 mm plate of the µCT reference (``/work/shared/reference/uct_film_gated_plate_1mm``).

A square plate (region ``plate``, default thickness 1.08 mm, the measured
thickness of the reference) fed over its whole edge x = 0 through a film
gate land (region ``film``): a thin strip ``land_length`` long in x,
as wide as the plate, ``land_thickness`` thick. The melt enters through the
land's outer edge x = -``land_length`` (group ``gate``), so the flow in the
plate is a nearly one-dimensional channel flow in +x. The probe ``x50`` is a
mesh node on the center line y = 40 mm, 50 mm from the film gate (x = 50 mm).

Assumptions: the land dimensions are not published for the reference plate;
the defaults, an 80 mm wide, 1.5 mm long, 0.5 mm thick land, are typical
values for a film gate on a 1 mm plate (a land about half the wall thickness
and 1-2 mm long). Without a feed the melt enters the land edge uniformly. The
same edge is also the physical curve ``runner``: a case's ``[feed.runner]``
makes it the runner that feeds the land along its length (its nodes are the
land's entry nodes), fed in turn by a sprue given as a polyline in the case.
"""

import gmsh

PROBES = {"x50": (0.050, 0.040)}  # m


def build(*, size=2.0e-3, land_length=1.5e-3, land_thickness=0.5e-3, thickness=1.08e-3, Lx=0.08, Ly=0.08):
    """Draw the plate and its film gate land into the current gmsh model; return default thicknesses (m)."""
    if not (land_length > 0 and land_thickness > 0 and thickness > 0 and size > 0):
        raise ValueError(f"film_plate: size, land_length, land_thickness and thickness must be positive, got "
                         f"{size=}, {land_length=}, {land_thickness=}, {thickness=}")
    from moldfiber.io.mesh import plate_with_inlet_strip

    gate = plate_with_inlet_strip(Lx=Lx, Ly=Ly, strip_length=land_length, strip_y0=0.0, strip_width=Ly,
                                  probes=PROBES, size=size, size_min=min(size, land_length), names=("plate", "film"))
    # the same edge as the runner that feeds the land along its length (used when the case's [feed]
    # names it; the melt then enters at the feed's free end, not over the edge)
    gmsh.model.addPhysicalGroup(1, gate, name="runner")
    return {"plate": float(thickness), "film": float(land_thickness)}


if __name__ == "__main__":
    from moldfiber.io.mesh import script_main

    script_main(build, default_size=2.0e-3, default_out="film_plate.msh", doc=__doc__)
