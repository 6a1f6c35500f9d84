"""Stokes filling on a fixed mesh: control-volume fill fraction, exact mass balance.

Two ways to treat the unfilled part (``StokesSettings.domain``):

* ``"melt"`` (3D default): Stokes is solved on the melt only, the elements with a full
  vertex (and those at the gate), a band one element wide around the full nodes.
  The open (not full) nodes are a free surface at ``p = 0``, as the Hele-Shaw front
  has it: their pressure dofs and continuity rows are dropped, the band's outer
  facets are traction-free, the velocity dofs outside the band are zero. Every
  element of a full node is in the band, so continuity holds against the P1 test
  function of every full node, and the pairwise fluxes below balance there exactly
  as on the whole cavity. The system starts tiny and has no air/melt viscosity
  contrast, which is what made the iterative solvers stall. Walls are no-slip where
  all their vertices are full, free-slip (penalty on ``u.n``) before.
* ``"cavity"`` (section default): the whole cavity is solved every step; melt and air are one generalized-Newtonian
  fluid whose viscosity at a quadrature point is ``eta_melt(gamma_dot) (phi + (1 - phi) r)``,
  ``phi`` the P1 interpolant of the nodal fill fraction and ``r`` the air/melt
  viscosity ratio (``StokesSettings.air_ratio``). The air leaves the cavity through
  the walls the melt has not reached: a wall facet is no-slip once all its
  vertices are full, before that it is traction-free (the air at ``p = 0``, as the
  Hele-Shaw front has it); ``vent`` facets stay open. The gate is a set inflow
  velocity (plug profile, zero on the gate's rim).

The fill fraction is carried by the flow with the control-volume donor-acceptor
scheme of the Hele-Shaw solver (:mod:`moldfiber.solvers.hele_shaw.front`): the Taylor-Hood
velocity is divergence-free against every P1 pressure test function, so the
element fluxes ``a_ei = int_e u . grad N_i`` split into antisymmetric pairwise
fluxes ``f_ij = (a_ej - a_ei) / (d + 1)`` between the vertices of an element that
balance at every node. Full nodes give melt to the non-full nodes downstream of
them; these inflows are scaled to the injected rate, overflow is passed on, and
``sum f_i V_i`` equals the injected volume to round-off. The fill fraction stays
in [0, 1] and the front is one control volume wide.

Fountain flow and the skin come by themselves: the melt behind the front moves
fastest in the core, reaches the front and turns to the walls.
"""

import logging
import time
from dataclasses import dataclass

import numpy as np

from moldfiber.physics.flowtype import manas_zloczower
from moldfiber.solvers.hele_shaw import front as fr
from moldfiber.solvers.stokes.flow import StokesSystem, picard
from moldfiber.solvers.record import FillResult, FillStep
from moldfiber.solvers.stokes.geometry import Geometry, melt_inflow, nodal_kinematics

logger = logging.getLogger(__name__)

__all__ = ["StokesSettings", "stokes_fill", "DOMAINS"]

DOMAINS = ("auto", "melt", "cavity")


@dataclass(frozen=True, kw_only=True)
class StokesSettings:
    """Numerical settings of the Stokes fill.

    Attributes
    ----------
    steps : int
        Target steps per fill (volume per step ``cavity / steps``, at most ``growth`` times the
        volume injected so far).
    growth : float
    air_ratio : float
        Viscosity of the air phase relative to the melt's at the same shear rate.
    min_shear_rate : float
        Shear rate floor (1/s) of the viscosity law (a power law has no zero-shear limit).
    picard_tol, picard_max : float, int
        Generalized-Newtonian iteration per step (:func:`.flow.picard`: relative change of the
        viscosity), warm-started from the last step's velocity. On the plate section (Cross-WLF)
        1e-2 saved 40 % of the solves but moved the final gate pressure by 1.7 %; 1e-3 by < 0.1 %.
    linear_solver : {"auto", "direct", "gmres", "minres"}
    solver_tol : float
        Relative residual of GMRES or MINRES.
    max_steps : int
    slip_penalty : float
        Penalty of the free-slip condition on the walls the melt has not reached, relative to
        ``eta / h`` of the wall element.
    domain : {"auto", "melt", "cavity"}
        Solve the melt and a one-element band (``"melt"``) or the whole cavity with an air
        phase (``"cavity"``); ``"auto"``: melt in 3D, cavity on sections (where the fountain
        flow was validated against the two-phase solution).
    """

    steps: int = 50
    growth: float = 0.25
    air_ratio: float = 1.0e-3
    min_shear_rate: float = 1.0e-2
    picard_tol: float = 1.0e-3
    picard_max: int = 20
    linear_solver: str = "auto"
    solver_tol: float = 1.0e-6
    max_steps: int = 100000
    slip_penalty: float = 1.0e3
    domain: str = "auto"


