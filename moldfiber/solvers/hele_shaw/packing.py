"""Packing and holding after the fill: a compressible melt (Tait pvT) under a holding pressure.

Once the cavity is full the gate is held at the holding pressure ``p_h(t)`` (a piecewise-linear
profile from the end of fill). The melt keeps flowing in as the cavity melt is compressed and as it
cools and contracts. Integrated over the gap and the control area ``a_i`` of each node, mass
conservation with ``(1/rho) d rho = kappa dp - alpha dT`` (the ``q . grad rho`` terms neglected) is

    C_i dp_i/dt + (K(S) p)_i = E_i,   C_i = a_i int kappa dz,   E_i = a_i int alpha dT/dt dz,

over the molten layers (frozen layers neither flow nor take melt), with ``kappa``, ``alpha`` the
compressibility and expansivity of the Tait model at the layer temperatures and the nodal pressure
(lagged one step; the Tait model is evaluated at ``max(p, 0)``), ``K(S)`` the Hele-Shaw matrix
at the thermal fluidity. Nodes frozen through the gap store no melt but stay unknowns of the flow
(a vanishing storage keeps the system definite), so the triangles that still conduct there pass
melt on and make none; only nodes no conducting triangle reaches keep their pressure (the step's
``unbalanced_flow_m3s`` checks that they make no melt). Molten pockets cut off
from the gate that would go into tension are held at 0 Pa (counted per step in
``zero_pressure_nodes``). Backward Euler in time, Picard on the fluidity; the energy equation takes
each step's flow (:mod:`.energy`) and the orientation transport the step's kinematics
(``FillStep.phase = "pack"``). Packing stops at the end of the profile or when the gate freezes: the
molten share of the gap at the gate nodes falls below ``1 - gate_freeze_fraction``.

The energy equation keeps the melt's volumetric heat capacity constant (the density change of
packing is a few percent), so the heat of the melt packed in is not stored: the energy balance of
fill + packing has a residual of a few percent of the inflow, that of the fill alone is round-off.
"""

import logging
from dataclasses import dataclass

import numpy as np

from moldfiber.physics.pvt import Tait

logger = logging.getLogger(__name__)

#: largest over-packing (relative mass above the full cavity's) taken as the solver's round-off
SHRINKAGE_TOL = 1e-4

__all__ = ["PackingSettings", "pack"]


@dataclass(frozen=True, kw_only=True)
class PackingSettings:
    """Packing and holding (SI units).

    Attributes
    ----------
    pressure_profile : tuple of (t, p)
        Holding pressure at the gate, Pa, piecewise linear in the time since the end of fill, s;
        packing ends at the last time (or earlier when the gate freezes).
    pvt : Tait
    steps : int
        Time steps over the profile.
    gate_freeze_fraction : float
        Frozen share of the gap at the gate (thickness-weighted mean over the gate nodes) at which
        the gate counts as frozen.
    start_substeps : int
        The first step is split into ``start_substeps + 1`` geometric sub-steps
        ``dt/2^m, dt/2^m, dt/2^(m-1), ..., dt/2`` (``m = start_substeps``; they add up to ``dt``, so
        the later steps keep the uniform grid). The switch to the holding pressure is a jump: the
        compression flow it starts decays over the pressure-diffusion time, far shorter than ``dt``,
        and one backward-Euler step over it hands the orientation transport strains of up to ~80
        in one step (21k thermal plate, ``cases/plate_thermal.toml``: 40M rate evaluations and 55
        failed local solves in that 0.25 s step; with the default 5 the same 0.25 s take 6.8M and
        13 fail, the whole packing 13.9M against 45M). 0 turns it off.
    """

    pressure_profile: tuple
    pvt: Tait
    steps: int = 50
    gate_freeze_fraction: float = 0.95
    start_substeps: int = 5

    def __post_init__(self):
        prof = np.asarray(self.pressure_profile, dtype=float)
        if prof.ndim != 2 or prof.shape[1] != 2 or prof.shape[0] < 1 or prof[0, 0] != 0.0 \
                or np.any(np.diff(prof[:, 0]) <= 0) or np.any(prof[:, 1] < 0) or prof[-1, 0] <= 0:
            raise ValueError("packing pressure_profile must be [[0, p0], [t1, p1], ...] with increasing times "
                             f"(s), a last time > 0 and pressures >= 0 (Pa); got {self.pressure_profile!r}")
        if int(self.steps) < 1:
            raise ValueError(f"packing steps must be >= 1, got {self.steps}")
        if int(self.start_substeps) < 0:
            raise ValueError(f"packing start_substeps must be >= 0, got {self.start_substeps}")
        if not 0 < self.gate_freeze_fraction <= 1:
            raise ValueError(f"packing gate_freeze_fraction must be in (0, 1], got {self.gate_freeze_fraction}")

    def step_sizes(self):
        """The time steps over the whole profile: the first one split geometrically, then uniform."""
        dt = self.duration / int(self.steps)
        m = int(self.start_substeps)
        first = [dt / 2 ** m] + [dt / 2 ** j for j in range(m, 0, -1)] if m else [dt]
        return np.array(first + [dt] * (int(self.steps) - 1))

    def holding_pressure(self, t):
        prof = np.asarray(self.pressure_profile, dtype=float)
        return float(np.interp(t, prof[:, 0], prof[:, 1]))

    @property
    def duration(self):
        return float(self.pressure_profile[-1][0])


