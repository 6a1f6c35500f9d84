"""Orientation transport on a Stokes fill.

In 3D, :class:`VolumeOrientation` runs the tetrahedral SUPG of
:mod:`moldfiber.solvers.transport.tet` (explicit, Strang-split kinetics). On an x-z section the nodes are the material points of the whole thickness:
the section is one "layer" of the Hele-Shaw transport's P1 SUPG
(:class:`moldfiber.solvers.transport.orientation.OrientationTransport`) in the x-z
plane, advected with ``(u_x, u_z)`` and driven by the full 3x3 gradient with
the flow-dependent source; the fountain flow carries the front's orientation
to the walls (the skin).
"""

import time

from moldfiber.solvers.transport.orientation import OrientationTransport
from moldfiber.solvers.transport.tet import TetTransport

__all__ = ["SectionOrientation", "VolumeOrientation", "make_orientation"]

_TET_SETTINGS = ("cfl", "rtol", "atol")


class VolumeOrientation:
    """Fill-step callback transporting A (N, 3, 3) on a 3D Stokes mesh (:class:`TetTransport`).

    ``settings``: keywords of :class:`TetTransport` (``cfl``, ``rtol``, ``atol``); any other key
    is an error.
    """

    def __init__(self, cav, *, model="flow_dependent", closure="ibof", params=None, inlet=None, settings=None):
        self.cav = cav
        kw = dict(settings or {})
        bad = sorted(set(kw) - set(_TET_SETTINGS))
        if bad:
            raise ValueError(f"VolumeOrientation: setting(s) {', '.join(bad)} not used by the tetrahedral "
                             f"transport; valid: {', '.join(_TET_SETTINGS)}")
        self.tr = TetTransport(cav.mesh.p, cav.mesh.t, model=model, closure=closure, params=params, inlet=inlet,
                               **kw)
        self.gate = cav.gate_nodes()
        self.time_s = 0.0

    @property
    def A(self):
        return self.tr.A

    def stats(self):
        return {"advection_substeps": self.tr.substeps, "projections": self.tr.projections}

    def __call__(self, s):
        t0 = time.perf_counter()
        self.tr.step(s.dt, s.u[:, 0], s.L[:, 0], s.filled, gate=self.gate)
        self.time_s += time.perf_counter() - t0


def make_orientation(cav, **kw):
    """The orientation callback of a cavity: :class:`SectionOrientation` (2D) or :class:`VolumeOrientation` (3D)."""
    return (SectionOrientation if cav.dim == 2 else VolumeOrientation)(cav, **kw)


class SectionOrientation:
    """Fill-step callback transporting A (N, 3, 3) on a 2D section.

    Parameters
    ----------
    cav : StokesCavity (2D)
    model, closure, params, inlet : orientation model, closure, parameters, inlet tensor (3, 3).
    settings : dict, optional
        Keywords of :class:`OrientationTransport` (``coupling``, ``tol``, ...).
    """

    def __init__(self, cav, *, model="flow_dependent", closure="ibof", params=None, inlet=None, settings=None):
        if cav.dim != 2:
            raise ValueError(f"{cav.source}: SectionOrientation needs a 2D section; use VolumeOrientation in 3D")
        self.cav = cav
        self.tr = OrientationTransport(cav.mesh.p, cav.mesh.t, 1, model=model, closure=closure,
                                       params=params or {}, inlet=inlet, settings=settings)
        self.gate = cav.gate_nodes()
        self.ax = list(cav.axes)
        self.time_s = 0.0
        self.last = None

    def stats(self):
        return self.tr.stats.as_dict()

    @property
    def A(self):
        """Orientation per node (N, 3, 3)."""
        return self.tr.A[:, 0]

    def __call__(self, s):
        t0 = time.perf_counter()
        self.tr.step(s.dt, s.u[:, :, self.ax], s.L, s.filled, gate=self.gate, potential=s.pressure)
        self.time_s += time.perf_counter() - t0
        self.last = s