def stokes_fill(cav, viscosity, *, flow_rate, settings=StokesSettings(), callback=None, progress=False):
    """Fill ``cav`` at a set rate with a generalized-Newtonian melt (isothermal Stokes, two phases).

    Parameters
    ----------
    cav : moldfiber.solvers.stokes.StokesCavity
    viscosity : moldfiber.physics.rheology.Viscosity
    flow_rate : float
        Injection rate: m^3/s in 3D, m^2/s per unit width for a section.
    settings : StokesSettings
    callback : callable, optional
        Called with each :class:`moldfiber.solvers.record.FillStep` (one layer).
    progress : bool
        tqdm bar of the filled fraction.
    """
    from threadpoolctl import threadpool_limits
    from tqdm import tqdm

    if not (np.isfinite(flow_rate) and flow_rate > 0):
        raise ValueError(f"flow rate must be positive (m^3/s, or m^2/s for a section), got {flow_rate}")
    st = settings
    if st.domain not in DOMAINS:
        raise ValueError(f"unknown Stokes domain {st.domain!r}; valid: {', '.join(DOMAINS)}")
    melt_only = st.domain == "melt" or (st.domain == "auto" and cav.dim == 3)
    wall0 = time.perf_counter()
    S = StokesSystem(cav.mesh)
    geo = Geometry(cav, S)
    m, t, n = cav.mesh, cav.mesh.t, cav.n_nodes
    V = cav.nodal_volumes()
    V_total = V.sum()
    f = np.zeros(n)
    fill_time = np.full(n, np.nan)
    active = np.ones(n, dtype=bool)
    res = FillResult(unknowns=S.Nu + S.Np)
    gate_nodes = cav.gate_nodes()
    newtonian = viscosity.law == "newtonian"
    gmin = st.min_shear_rate
    injected, time_s, k = 0.0, 0.0, 0
    u_prev, p_prev, Q_last = None, None, None
    gate_el = np.any(np.isin(t, gate_nodes), axis=0)
    bar = tqdm(total=100.0, disable=not progress, unit="%", desc="stokes fill",
               bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} % [{elapsed}<{remaining}]")
    with threadpool_limits(limits=1, user_api="blas"):
        while np.any(f < 1.0) and k < st.max_steps:
            done = fr.finish_round_off(f, V, f < 1.0, V_total, fill_time, time_s)
            if done is not None:   # not one more solve with a few open nodes at p = 0 (on the housing
                f, left = done     # that step took 28.2 MPa at the gate against 12.4 before it)
                res.max_mass_error = max(res.max_mass_error, left / max(injected, 1e-300))
                break
            full = f >= 1.0
            if melt_only:
                act = gate_el | np.any(full[t], axis=0)
                scale = np.repeat(act[:, None].astype(float), geo.dx.shape[1], axis=1)
            else:
                phi = np.clip(S.nodal_to_qp(f), 0.0, 1.0)
                scale = phi + (1.0 - phi) * st.air_ratio

            def eta_of(g):
                return viscosity.viscosity(np.maximum(g, gmin)) * scale

            is_closed = np.all(full[m.facets[:, geo.walls]], axis=0) & ~geo.is_sym
            closed = geo.walls[is_closed]
            open_bc = melt_only or np.any(geo.is_vent & ~is_closed)
            ts = time.perf_counter()
            if open_bc:
                noslip = S.ub.get_dofs(facets=closed).all() if closed.size else np.zeros(0, int)
                D = np.union1d(np.union1d(geo.gate_dofs, noslip), geo.sym_dofs)
                # dry walls slip (u.n = 0 by a penalty ~ 1e3 eta / h), open vents are traction-free
                eta_w = viscosity.viscosity(np.array([max(gmin, 1.0)]))[0] * scale[geo.wall_el].mean(axis=1)
                beta = np.where(is_closed | geo.is_vent | geo.sym_exact, 0.0, st.slip_penalty * eta_w / geo.h_f)
                kw = dict(values=geo.gate_values * flow_rate, method=st.linear_solver, rtol=st.solver_tol,
                          reuse_amg=True)
                if melt_only:  # outside the band u = 0; the open nodes are at p = 0; vents are walls
                    beta = np.where(is_closed | geo.sym_exact, 0.0, st.slip_penalty * eta_w / geo.h_f)
                    D = np.union1d(D, np.flatnonzero(~geo.in_band(act)))
                    kw.update(p_fixed=~full, x0=None if u_prev is None else (u_prev, p_prev))
                kw.update(dirichlet=D, extra=geo.slip(beta))
                sol = picard(S, eta_of, tol=st.picard_tol, max_iter=1 if newtonian else st.picard_max,
                             u0=u_prev, **kw)
                res.n_solves += sol.info.get("picard", 1)
                res.linear_iterations += sol.iterations
                res.max_linear_residual = max(res.max_linear_residual, sol.info.get("residual", 0.0))
                u_prev, p_prev = sol.u, sol.p
                u_int = S.velocity_integral(sol.u)
                Q_raw = melt_inflow(geo, t, u_int, full, gate_nodes)
                Q = fr.inflow(Q_raw, ~full, flow_rate)
                Q_last = Q
            else:  # trapped air: no open boundary is left; fill the rest as the last step did
                if Q_last is None:
                    raise RuntimeError(f"{cav.source}: no open boundary (vent or unreached wall) at the start")
                logger.warning("no open wall left at %.1f %% filled: the last nodes fill with the last flow split",
                               100 * np.dot(f, V) / V_total)
                Q = fr.inflow(np.where(full, 0.0, np.maximum(Q_last, 0.0) + 1e-30 * V), ~full, flow_rate)
            res.solve_time_s += time.perf_counter() - ts
            p_gate = float(np.mean(sol.p[gate_nodes]))
            dV = min(V_total / st.steps, st.growth * max(injected, 1e-4 * V_total))
            dt = _step(f, V, Q, flow_rate, dV)
            if not Q.sum() > 0 or not np.isfinite(dt):
                raise RuntimeError(f"{cav.source}: no melt flows into the open nodes at t = {time_s:.4g} s "
                                   f"({100 * np.dot(f, V) / V_total:.1f} % filled)")
            if callback is not None:
                tk = time.perf_counter()
                u3, L3 = nodal_kinematics(geo, S, cav, sol.u, f)
                fields = (u3[:, None, :], L3[:, None], manas_zloczower(L3)[:, None])
                step = FillStep(index=k, time=time_s, dt=dt, fill=f.copy(), filled=full, wet=f > 0,
                                pressure=sol.p.copy(), gate_pressure=p_gate, flow_rate=flow_rate,
                                layers=lambda fields=fields: fields, velocity_dofs=sol.u)
                res.kinematics_time_s += time.perf_counter() - tk
                callback(step)
            f, time_s, injected, vol = fr.fill_step(f, V, Q, dt, geo.W, active, t=time_s, inflow=flow_rate,
                                                    injected=injected, fill_time=fill_time, res=res)
            k += 1
            res.gate_pressure_Pa.append(p_gate)
            bar.update(min(vol / V_total * 100, 100.0) - bar.n)
    bar.close()
    res.n_steps, res.fill, res.fill_time = k, f, fill_time
    res.filled_fraction = float(np.dot(f, V) / V_total)
    res.short_shot = bool(np.any(f < 1.0))
    res.fill_time_s = time_s if not res.short_shot else float("nan")
    res.max_pressure_Pa = max(res.gate_pressure_Pa, default=0.0)
    res.wall_time_s = time.perf_counter() - wall0
    logger.info("stokes fill: %d steps, %d solves, %.2f s (solve %.2f s)", k, res.n_solves, res.wall_time_s,
                res.solve_time_s)
    if res.max_linear_residual > 1e-2:  # the scaled residual of GMRES or MINRES (flow.StokesSystem._krylov)
        logger.warning("the iterative solver reached a relative residual of %.1e only (asked %.1e)", res.max_linear_residual,
                       st.solver_tol)
    return res


def _step(f, V, Q, total, dV):
    """Step length (s): the target volume, at least one control volume full, not past the fill end."""
    open_ = f < 1.0
    dt_min = float(np.min(fr.time_to_fill(f[open_], V[open_], Q[open_]), initial=np.inf))
    remaining = float(np.dot(1.0 - f[open_], V[open_]))
    return min(max(dt_min, dV / total), remaining / total)
