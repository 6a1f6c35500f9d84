"""Geometry of a Stokes fill, computed once per cavity: P1 gradients, vertex pairs, walls, gate inflow.

Used by :func:`moldfiber.solvers.stokes.fill.stokes_fill`: the pairwise element fluxes of the
control-volume fill, the melt band, the free-slip walls, the vents, and the nodal velocity
gradients handed to the orientation transport.
"""

import numpy as np
import scipy.sparse as sp
from skfem import ElementTetP2, ElementTriP2, FacetBasis

from moldfiber.solvers.stokes.flow import SlipPenalty

__all__ = ["Geometry", "auto_vents", "melt_inflow", "nodal_kinematics"]


class Geometry:
    """P1 gradients, pair lists and boundary data of a cavity, computed once."""

    def __init__(self, cav, S):
        m = cav.mesh
        p, t = m.p, m.t
        d, nv = cav.dim, t.shape[0]
        J = np.stack([p[:, t[k]] - p[:, t[0]] for k in range(1, nv)], axis=2).transpose(1, 0, 2)  # (E, d, d)
        Jinv = np.linalg.inv(J)  # rows: gradients of barycentric coordinates 1..d
        g = np.empty((t.shape[1], nv, d))
        g[:, 1:, :] = Jinv
        g[:, 0, :] = -Jinv.sum(axis=1)
        self.gradN = g
        self.pairs = [(i, j) for i in range(nv) for j in range(nv) if i != j]
        rows = np.concatenate([t[i] for i, j in self.pairs])
        cols = np.concatenate([t[j] for i, j in self.pairs])
        self.W = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(m.p.shape[1],) * 2)
        self.W.sum_duplicates()
        bf = m.boundary_facets()
        self.walls = np.setdiff1d(bf, cav.gate_facets)  # vents included: they close once full
        self.vents = cav.vent_facets if cav.vent_facets.size else auto_vents(cav, self.walls)
        self.is_vent = np.isin(self.walls, self.vents)
        # symmetry planes slip for good: u.n = 0 exactly on planes normal to an axis (a penalty would
        # leak: 1e-3 of the velocity over a long thin strip's sides is 6 % of its flow), else by penalty
        self.is_sym = np.isin(self.walls, cav.symmetry_facets)
        self.sym_dofs = np.zeros(0, dtype=int)
        if cav.symmetry_facets.size:
            nrm = _facet_normals(m, cav.symmetry_facets)
            axis = np.argmax(np.abs(nrm), axis=0)
            exact = np.abs(nrm[axis, np.arange(axis.size)]) > 1.0 - 1e-9
            comp = np.arange(S.Nu) % d
            for a in range(d):
                sel = cav.symmetry_facets[exact & (axis == a)]
                if sel.size:
                    dofs = S.ub.get_dofs(facets=sel).all()
                    self.sym_dofs = np.union1d(self.sym_dofs, dofs[comp[dofs] == a])
            self.sym_exact = np.isin(self.walls, cav.symmetry_facets[exact])
        else:
            self.sym_exact = np.zeros(self.walls.size, dtype=bool)
        self.slip = SlipPenalty(m, S.ub, self.walls)
        fv = m.facets[:, self.walls]
        if d == 2:
            self.h_f = np.linalg.norm(p[:, fv[1]] - p[:, fv[0]], axis=0)
        else:
            self.h_f = np.sqrt(0.5 * np.linalg.norm(np.cross((p[:, fv[1]] - p[:, fv[0]]).T,
                                                             (p[:, fv[2]] - p[:, fv[0]]).T), axis=1))
        self.wall_el = m.f2t[0, self.walls]
        # the plug inflow profile: 1 on the gate, 0 on its rim (the dofs shared with walls)
        gate = S.ub.get_dofs(facets=cav.gate_facets).all()
        rim = self.walls[~self.is_sym]  # a symmetry plane cuts the gate, it is not its rim
        wall = S.ub.get_dofs(facets=rim).all() if rim.size else np.zeros(0, int)
        self.gate_dofs = gate
        psi = np.zeros(S.Nu)
        psi[np.setdiff1d(gate, wall)] = 1.0
        el = ElementTriP2() if d == 2 else ElementTetP2()
        fb = FacetBasis(m, el, facets=cav.gate_facets, intorder=4)
        flux = float(np.sum(np.asarray(fb.interpolate(psi[::d])) * fb.dx))
        if not flux > 0:
            raise ValueError(f"{cav.source}: the gate has no interior dofs (refine the mesh at the gate)")
        n_in = _inward_normal(m, cav.gate_facets)
        self.gate_values = np.zeros(S.Nu)
        comp = np.arange(S.Nu) % d
        self.gate_values[gate] = psi[gate] * n_in[comp[gate]] / flux  # velocity per unit flow rate
        self.comp = comp
        self.nodal_dofs = S.ub.nodal_dofs  # (d, n)
        # lumped P1 projection of grad u: shape values at the quadrature points
        self.Nq = np.stack([np.asarray(S.pb.basis[k][0]) for k in range(nv)])  # (nv, E, nqp)
        self.dx = np.asarray(S.ub.dx)
        self.element_dofs = S.ub.element_dofs
        self.Nu = S.Nu

    def in_band(self, act):
        """Velocity dofs of the active elements ``act`` (E,) bool: (Nu,) bool."""
        out = np.zeros(self.Nu, dtype=bool)
        out[self.element_dofs[:, act].ravel()] = True
        return out


