"""The thermal state of a fill: layer temperatures, frozen layers, the energy balance.

:class:`ThermalState` is what :func:`moldfiber.solvers.hele_shaw.fill` carries when it is given a
:class:`ThermalProcess`: the temperature of every node and gap-wise layer, lagged by one step in
the flow (the pressure of a step uses the temperatures at its start; the energy equation of the
step uses its flow, :mod:`.energy`). It supplies the fluidity of the Picard iteration
(:func:`.thermal.element_fluidity`), the layer kinematics of the :class:`FillStep`
(:func:`.thermal.layer_profiles`: frozen layers have no velocity and no velocity gradient) and the
energy bookkeeping: heat into the mold, viscous dissipation, enthalpy brought in at the gate and
heat stored in the melt, all relative to the mold temperature, J.
"""

import time
from dataclasses import dataclass

import numpy as np

from moldfiber.solvers.hele_shaw.energy import ThermalMaterial, energy_step, inflow_edges
from moldfiber.solvers.hele_shaw.gapwise import assemble_layers
from moldfiber.solvers.hele_shaw.thermal import (
    fluidity_from_factors,
    layer_profiles,
    make_gap_rheology,
    upper_rate_factors,
)

__all__ = ["ThermalProcess", "ThermalState"]


@dataclass(frozen=True, kw_only=True)
class ThermalProcess:
    """Thermal settings of a fill (SI units).

    Attributes
    ----------
    material : ThermalMaterial
    melt_temperature : float
        Temperature of the melt entering at the gate, K.
    mold_temperature : float
        Mold wall temperature, K.
    htc : float
        Heat-transfer coefficient melt-mold, W/(m^2 K); ``inf``: the melt touches the mold at its
        temperature.
    viscous_heating : bool
        Include ``eta gamma_dot^2``.
    """

    material: ThermalMaterial
    melt_temperature: float
    mold_temperature: float
    htc: float = float("inf")
    viscous_heating: bool = True

    def __post_init__(self):
        for k in ("melt_temperature", "mold_temperature"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"thermal process: {k} must be a positive temperature (K), got {v!r}")
        if not self.htc > 0:
            raise ValueError(f"thermal process: htc must be positive (W/(m^2 K)) or inf, got {self.htc!r}")