def _gap_coefficients(state, pvt: Tait, p, dTdt):
    """``C`` (m^3/Pa) and ``E`` (m^3/s) per node over the molten layers."""
    molten = ~state.frozen()
    dz = state.b[:, None] * state.width[None, :]
    pn = np.broadcast_to(np.maximum(p, 0.0)[:, None], state.T.shape)
    kap = pvt.compressibility(state.T, pn)
    alp = pvt.expansivity(state.T, pn)
    C = state.area * np.sum(np.where(molten, kap * dz, 0.0), axis=1)
    E = state.area * np.sum(np.where(molten, alp * dTdt * dz, 0.0), axis=1)
    return C, E, molten


def gate_frozen_fraction(state, gate, gw):
    """Thickness-weighted frozen share of the gap at the gate nodes (weighted by the gate shares)."""
    fr = state.frozen()[gate] @ state.width / 2.0
    return float(np.dot(gw, fr))


def pack(ctx, settings: PackingSettings, *, t0, p0, S, callback=None, step0=0):
    """Run packing and holding from the end of fill (time ``t0``, pressure ``p0``, fluidity ``S``).

    ``ctx`` holds the fill's mesh operators (see :func:`moldfiber.solvers.hele_shaw.solver._fill`). Returns the
    history dict: per step ``time_s``, ``gate_pressure_Pa``, ``gate_flow_m3s``, ``unbalanced_flow_m3s``
    (melt made or lost at nodes held at their pressure: round-off), ``mass_kg`` (the melt in
    the cavity: its mass at the end of fill ``mass0_kg`` plus what came in through the gate, at the
    Tait density of the melt temperature and the holding pressure), ``full_cavity_mass_kg`` (what the
    cavity would hold at its current temperatures and pressures), ``gate_frozen_fraction``,
    ``zero_pressure_nodes``; and ``volumetric_shrinkage`` (``1 - mass / full_cavity_mass`` at the end:
    the contraction packing did not make up for), ``gate_frozen_at_s``, ``end_reason``, ``n_steps``.
    """
    from moldfiber.solvers.hele_shaw.kinematics import step_kinematics

    state, asm, lin, n = ctx["state"], ctx["asm"], ctx["lin"], ctx["n"]
    gate, gw = ctx["gate"], ctx["gw"]
    pvt = settings.pvt
    full = np.ones(n, dtype=bool)
    f = np.ones(n)
    free = full.copy()
    free[gate] = False
    p = p0.copy()
    dts = settings.step_sizes()
    dTdt = np.zeros_like(state.T)
    hist = {"time_s": [], "gate_pressure_Pa": [], "gate_flow_m3s": [], "mass_kg": [], "full_cavity_mass_kg": [],
            "gate_frozen_fraction": [], "zero_pressure_nodes": [], "unbalanced_flow_m3s": [], "gate_frozen_at_s": None,
            "end_reason": "end of the holding profile"}
    t_rel, k = 0.0, 0
    dz = state.b[:, None] * state.width[None, :]

    cav = ~getattr(state, "feed_only", np.zeros(n, dtype=bool))   # the feed's nodes are not the cavity's

    def mass():   # the Tait model is evaluated at max(p, 0): no tension in the melt
        return float(np.sum((cav * state.area)[:, None] * dz * pvt.density(state.T, np.maximum(p, 0.0)[:, None])))

    hist["mass0_kg"] = mass()
    if not (np.isfinite(hist["mass0_kg"]) and hist["mass0_kg"] > 0):
        raise RuntimeError(f"packing: cavity mass at the end of fill {hist['mass0_kg'] * 1e3:.4g} g is not physical: "
                           f"the Tait density at the melt temperature {state.proc.melt_temperature:g} K is outside "
                           "the pvT data's range; check the melt temperature (K)")
    m_in = hist["mass0_kg"]
    from tqdm import tqdm

    bar = tqdm(total=dts.size, disable=not ctx.get("progress", False), desc="packing", unit="step")
    while k < dts.size and t_rel < settings.duration * (1 - 1e-12):
        dt_k = min(dts[k], settings.duration - t_rel)
        p_h = settings.holding_pressure(t_rel + dt_k)
        C, E, molten = _gap_coefficients(state, pvt, p, dTdt)
        # A node frozen through the gap stores no melt (C = 0). Held at its last pressure it would feed
        # its neighbours from nowhere through the triangles that still conduct (21k thermal plate: a
        # 7.5 MPa drop of the holding pressure drew 2.4 cm^3 out through a 95 % frozen gate in
        # 0.25 s), so it stays an unknown of the flow, with a vanishing storage that keeps the system
        # definite; only nodes no conducting triangle reaches keep their pressure.
        C_floor = 1e-9 * float(np.max(C, initial=0.0))
        p_prev = p
        zero = np.zeros(n, dtype=bool)
        solid = None
        for it in range(ctx["picard_max"]):
            Kmat = asm.matrix(S)   # the matrix of this solve (its residual gives the gate flow)
            if solid is None:
                solid = np.abs(Kmat).sum(axis=1).A1 <= 0.0
                C = np.where(solid, 0.0, np.maximum(C, C_floor))
                rhs = C / dt_k * p + E
            M = Kmat + _diag(C / dt_k)
            p_new = _solve_nonnegative(M, rhs, p_prev, gate, p_h, solid, zero, lin)
            G = np.linalg.norm(np.einsum("ei...,eia->e...a", p_new[ctx["t_el"].T], ctx["grads"]), axis=1)
            G = np.maximum(G, 1e-8 * max(G.max(initial=0.0), 1e-300))
            S_new, beta = state.fluid(G, np.arange(G.size))
            w = 1.0 / (1.0 + np.maximum(beta, 0.0))
            S = S ** (1 - w) * S_new ** w
            change = np.max(np.abs(p_new - p)) / max(np.max(np.abs(p_new)), 1e-300)
            p = p_new
            if change < ctx["picard_tol"]:
                break
        hist["zero_pressure_nodes"].append(int(zero.sum()))
        res = Kmat @ p + C / dt_k * (p - p_prev) - E     # nozzle inflow at the gate nodes
        # melt made or lost at nodes held at a pressure other than the gate (0 up to round-off: the
        # nodes frozen through the gap that keep theirs neither conduct nor store)
        held = solid.copy()
        held[gate] = False
        hist["unbalanced_flow_m3s"].append(float(np.abs(res[held]).sum()))
        gate_in = np.zeros(n)
        gate_in[gate] = np.maximum(res[gate], 0.0)
        Q = float(res[gate].sum())
        t = t0 + t_rel
        step = step_kinematics(step0 + k, t, dt_k, f, full, p, S, ctx["t_el"], ctx["grads"], ctx["area_el"],
                               ctx["b_node"], ctx["zeta"], ctx["tab"], ctx["settings"], p_h, Q, n, ctx["ops"],
                               thermal_layers=state.layers(ctx["zeta"], p))
        step = _with_phase(step)
        if callback is not None:
            callback(step)
        T_before = state.T.copy()
        state.advance(dt_k, f=f, A=Kmat, p=p, gate_in=gate_in, wet=full)
        dTdt = (state.T - T_before) / dt_k
        t_rel += dt_k
        k += 1
        gf = gate_frozen_fraction(state, gate, gw)
        bar.update(1)
        hist["time_s"].append(t0 + t_rel)
        hist["gate_pressure_Pa"].append(p_h)
        hist["gate_flow_m3s"].append(Q)
        m_in += Q * dt_k * float(pvt.density(state.proc.melt_temperature, max(p_h, 0.0)))
        hist["mass_kg"].append(m_in)
        hist["full_cavity_mass_kg"].append(mass())
        hist["gate_frozen_fraction"].append(gf)
        _check_physical(hist, t0 + t_rel)
        if gf >= settings.gate_freeze_fraction:
            hist["gate_frozen_at_s"] = t0 + t_rel
            hist["end_reason"] = f"gate frozen ({100 * gf:.0f} % of its gap below the no-flow temperature)"
            logger.info("packing: gate frozen at t = %.4g s", t0 + t_rel)
            break
    bar.close()
    hist["n_steps"] = k
    hist["volumetric_shrinkage"] = 1.0 - hist["mass_kg"][-1] / hist["full_cavity_mass_kg"][-1] if k else 0.0
    sh = hist["volumetric_shrinkage"]
    # a packed cavity holds at most its full mass: to the pressure solves' tolerance (1e-4 relative) above it
    if not -SHRINKAGE_TOL <= sh < 1.0:
        raise RuntimeError(f"packing: volumetric shrinkage {100 * sh:.4g} % outside [0, 100) % (mass "
                           f"{hist['mass_kg'][-1] * 1e3:.4g} g, full cavity {hist['full_cavity_mass_kg'][-1] * 1e3:.4g} "
                           "g): the settings are outside the model's range; check the melt temperature (K), the "
                           "flow rate (m^3/s) and the holding pressure (Pa)")
    return hist, p, S


