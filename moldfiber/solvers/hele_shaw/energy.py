"""Gap-wise energy equation on the layers of every node, one implicit step over the whole mesh.

Per unit area at node ``i`` and layer ``k`` (cell thickness ``dz_k``, fill fraction ``f_i`` at the
step start, ``rho c`` the volumetric heat capacity):

    rho c dz_k [ f_i (T_ik - T_ik^old)/dt + sum_j w_jik (T_ik - T_jk) ]
        = f_i [ d/dz (k dT/dz) ]_k dz_k + f_i dz_k Phi_ik

* conduction through the gap between layer centres; at each wall the series resistance of the
  half cell and a heat-transfer coefficient ``htc`` to the mold at ``T_mold`` (``htc = inf``:
  the wall is at the mold temperature);
* convection along the layers, first-order upwind in advective form: ``w_jik = phi_jk F_ji / a_i``
  (m/s) with ``F_ji`` the gap flow from node ``j`` into node ``i`` (m^3/s, from the P1 pressure
  matrix), ``phi_jk`` the share of layer ``k`` in the flow leaving ``j`` and ``a_i`` the node's
  control area (m^2); the melt entering at the gate brings ``T_inlet``;
* convection across the layers, upwinded between cells: the gap-wise flow that closes each layer's
  mass balance (the layer shares of the flow change from node to node as the viscosity profile
  changes, and a front node fills uniformly across the gap), so that the scheme conserves energy;
* viscous heating ``Phi = eta gamma_dot^2`` (W/m^3).

Flow runs from high to low pressure, so the upwind system is block lower triangular in the order of
descending pressure: one sweep in that order, a tridiagonal solve in z per node, solves it exactly
(implicit in time, unconditionally stable, monotone). A node that is reached in this step (``f_i = 0``)
takes the cup-mixing temperature of its inflow in every layer: the fountain flow at the front lays
the bulk melt against the walls.
"""

from dataclasses import dataclass

import numpy as np

from moldfiber.jit import jit

__all__ = ["ThermalMaterial", "inflow_edges", "energy_step"]


@dataclass(frozen=True, kw_only=True)
class ThermalMaterial:
    """Thermal data of a melt (SI units).

    Attributes
    ----------
    density : float
        Melt density, kg/m^3 (the heat capacity per volume is ``density * heat_capacity``).
    heat_capacity : float
        Specific heat, J/(kg K).
    conductivity : float
        Thermal conductivity, W/(m K).
    no_flow_temperature : float
        Below this temperature a layer is frozen, K.
    """

    density: float
    heat_capacity: float
    conductivity: float
    no_flow_temperature: float

    def __post_init__(self):
        for k in ("density", "heat_capacity", "conductivity", "no_flow_temperature"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"thermal material: {k} must be a positive number (SI units), got {v!r}")

    @property
    def diffusivity(self):
        """``k / (rho c)``, m^2/s."""
        return self.conductivity / (self.density * self.heat_capacity)


def inflow_edges(A, p, n):
    """Gap flows into each node from its upstream neighbours, as CSR arrays.

    ``A`` is the P1 pressure matrix ``sum_e c_e S_e K0_e`` (zero row sums) and ``p`` the pressure
    (Pa): the flow from ``j`` to ``i`` is ``-A_ij (p_j - p_i)`` (m^3/s). Only pairs with
    ``p_j > p_i`` and a positive flow are kept (the flow of obtuse-angle couplings against the
    pressure gradient is dropped), so every upstream node comes earlier in descending pressure.

    Returns
    -------
    indptr : (n + 1,) int64;  src : (m,) int64 upstream nodes;  flow : (m,) m^3/s
    """
    C = A.tocoo()
    i, j, a = C.row, C.col, C.data
    fl = -a * (p[j] - p[i])
    keep = (i != j) & (p[j] > p[i]) & (fl > 0)
    i, j, fl = i[keep], j[keep], fl[keep]
    o = np.argsort(i, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(i, minlength=n), out=indptr[1:])
    return indptr, j[o].astype(np.int64), fl[o]