class ThermalState:
    """Layer temperatures of a cavity and the energy bookkeeping of its fill.

    Parameters
    ----------
    cavity : moldfiber.io.mesh.CavityMesh
    viscosity : moldfiber.physics.rheology.Viscosity
        ``newtonian`` or ``cross_wlf`` (its constants; the temperature comes from here).
    process : ThermalProcess
    n_layers : int
    """

    def __init__(self, cavity, viscosity, process: ThermalProcess, n_layers):
        self.proc = process
        self.mat = process.material
        self.rh = make_gap_rheology(viscosity, self.mat.no_flow_temperature)
        self.K = int(n_layers)
        n = cavity.n_nodes
        self.t_el = cavity.mesh.t
        self.b_el = 0.5 * cavity.thickness
        self.b = 0.5 * cavity.nodal_thickness()
        # the feed's line elements (sprue, runners) are isothermal at the melt temperature: their nodes
        # are not solved, and the melt they deliver enters the cavity's nodes at the melt temperature
        on_tri = np.zeros(n, dtype=bool)
        on_tri[np.unique(cavity.mesh.t)] = True
        self.feed_only = ~on_tri
        w = cavity.element_areas() * cavity.thickness / 3.0
        self.V_cav = np.bincount(cavity.mesh.t.ravel(), weights=np.repeat(w[None, :], 3, 0).ravel(), minlength=n)
        self.area = np.where(on_tri, self.V_cav / (2.0 * self.b), 1.0)
        # the feed's share of the control volume of a cavity node its line elements end at (filled with
        # melt at the melt temperature: no part of the cavity's energy)
        self.feed_share = np.where(on_tri, cavity.nodal_volumes() - self.V_cav, 0.0)
        self.T = np.full((n, self.K), float(process.melt_temperature))
        self.width = np.diff(-np.cos(np.pi * np.arange(self.K + 1) / self.K))   # cell widths, zeta units
        edges = -np.cos(np.pi * np.arange(self.K + 1) / self.K)
        self.upper_width = np.diff(np.maximum(edges, 0.0))[self.K // 2:]   # upper half cells, zeta units
        self.rhoc = self.mat.density * self.mat.heat_capacity
        import scipy.sparse as sp

        ne = self.t_el.shape[1]
        self._avg = sp.csr_matrix((np.full(3 * ne, 1.0 / 3.0), (np.tile(np.arange(ne), 3), self.t_el.ravel())),
                                  shape=(ne, n))   # nodal -> triangle mean
        self.p_el = np.zeros(ne)
        self.T_el = self._element_T()
        self._el_dirty = False
        a_melt = float(self.rh.rate_factor(process.melt_temperature))
        self.S_melt = 2.0 * self.b_el**3 * a_melt / 3.0   # Newtonian fluidity at eta0(T_melt), m^3/(Pa s)
        self.frozen_elements = 0
        self.end_of_fill = None   # energy balance at the end of the fill (set by the fill loop)
        self.wall_J = 0.0
        self.dissipation_J = 0.0
        self.inflow_J = 0.0
        self.stored0_J = 0.0
        self.time_s = 0.0   # simulated time of the energy steps, s
        self.wall_s = 0.0   # wall time of the energy steps, s
        self._last = None   # (heating, phi) of the current step's kinematics

    # ------------------------------------------------------------------ flow side
    def _element_T(self):
        T_el = self._avg @ self.T
        # the rate factors of the triangles' layers, fixed over a step's Picard iterations
        self.a_el = upper_rate_factors(T_el, self.rh, self.p_el)
        return T_el

    def fluid(self, G, elements):
        """Fluidity and its exponent on ``elements`` at the current temperatures (for Picard).

        A triangle frozen through the gap has no fluidity; it keeps ``1e-8`` of the Newtonian
        fluidity at the melt temperature so that the pressure system stays regular (its flow is
        then negligible: ``frozen_elements`` counts such triangles).
        """
        if self._el_dirty:
            self.T_el = self._element_T()
            self._el_dirty = False
        S, beta = fluidity_from_factors(G, self.b_el[elements], self.a_el[elements], self.rh, self.K)
        floor = 1e-8 * self.S_melt[elements]
        low = S < floor
        self.frozen_elements = int(low.sum())
        return np.where(low, floor, S), np.where(low, 0.0, beta)

    def frozen(self):
        """(n, K) bool: layers below the no-flow temperature (symmetrised like the flow)."""
        Ts = 0.5 * (self.T + self.T[:, ::-1])
        return Ts < self.mat.no_flow_temperature

    def profiles(self, grad_p, wet, p):
        """Layer shear rates, speeds, heating and flow shares at the nodes (lagged temperatures)."""
        G = np.linalg.norm(grad_p, axis=1)
        S, gd, speed, heat = layer_profiles(G, self.b, self.T, self.rh, p=p, nodes=np.flatnonzero(wet & (G > 0)))
        dz = self.b[:, None] * self.width[None, :]
        flow = speed * dz
        tot = flow.sum(axis=1)
        phi = np.where(tot[:, None] > 0, flow / np.where(tot > 0, tot, 1.0)[:, None], 1.0 / self.K)
        if not self.proc.viscous_heating:
            heat = np.zeros_like(heat)
        self._last = (heat, phi)
        return G, S, gd, speed

    def layers(self, zeta, p):
        """The ``layers`` callable of :func:`.kinematics.step_kinematics` for this step."""

        def fn(gp, q, dq, wet, normal):
            G, S, gd, speed = self.profiles(gp, wet, p)
            n = G.size
            den = S * G
            # the shear rates and the heating follow from the nodal gradient and temperatures; where the
            # flow |q| recovered from the triangles is smaller than S G (next to triangles frozen through
            # the gap, whose fluidity is floored while the node's core is still molten) they are scaled to
            # the flow, so that du/dz = q dF/dz and the dissipation is q . (-grad p)
            qn = np.linalg.norm(q, axis=1)
            r = np.where(den > 0, np.minimum(qn / np.where(den > 0, den, 1.0), 1.0), 1.0)
            gd = gd * r[:, None]
            self._last = (self._last[0] * r[:, None], self._last[1])
            F = np.where(den[:, None] > 0, speed / np.where(den > 0, den, 1.0)[:, None], 0.0)   # 1/m
            u = np.empty((n, self.K, 3))
            L = np.empty((n, self.K, 3, 3))
            u[:], L[:] = 0.0, 0.0
            assemble_layers(F, gd * np.sign(zeta)[None, :], np.ascontiguousarray(q), np.ascontiguousarray(dq),
                            np.ascontiguousarray(gp), normal, np.arange(n), u, L)
            gam = np.where(wet, gd[:, self.K // 2:] @ self.upper_width, 0.0)   # (1/b) int_0^b gamma_dot dz
            extra = dict(temperature=self.T.copy(), frozen=self.frozen() & wet[:, None])
            return u, L, gam, extra

        return fn

    # ------------------------------------------------------------------ energy side
    def stored(self, f):
        """Heat stored in the melt relative to the mold temperature, J."""
        dz = self.b[:, None] * self.width[None, :]
        fc = np.where(self.feed_only, 0.0, f)
        return float(self.rhoc * np.sum(fc[:, None] * self.area[:, None] * dz * (self.T - self.proc.mold_temperature)))

    def advance(self, dt, *, f, A, p, gate_in, wet, count_inflow=True):
        """One energy step over ``dt`` (s) with the step's flow: pressure matrix ``A``, pressure
        ``p`` (Pa), nozzle inflow ``gate_in`` (n,) m^3/s; ``f`` the fill fractions at the step start.
        With a feed ``A`` is the triangles' matrix and ``gate_in`` holds the melt the feed delivers to
        the cavity's nodes; ``count_inflow=False`` leaves its energy to :meth:`overflow` (the part
        that fills the entry nodes' feed share is the feed's)."""
        w0 = time.perf_counter()
        n = f.size
        gate_in = np.where(self.feed_only, 0.0, gate_in)
        if self._last is None:
            self.profiles(np.zeros((n, 3)), wet, p)
        heat, phi = self._last
        inflow = inflow_edges(A, p, n)
        ip, src, fl = inflow
        net = np.bincount(np.repeat(np.arange(n), np.diff(ip)), weights=fl, minlength=n)
        self._net_m3 = dt * (net - np.bincount(src, weights=fl, minlength=n) + gate_in)
        order = np.argsort(-p, kind="stable")
        T_ref = self.proc.mold_temperature
        self.T, q_wall = energy_step(self.T, dt, f=f, b=self.b, area=self.area, material=self.mat, T_mold=T_ref,
                                     htc=self.proc.htc, heating=heat, inflow=inflow, phi=phi, gate_in=gate_in,
                                     T_inlet=self.proc.melt_temperature, order=order,
                                     solve=None if not self.feed_only.any() else
                                     ((f > 0) | (np.diff(ip) > 0) | (gate_in > 0)) & ~self.feed_only)
        dz = self.b[:, None] * self.width[None, :]
        self.wall_J += dt * float(q_wall.sum())
        self.dissipation_J += dt * float(np.sum(np.where(self.feed_only, 0.0, f)[:, None] * self.area[:, None] * dz
                                                * heat))
        if count_inflow:   # (a fill through a feed: counted by the cavity's fill, :meth:`overflow`)
            self.inflow_J += dt * self.rhoc * float(gate_in.sum()) * (self.proc.melt_temperature - T_ref)
        self.time_s += dt
        self.p_el = self._avg @ p
        self._el_dirty = True   # triangle temperatures and rate factors, recomputed when next needed
        self._last = None
        self.wall_s += time.perf_counter() - w0

    def overflow(self, f_old, f_new, V):
        """Move the heat of the melt the front advance passed on (:func:`.front.advance`).

        The volume that overflows a node filling within the step reaches its non-full neighbours
        there, not through the step's pressure field: the energy step left it in the node that
        overflowed (``dt`` times its net inflow). Its heat, at the mean temperature of the
        overflowing nodes' gap (weighted by their overflow), goes to the nodes that took it, so
        that the stored heat matches the fill fractions exactly.
        """
        if getattr(self, "_net_m3", None) is None:
            return
        if self.feed_only.any():   # the cavity's share of the control volumes (the feed's is not solved)
            V = self.V_cav
            # (a fill through a feed: advance() was called with count_inflow=False)
            # what the feed delivered to an entry node and filled the node's feed share came in at the melt
            # temperature and stays in the feed: not the cavity's inflow
            share = self.feed_share * (f_new - f_old)
            self._net_m3 = self._net_m3 - share
            # the cavity takes in what it fills (it has no outlet), at the melt temperature
            self.inflow_J += self.rhoc * float(np.dot(self.V_cav, f_new - f_old)) * (
                self.proc.melt_temperature - self.proc.mold_temperature)
        m = (f_new - f_old) * V - self._net_m3   # > 0: received overflow, < 0: passed it on, m^3
        m[self.feed_only] = 0.0
        self._net_m3 = None
        give, take = m < 0, m > 0
        if not (give.any() and take.any()):
            return
        Tm = self.T @ self.width / 2.0           # thickness-mean temperature, K
        T_d = float(np.sum(-m[give] * Tm[give]) / np.sum(-m[give]))
        kept = np.maximum(f_new - np.divide(m, V, out=np.zeros_like(m), where=V > 0), 0.0)     # fill fraction the energy step's temperature belongs to
        i = np.flatnonzero(take)
        self.T[i] = (kept[i, None] * self.T[i] + (m[i] / V[i])[:, None] * T_d) / f_new[i, None]
        self._el_dirty = True

    def balance(self, f):
        """Energy balance so far, J: ``stored - stored0`` against ``inflow + dissipation - wall``."""
        stored = self.stored(f) - self.stored0_J
        source = self.inflow_J + self.dissipation_J - self.wall_J
        return {"stored_change_J": stored, "inflow_J": self.inflow_J, "dissipation_J": self.dissipation_J,
                "wall_J": self.wall_J, "residual_J": stored - source,
                "relative_residual": (stored - source) / max(abs(self.inflow_J), abs(self.wall_J), 1e-300)}
