"""Gap-wise layers: velocity profile and the full 3x3 velocity gradient per node and layer.

At a node with half gap ``b``, pressure gradient ``grad p`` (``G = |grad p|``)
and flow per width ``q`` (m^2/s), layer ``k`` sits at ``z_k = b zeta_k``:

* ``u_a(z) = q_a F(z)``, ``F(z) = (1/S) int_z^b z'/eta dz'``
  ``= G (I1(bG) - I1(|z|G)) / (2 I2(bG))`` (1/m), ``u_3 = 0``;
* in plane ``L_ab = F(z) dq_a/dx_b`` from a recovered nodal gradient of q;
* gap-wise shear ``L_a3 = z (dp/dx_a) / eta(z) = sign(z) gamma_dot(|z| G) (dp/dx_a) / G``
  (negative for ``z > 0`` where the flow goes along ``+x``);
* ``L_33 = -(L_11 + L_22)`` closes the trace; ``L_3a = 0`` (no gap-wise
  velocity in Hele-Shaw flow).

``L[..., i, j] = du_i/dx_j`` with ``x_3 = z``. The in-plane term ignores the
in-plane variation of F (zero for a Newtonian fluid in a uniform gap).
"""

import numpy as np

from moldfiber.jit import jit, pjit, prange
from moldfiber.solvers.hele_shaw.fluidity import StressIntegrals

__all__ = ["layer_positions", "shape_function", "layer_kinematics", "layer_kinematics_numpy", "gap_averaged_shear_rate",
           "nodal_average", "incidence_matrix", "element_gradient",
           "gradient_operator"]


def layer_positions(n_layers: int = 20):
    """Layer centres ``zeta_k = z_k / b`` in (-1, 1), clustered towards the walls.

    Chebyshev-Gauss points ``-cos(pi (k + 1/2) / n)``: the layer next to a wall
    is ~``(pi/2n)^2 / 2`` of the half gap away from it. Also returns the layer
    widths (layer edges at ``-cos(pi k / n)``), which sum to 2.

    Returns
    -------
    zeta : ndarray, shape (n_layers,)
    width : ndarray, shape (n_layers,)
    """
    n = int(n_layers)
    if n < 1:
        raise ValueError(f"number of gap-wise layers must be >= 1, got {n_layers}")
    zeta = -np.cos(np.pi * (np.arange(n) + 0.5) / n)
    edges = -np.cos(np.pi * np.arange(n + 1) / n)
    return zeta, np.diff(edges)


def shape_function(G, b, z, tab: StressIntegrals):
    """Gap-wise shape ``F(z)`` (1/m) with ``u(z) = q F(z)``; ``int_{-b}^{b} F dz = 1``.

    Parameters
    ----------
    G, b : ndarray, shape (n,)
        Pressure-gradient magnitude (Pa/m, > 0) and half gap (m).
    z : ndarray, shape (n, k)
        Gap-wise positions, m, ``|z| <= b``.
    """
    G = G[:, None]
    tw = (b[:, None] * G)
    return G * (tab.i1(tw) - tab.i1(np.abs(z) * G)) / (2.0 * tab.i2(tw))


def layer_kinematics_numpy(grad_p, q, dq, b, zeta, tab: StressIntegrals, *, g_floor=1e-300):
    """Velocity and velocity gradient in every layer at every node.

    Parameters
    ----------
    grad_p : ndarray, shape (n, 2)
        Nodal pressure gradient, Pa/m.
    q : ndarray, shape (n, 2)
        Nodal flow per unit width, m^2/s.
    dq : ndarray, shape (n, 2, 2)
        Nodal gradient ``dq_a/dx_b``, m/s.
    b : ndarray, shape (n,)
        Nodal half gap, m.
    zeta : ndarray, shape (k,)
        Layer positions ``z / b`` in [-1, 1].
    tab : StressIntegrals
        The viscosity law's stress integrals.

    Returns
    -------
    u : ndarray, shape (n, k, 3)
        Velocity, m/s.
    L : ndarray, shape (n, k, 3, 3)
        ``L[..., i, j] = du_i/dx_j``, 1/s.
    """
    n, k = grad_p.shape[0], zeta.size
    G = np.linalg.norm(grad_p, axis=1)
    moving = G > g_floor
    Gs = np.where(moving, G, 1.0)
    z = b[:, None] * zeta[None, :]
    F = np.where(moving[:, None], shape_function(Gs, b, z, tab), 0.0)
    u = np.zeros((n, k, 3))
    u[:, :, :2] = F[:, :, None] * q[:, None, :]
    L = np.zeros((n, k, 3, 3))
    L[:, :, :2, :2] = F[:, :, None, None] * dq[:, None, :, :]
    shear = np.sign(z) * tab.gamma(np.abs(z) * Gs[:, None])
    e = np.where(moving[:, None], grad_p / Gs[:, None], 0.0)
    L[:, :, :2, 2] = shear[:, :, None] * e[:, None, :]
    L[:, :, 2, 2] = -(L[:, :, 0, 0] + L[:, :, 1, 1])
    return u, L


@jit
def _loglog_at(x, lt0, dlt, y, s_lo, s_hi):
    """Table value at log stress ``x`` (exp of the log-log interpolant)."""
    last = y.size - 1
    r = (x - lt0) / dlt
    if r < 0.0:
        v = y[0] + s_lo * (x - lt0)
    elif r >= last:
        v = y[last] + s_hi * (x - lt0 - last * dlt)
    else:
        i = int(r)
        w = r - i
        v = y[i] * (1.0 - w) + y[i + 1] * w
    return np.exp(v)


