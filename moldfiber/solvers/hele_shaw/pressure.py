"""Pressure of one fill step: the P1 system on the full nodes, Picard on the fluidity.

The fluidity of each triangle follows from its pressure gradient; across the
front the gradient is the P1 one times the front factor (the front is nearer
than the next node). The Picard update ``S <- S^(1-w) S(G)^w`` with
``w = 1/(1 + d ln S/d ln G)`` is exact in one step for a power law under a
set flow rate; the iteration stops when the pressure changes by less than
``picard_tol`` of its maximum.
"""

import logging

import numpy as np

from moldfiber.solvers.hele_shaw import front as fr
from moldfiber.solvers.hele_shaw.gapwise import element_gradient
from moldfiber.solvers.hele_shaw.feed import line_fluidity, line_fluidity_exponent
from moldfiber.solvers.hele_shaw.fluidity import fluidity, fluidity_exponent

logger = logging.getLogger(__name__)

__all__ = ["picard_pressure"]


def picard_pressure(asm, S, f, V, cv_el, t_el, grads, b_el, tab, newtonian, free, full, gate, gw, Q_set, p_set,
                    lin, st, fluid=None, lines=None):
    """Pressure on the full nodes with Picard iterations on the fluidity.

    Parameters
    ----------
    asm : PatternAssembler
        Unit-fluidity element matrices of the mesh.
    S : ndarray, shape (ne,)
        Fluidity per triangle to start from (the previous step's), m^3/(Pa s).
    f, V, cv_el : ndarray
        Fill fractions, control volumes (m^3), per-triangle control-volume shares (m^3).
    t_el, grads : ndarray
        Connectivity (3, ne) and P1 basis gradients (ne, 3, 2), 1/m.
    b_el : ndarray, shape (ne,)
        Half gap, m.
    tab : StressIntegrals
    newtonian : bool
        One linear solve, no iteration.
    free, full : ndarray of bool, shape (n,)
        Unknown nodes; full nodes.
    gate, gw : ndarray
        Gate nodes and their shares of the flow rate.
    Q_set, p_set : float or None
        Prescribed flow rate (m^3/s) or gate pressure (Pa).
    lin : LinearSolver
    st : FillSettings
        ``picard_tol``, ``picard_max``.
    fluid : callable, optional
        ``(G, elements) -> (S, d ln S / d ln G)`` replacing the isothermal table ``tab`` (thermal
        fills: the fluidity at the layer temperatures of those triangles).
    lines : tuple (n_tri, R, c), optional
        The elements from ``n_tri`` on are feed line elements (padded,
        :func:`~moldfiber.solvers.hele_shaw.feed.padded_line_elements`) of (hydraulic) radius ``R``
        (m) and shape factor ``c``: their ``S`` is the line fluidity (m^4/(Pa s)), iterated with the
        triangles'. ``b_el`` then holds the triangles' half gaps only.

    Returns
    -------
    p : ndarray, shape (n,)
        Pressure, Pa (0 on the non-full nodes).
    S : ndarray, shape (ne,)
        Converged fluidity.
    A : csr_matrix
        The matrix ``sum_e c_e S_e K0_e`` of the last solve (its residual gives the inflows).
    solves : int
    """
    n = f.size
    p = np.zeros(n)
    c = fr.front_factor(f, t_el, V, cv_el)
    if not np.any(free):
        if p_set is not None:
            p[gate] = p_set
        return p, S, asm.matrix(S * c), 0
    wet_el = np.any(full[t_el], axis=0)
    ie = np.flatnonzero(wet_el)  # only these triangles carry flow: fluidity work on them alone
    t_w, g_w, c_w = t_el[:, ie], grads[ie], c[ie]
    b_w = None if lines is not None else b_el[ie]
    rhs = np.zeros(n)
    if Q_set is not None:
        rhs[gate] = Q_set * gw
    pd = np.zeros(n)
    if p_set is not None:
        pd[gate] = p_set
    lin.new_system()
    p_old = np.zeros(n)
    S = S.copy()
    result = None
    for it in range(1 if newtonian else st.picard_max):
        A = asm.matrix(S * c)
        r = (rhs - A @ pd)[free]
        p = pd.copy()
        p[free] = lin.solve(A[free][:, free], r)
        if newtonian:
            return p, S, A, 1
        # across the front the true gradient is the P1 one times c (the front is nearer than a node)
        G = c_w * np.linalg.norm(element_gradient(p, t_w, g_w), axis=1)
        G = np.maximum(G, 1e-8 * max(G.max(initial=0.0), 1e-300))
        if lines is not None:
            S_new, beta = _fluidity(G, ie, b_el, lines, tab, fluid)
            w = 1.0 / (1.0 + np.maximum(beta, 0.0))
            S[ie] = S[ie] ** (1 - w) * S_new ** w
        elif fluid is None:
            w = 1.0 / (1.0 + np.maximum(fluidity_exponent(G, b_w, tab), 0.0))
            S[ie] = S[ie] ** (1 - w) * fluidity(G, b_w, tab) ** w
        else:
            S_new, beta = fluid(G, ie)
            w = 1.0 / (1.0 + np.maximum(beta, 0.0))
            S[ie] = S[ie] ** (1 - w) * S_new ** w
        change = np.max(np.abs(p - p_old)) / max(np.max(np.abs(p)), 1e-300)
        p_old = p
        logger.debug("Picard %d: max |dp| / max |p| = %.2e", it, change)
        if change < st.picard_tol:
            result = (p, A, it + 1)
            break
    if result is None:
        logger.warning("Picard did not converge in %d iterations (change %.2e)", st.picard_max, change)
        result = (p, A, st.picard_max)
    # triangles not yet wet take the fluidity at the median gradient: a good start when they wet
    dry = ~wet_el
    # (thermal fills too: dry triangles hold melt at the inlet temperature, the table's)
    if lines is None:
        S[dry] = fluidity(np.full(dry.sum(), np.median(G)), b_el[dry], tab)
    else:
        idry = np.flatnonzero(dry)
        S[idry] = _fluidity(np.full(idry.size, np.median(G)), idry, b_el, lines, tab)[0]
    p, A, k = result
    return p, S, A, k


def _fluidity(G, ie, b_el, lines, tab, fluid=None):
    """Fluidity and ``d ln S / d ln G`` of elements ``ie`` (triangles: slit, from ``n_tri`` on: line;
    with ``fluid`` the triangles' at their temperatures, the lines' at the melt temperature, ``tab``)."""
    n_tri, R, cf = lines
    tri = ie < n_tri
    S, beta = np.empty(ie.size), np.empty(ie.size)
    it, il = ie[tri], ie[~tri] - n_tri
    if fluid is None:
        S[tri] = fluidity(G[tri], b_el[it], tab)
        beta[tri] = fluidity_exponent(G[tri], b_el[it], tab)
    else:
        S[tri], beta[tri] = fluid(G[tri], it)
    S[~tri] = line_fluidity(G[~tri], R[il], cf[il], tab)
    beta[~tri] = line_fluidity_exponent(G[~tri], R[il], tab)
    return S, beta