def auto_vents(cav, walls, share=0.02):
    """Vent facets where no ``vent`` group is given: the walls farthest from the gate along the mesh
    (graph distance of their nearest vertex), within the last ``share`` of the flow length."""
    from scipy.sparse.csgraph import dijkstra

    m = cav.mesh
    e = m.edges if cav.dim == 3 else m.facets
    ln = np.linalg.norm(m.p[:, e[0]] - m.p[:, e[1]], axis=0)
    G = sp.coo_matrix((ln, (e[0], e[1])), shape=(cav.n_nodes,) * 2).tocsr()
    dist = dijkstra(G, directed=False, indices=cav.gate_nodes(), min_only=True)
    d_f = dist[m.facets[:, walls]].min(axis=0)  # a facet is as far as its nearest vertex
    return walls[d_f >= (1.0 - share) * d_f.max()]


def _facet_normals(m, facets):
    """Unit normals (d, F) of facets (either sign)."""
    n = _facet_cross(m, facets)
    return n / np.linalg.norm(n, axis=0)


def _facet_cross(m, facets):
    p = m.p
    f = m.facets[:, facets]
    if m.dim() == 2:
        e = p[:, f[1]] - p[:, f[0]]
        return np.stack([e[1], -e[0]])
    return np.cross((p[:, f[1]] - p[:, f[0]]).T, (p[:, f[2]] - p[:, f[0]]).T).T


def _inward_normal(m, facets):
    p = m.p
    f = m.facets[:, facets]
    n = _facet_cross(m, facets)
    el = m.f2t[0, facets]
    inward = p[:, m.t[:, el]].mean(axis=1) - p[:, f].mean(axis=1)
    n = n * np.sign(np.sum(n * inward, axis=0))
    n = n.sum(axis=1)
    return n / np.linalg.norm(n)


def melt_inflow(geo, t, u_int, full, gate_nodes):
    """Flow (m^3/s or m^2/s) into each non-full node: from full neighbours by the pairwise element
    fluxes, and through the gate (the boundary inflow ``-sum_e a_ei`` of a gate node).

    ``u_int`` (E, d): the integral of the velocity over each element.
    """
    a = np.einsum("ed,ekd->ek", u_int, geo.gradN)  # (E, nv)
    nv = t.shape[0]
    Q = np.zeros(full.size)
    b_in = -np.bincount(t.ravel(), weights=a.T.ravel(), minlength=full.size)[gate_nodes]
    Q[gate_nodes] = np.where(full[gate_nodes], 0.0, np.maximum(b_in, 0.0))
    for i, j in geo.pairs:
        fij = (a[:, j] - a[:, i]) / nv
        sel = full[t[i]] & ~full[t[j]] & (fij > 0)
        Q += np.bincount(t[j][sel], weights=fij[sel], minlength=full.size)
    return Q


def nodal_kinematics(geo, S, cav, u, f):
    """Nodal velocity (n, 3) and lumped-projected velocity gradient (n, 3, 3) in the part's frame."""
    d, n, t = cav.dim, cav.n_nodes, cav.mesh.t
    du = S.velocity_gradient(u)  # (d, d, E, nqp)
    wet_el = np.all(f[t] > 0, axis=0)
    w = geo.dx * np.where(wet_el, 1.0, 1e-9)[:, None]
    Lsum = np.zeros((n, d, d))
    msum = np.zeros(n)
    for k in range(t.shape[0]):
        wk = geo.Nq[k] * w  # (E, nqp)
        msum += np.bincount(t[k], weights=wk.sum(axis=1), minlength=n)
        Le = np.einsum("ijeq,eq->eij", du, wk).reshape(-1, d * d)
        for c in range(d * d):
            Lsum[:, c // d, c % d] += np.bincount(t[k], weights=Le[:, c], minlength=n)
    Ld = Lsum / msum[:, None, None]
    ax = list(cav.axes)
    L3 = np.zeros((n, 3, 3))
    L3[np.ix_(np.arange(n), ax, ax)] = Ld
    u3 = np.zeros((n, 3))
    u3[:, ax] = u[geo.nodal_dofs].T
    return u3, L3