@pjit
def _layers_kernel(gp, q, dq, b, zeta, lt0, dlt, lg, l1, l2, sl, nodes, u, L):
    log_zeta = np.log(np.maximum(np.abs(zeta), 1e-300))
    for m in prange(nodes.size):
        n = nodes[m]
        G = np.sqrt(gp[n, 0] ** 2 + gp[n, 1] ** 2)
        for k in range(zeta.size):
            for i in range(3):
                u[n, k, i] = 0.0
                for j in range(3):
                    L[n, k, i, j] = 0.0
        if not G > 0.0:
            continue
        xw = np.log(b[n] * G)  # log of the wall stress; layer stresses are |zeta| times it
        i1w = _loglog_at(xw, lt0, dlt, l1, sl[1, 0], sl[1, 1])
        i2w = _loglog_at(xw, lt0, dlt, l2, sl[2, 0], sl[2, 1])
        for k in range(zeta.size):
            if zeta[k] == 0.0:
                i1z = 0.0
                gz = 0.0
            else:
                x = xw + log_zeta[k]
                i1z = _loglog_at(x, lt0, dlt, l1, sl[1, 0], sl[1, 1])
                gz = _loglog_at(x, lt0, dlt, lg, sl[0, 0], sl[0, 1])
            F = G * (i1w - i1z) / (2.0 * i2w)
            sh = np.sign(zeta[k]) * gz / G
            for a in range(2):
                u[n, k, a] = F * q[n, a]
                L[n, k, a, 2] = sh * gp[n, a]
                for c in range(2):
                    L[n, k, a, c] = F * dq[n, a, c]
            L[n, k, 2, 2] = -(L[n, k, 0, 0] + L[n, k, 1, 1])


def layer_kinematics(grad_p, q, dq, b, zeta, tab: StressIntegrals, *, nodes=None):
    """Velocity and velocity gradient in every layer at every node (numba kernel).

    Same arguments and results as :func:`layer_kinematics_numpy`, its plain
    numpy twin; the stress table must be on a uniform grid in log stress
    (as :func:`moldfiber.solvers.hele_shaw.fluidity.stress_integrals` makes it).
    With ``nodes`` (int array) only those nodes are computed; the others are 0.
    """
    n, k = grad_p.shape[0], zeta.size
    u = np.zeros((n, k, 3))
    L = np.zeros((n, k, 3, 3))
    nodes = np.arange(n) if nodes is None else np.ascontiguousarray(nodes, dtype=np.int64)
    lt = tab.log_tau
    dlt = (lt[-1] - lt[0]) / (lt.size - 1)
    _layers_kernel(np.ascontiguousarray(grad_p, dtype=float), np.ascontiguousarray(q, dtype=float),
                   np.ascontiguousarray(dq, dtype=float), np.ascontiguousarray(b, dtype=float),
                   np.ascontiguousarray(zeta, dtype=float), float(lt[0]), float(dlt), tab.log_gamma,
                   tab.log_i1, tab.log_i2, np.array(tab.slopes, dtype=float), nodes, u, L)
    return u, L


def gap_averaged_shear_rate(G, b, tab: StressIntegrals):
    """``(1/b) int_0^b gamma_dot dz = I1(b G) / (b G)`` (1/s); 0 where G = 0."""
    G = np.asarray(G, dtype=float)
    Gs = np.where(G > 0, G, 1.0)
    return np.where(G > 0, tab.i1(b * Gs) / (b * Gs), 0.0)


def nodal_average(values, t, area, n_nodes, incidence=None):
    """Area-weighted average of per-triangle values at the nodes (patch recovery).

    Parameters
    ----------
    values : ndarray, shape (n_elements, ...)
    t : ndarray of int, shape (3, n_elements)
    area : ndarray, shape (n_elements,)
        Weights (triangle areas, m^2; zero to leave a triangle out).
    incidence : scipy.sparse matrix, shape (n_nodes, n_elements), optional
        Node-triangle incidence (:func:`incidence_matrix`); built if not given.
    """
    T = incidence_matrix(t, n_nodes) if incidence is None else incidence
    flat = values.reshape(values.shape[0], -1)
    den = T @ area
    out = (T @ (flat * area[:, None])) / np.where(den > 0, den, 1.0)[:, None]
    return out.reshape((n_nodes,) + values.shape[1:])


def incidence_matrix(t, n_nodes):
    """Sparse node-triangle incidence, shape (n_nodes, n_elements), ones where a node is a vertex."""
    import scipy.sparse as sp

    ne = t.shape[1]
    return sp.csr_matrix((np.ones(3 * ne), (t.ravel(), np.tile(np.arange(ne), 3))), shape=(n_nodes, ne))


def element_gradient(nodal, t, grads):
    """Gradient per triangle of a P1 field: ``(n_elements, ..., 2)`` from nodal ``(n_nodes, ...)``."""
    vals = nodal[t.T]  # (ne, 3, ...)
    return np.einsum("ei...,eia->e...a", vals, grads)


def gradient_operator(t, grads, n_nodes):
    """Sparse ``(2 n_elements, n_nodes)`` operator: rows ``2e + a`` give ``d/dx_a`` on triangle e.

    ``(G @ nodal).reshape(ne, 2, ...)`` equals :func:`element_gradient` moved to axis 1; much
    faster than the gather + einsum for repeated use.
    """
    import scipy.sparse as sp

    ne = t.shape[1]
    rows = (2 * np.arange(ne)[:, None, None] + np.arange(2)[None, None, :]).repeat(3, axis=1)  # (ne, 3, 2)
    cols = np.repeat(t.T[:, :, None], 2, axis=2)
    return sp.csr_matrix((grads.ravel(), (rows.ravel(), cols.ravel())), shape=(2 * ne, n_nodes))