@jit
def _energy_kernel(order, solve, indptr, src, flow, out, phi, gate_in, T_in, T_old, f, b, area, zeta, edges, rhoc,
                   kc, T_mold, r_wall, heating, dt, T, q_wall):
    n, K = T.shape
    dl = np.empty(K)
    lo = np.empty(K)
    di = np.empty(K)
    up = np.empty(K)
    rhs = np.empty(K)
    zc = np.empty(K)
    for m in range(order.size):
        i = order[m]
        if not solve[i]:
            continue
        bi = b[i]
        fi = f[i]
        win = 0.0
        for e in range(indptr[i], indptr[i + 1]):
            win += flow[e]
        win += gate_in[i]
        if fi <= 0.0:
            # reached this step: the cup-mixing temperature of the inflow, in every layer
            if win <= 0.0:
                continue
            num = 0.0
            den = 0.0
            for e in range(indptr[i], indptr[i + 1]):
                j = src[e]
                for k in range(K):
                    num += flow[e] * phi[j, k] * T[j, k]
                    den += flow[e] * phi[j, k]
            num += gate_in[i] * T_in
            den += gate_in[i]
            tm = num / den if den > 0.0 else T_in
            for k in range(K):
                T[i, k] = tm
            q_wall[i] = 0.0
            continue
        for k in range(K):
            zc[k] = bi * zeta[k]
        # gap-wise flow closing each layer's balance: layer inflow minus outflow minus the layer's
        # share (by thickness) of the node's net inflow, the fill of a front node
        net = win - out[i]
        for k in range(K):
            d = gate_in[i] * phi[i, k] - out[i] * phi[i, k] - net * (edges[k + 1] - edges[k]) / 2.0
            for e in range(indptr[i], indptr[i + 1]):
                d += flow[e] * phi[src[e], k]
            dl[k] = d
        for k in range(K):
            dz = bi * (edges[k + 1] - edges[k])
            d = rhoc * dz * fi / dt
            r = d * T_old[i, k] + fi * dz * heating[i, k]
            for e in range(indptr[i], indptr[i + 1]):
                w = flow[e] * phi[src[e], k] / area[i]
                d += rhoc * w
                r += rhoc * w * T[src[e], k]
            if gate_in[i] > 0.0:
                w = gate_in[i] * phi[i, k] / area[i]
                d += rhoc * w
                r += rhoc * w * T_in
            lo[k] = 0.0
            up[k] = 0.0
            if k > 0:
                g = fi * kc / (zc[k] - zc[k - 1])
                d += g
                lo[k] = -g
            else:
                g = fi / ((zc[0] + bi) / kc + r_wall)
                d += g
                r += g * T_mold
            if k < K - 1:
                g = fi * kc / (zc[k + 1] - zc[k])
                d += g
                up[k] = -g
            else:
                g = fi / ((bi - zc[K - 1]) / kc + r_wall)
                d += g
                r += g * T_mold
            di[k] = d
            rhs[k] = r
        wz = 0.0   # gap-wise flow through the top of cell k, m^3/s (upwards > 0); 0 at the bottom wall
        for k in range(K - 1):
            wz += dl[k]
            c = rhoc * abs(wz) / area[i]
            if wz > 0.0:      # from cell k into k + 1
                di[k + 1] += c
                lo[k + 1] -= c
            elif wz < 0.0:    # from cell k + 1 into k
                di[k] += c
                up[k] -= c
        # Thomas algorithm (diagonally dominant)
        for k in range(1, K):
            w = lo[k] / di[k - 1]
            di[k] -= w * up[k - 1]
            rhs[k] -= w * rhs[k - 1]
        T[i, K - 1] = rhs[K - 1] / di[K - 1]
        for k in range(K - 2, -1, -1):
            T[i, k] = (rhs[k] - up[k] * T[i, k + 1]) / di[k]
        g0 = 1.0 / ((zc[0] + bi) / kc + r_wall)
        g1 = 1.0 / ((bi - zc[K - 1]) / kc + r_wall)
        q_wall[i] = fi * area[i] * (g0 * (T[i, 0] - T_mold) + g1 * (T[i, K - 1] - T_mold))


def energy_step(T_old, dt, *, f, b, area, material: ThermalMaterial, T_mold, htc=np.inf, heating=None,
                inflow=None, phi=None, gate_in=None, T_inlet=None, order=None, solve=None):
    """One backward-Euler step of the gap-wise energy equation on all nodes.

    Parameters
    ----------
    T_old : ndarray, shape (n, K)
        Layer temperatures at the step start, K.
    dt : float
        Step, s.
    f : ndarray, shape (n,)
        Fill fraction at the step start (0: the node is reached in this step).
    b, area : ndarray, shape (n,)
        Half gap (m) and control area (m^2) of each node.
    material : ThermalMaterial
    T_mold : float
        Mold temperature, K.
    htc : float
        Heat-transfer coefficient melt-mold, W/(m^2 K) (``inf``: wall at ``T_mold``).
    heating : ndarray, shape (n, K), optional
        Viscous dissipation, W/m^3.
    inflow : (indptr, src, flow), optional
        :func:`inflow_edges`; with ``phi`` (n, K), the layer shares of each node's flow (rows sum to 1).
    gate_in : ndarray, shape (n,), optional
        Flow entering from the nozzle at each node, m^3/s, at ``T_inlet`` (K).
    order : int array, optional
        Upstream-first node order (descending pressure); required with ``inflow``.
    solve : bool array, shape (n,), optional
        Nodes to update (default: those with ``f > 0`` or some inflow).

    Returns
    -------
    T : ndarray, shape (n, K)
        Temperatures at the step end, K.
    q_wall : ndarray, shape (n,)
        Heat flow into the mold through both walls at each node, W (at the step end, as in the step).
    """
    T_old = np.ascontiguousarray(T_old, dtype=float)
    n, K = T_old.shape
    zeta = -np.cos(np.pi * (np.arange(K) + 0.5) / K)
    edges = -np.cos(np.pi * np.arange(K + 1) / K)
    if inflow is None:
        inflow = (np.zeros(n + 1, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0))
    indptr, src, flow = inflow
    phi = np.zeros((n, K)) if phi is None else np.ascontiguousarray(phi, dtype=float)
    gate_in = np.zeros(n) if gate_in is None else np.ascontiguousarray(gate_in, dtype=float)
    heating = np.zeros((n, K)) if heating is None else np.ascontiguousarray(heating, dtype=float)
    order = np.arange(n, dtype=np.int64) if order is None else np.ascontiguousarray(order, dtype=np.int64)
    f = np.ascontiguousarray(f, dtype=float)
    if solve is None:
        solve = (f > 0) | (np.diff(indptr) > 0) | (gate_in > 0)
    out = np.bincount(src, weights=flow, minlength=n).astype(float)
    T = T_old.copy()
    q_wall = np.zeros(n)
    r_wall = 0.0 if not np.isfinite(htc) else 1.0 / float(htc)
    _energy_kernel(order, np.ascontiguousarray(solve, dtype=np.bool_), indptr, src, flow, out, phi, gate_in,
                   float(T_inlet if T_inlet is not None else 0.0), T_old, f, np.ascontiguousarray(b, dtype=float),
                   np.ascontiguousarray(area, dtype=float), zeta, edges,
                   material.density * material.heat_capacity, material.conductivity, float(T_mold), r_wall,
                   heating, float(dt), T, q_wall)
    return T, q_wall