def _check_physical(hist, t):
    """The cavity mass and the melt density must stay positive and finite (a RuntimeError names them)."""
    m, full = hist["mass_kg"][-1], hist["full_cavity_mass_kg"][-1]
    if not (np.isfinite(m) and m > 0 and np.isfinite(full) and full > 0):
        raise RuntimeError(f"packing: cavity mass {m * 1e3:.4g} g (full cavity {full * 1e3:.4g} g, at the end of fill "
                           f"{hist['mass0_kg'] * 1e3:.4g} g) at t = {t:.4g} s is not physical; check the melt "
                           "temperature (K), the flow rate (m^3/s) and the holding pressure (Pa)")


def _solve_nonnegative(M, rhs, p_prev, gate, p_h, solid, zero, lin):
    """``M p = rhs`` on the molten nodes with ``p = p_h`` at the gate, ``p = p_prev`` on nodes frozen
    through the gap, and ``p >= 0``: a pocket that would go into tension (cut off from the gate, its melt
    contracting) is held at 0 Pa instead (active set: ``zero``, updated in place; the melt there
    shrinks away from the mold, which the model does not follow)."""
    n = rhs.size
    for _ in range(50):
        fixed = solid | zero
        fixed[gate] = True
        pd = np.where(solid, p_prev, 0.0)
        pd[gate] = p_h
        free = ~fixed
        key = np.packbits(fixed).tobytes()
        if key != getattr(lin, "_packing_key", None):   # a new node set: new factors / hierarchy
            lin.new_system()
            lin._packing_key = key
        p = pd.copy()
        if free.any():
            p[free] = lin.solve(M[free][:, free], (rhs - M @ pd)[free])
        neg = free & (p < 0.0)
        if not neg.any():
            return p
        zero |= neg
    raise RuntimeError("packing: the non-negative pressure set did not settle in 50 passes")


def _diag(v):
    import scipy.sparse as sp

    return sp.diags(v, format="csr")


def _with_phase(step):
    import dataclasses

    return dataclasses.replace(step, phase="pack")
