"""Generalized-Newtonian Stokes flow with Taylor-Hood P2-P1 elements (scikit-fem).

Weak form on a triangle (plane strain) or tetrahedron mesh: find ``u`` (P2)
and ``p`` (P1) with

    int 2 eta D(u) : D(v) - int p div v = int_Gamma_N t . v ,     - int q div u = 0,

for all ``v`` (zero on the Dirichlet boundary) and ``q``. ``eta`` is given at
the quadrature points; the generalized-Newtonian iteration (:func:`picard`)
evaluates it from ``gamma_dot = sqrt(2 D:D)`` of the previous iterate.

Linear solvers (``StokesSystem.solve(method=...)``): ``"direct"`` (SuperLU
on the condensed saddle-point system; right for 2D sections and small 3D
systems), ``"gmres"``: GMRES with the block upper-triangular preconditioner
``[[A, -B^T], [0, -S]]^-1``, one smoothed-aggregation V-cycle on the viscous
block ``A`` (near null space: the rigid motions) and one on the Schur
approximation ``S = B diag(A)^-1 B^T``, and ``"minres"``: MINRES with the
block-diagonal ``diag(AMG(A)^-1, S^-1 + (M_p/eta)^-1)``. The pressure mass
alone (spectrally equivalent to the Schur complement on a fixed domain) is a
poor Schur approximation in a thin cavity: there the smooth pressure modes see
``B A^-1 B^T ~ (H^2 / 12 eta) Laplacian`` (Hele-Shaw), which ``B diag(A)^-1 B^T``
follows (on the 2.5 mm housing, 33k unknowns: 437 GMRES iterations with the
mass, 32 with ``B diag(A)^-1 B^T``).

References
----------
Taylor, Hood, Comput. Fluids 1 (1973) 73, doi:10.1016/0045-7930(73)90027-3.
Elman, Silvester, Wathen, "Finite Elements and Fast Iterative Solvers", 2nd ed.,
OUP 2014, ch. 4 (block preconditioning of Stokes), doi:10.1093/acprof:oso/9780199678792.001.0001.
Vanek, Mandel, Brezina, Computing 56 (1996) 179 (smoothed aggregation, rigid-body near null space),
doi:10.1007/BF02238511.
"""

import logging
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from skfem import (Basis, BilinearForm, ElementTetP1, ElementTetP2, ElementTriP1, ElementTriP2,
                   ElementVector, FacetBasis, LinearForm, MeshTet, MeshTri, asm)
from skfem.helpers import div, dot

from moldfiber.jit import jit
from moldfiber.solvers.stokes.krylov import hierarchies, krylov_solve

logger = logging.getLogger(__name__)

__all__ = ["StokesSystem", "StokesSolution", "SlipPenalty", "picard", "SOLVERS"]

SOLVERS = ("direct", "gmres", "minres", "auto")
# "auto" solves 3D systems of fewer condensed unknowns than this with SuperLU, larger ones with
# GMRES + AMG (housing 2.5 mm, 14k tetrahedra, melt-only fill: 199 s of solves with SuperLU below 25k
# unknowns, GMRES above; GMRES costs about N, SuperLU grows faster)
DIRECT_LIMIT = 10000


_QP_LIMIT = 2.0e7  # stored element-matrix entries above which the viscosity is taken per element


class _ViscousAssembler:
    """``int 2 eta D(u):D(v)`` by scaling stored element matrices: no re-integration per solve.

    Element matrices at unit viscosity are kept per quadrature point when they fit in
    ``_QP_LIMIT`` entries (2D sections), else summed per element, and then the viscosity is
    its element mean (3D: 30 x 30 per tetrahedron). Scattered to CSR by a fixed ``bincount`` map.
    """

    def __init__(self, ub):
        dofs = ub.element_dofs  # (nloc, E)
        nloc, E = dofs.shape
        nqp = ub.X.shape[1]
        G = np.empty((nloc,) + ub.basis[0][0].grad.shape)
        for i in range(nloc):
            g = ub.basis[i][0].grad
            G[i] = 0.5 * (g + g.transpose(1, 0, 2, 3))
        dx = ub.dx
        self.per_qp = nqp * E * nloc * nloc <= _QP_LIMIT
        if self.per_qp:
            self.K = 2.0 * np.einsum("iabeq,jabeq,eq->qeij", G, G, dx, optimize=True)
        else:
            self.K = 2.0 * np.einsum("iabeq,jabeq,eq->eij", G, G, dx, optimize=True)
        self.scatter = _Scatter(dofs, ub.N)

    def __call__(self, eta):
        """CSR matrix for viscosity ``eta`` (E, nqp) Pa s; elements at ``eta = 0`` are skipped."""
        if self.per_qp:
            return self.scatter(np.einsum("eq,qeij->eij", eta, self.K))
        eta_e = eta.mean(axis=1)
        elems = np.flatnonzero(eta_e != 0.0)
        sc = self.scatter
        vals = scatter_scaled(sc.inv.reshape(eta_e.size, -1), self.K.reshape(eta_e.size, -1), eta_e, elems,
                              sc.n_entries)
        return sp.csr_matrix((vals, sc.indices, sc.indptr), shape=(sc.N, sc.N))


@jit
def scatter_scaled(inv, K, s, elems, n):
    """``sum_e s_e K_e`` over ``elems`` into the ``n`` CSR entries ``inv`` (E, nloc^2) of each element."""
    out = np.zeros(n)
    for q in range(elems.size):
        e = elems[q]
        se = s[e]
        for j in range(inv.shape[1]):
            out[inv[e, j]] += K[e, j] * se
    return out


def scatter_scaled_numpy(inv, K, s, elems, n):
    """Numpy twin of :func:`scatter_scaled`."""
    return np.bincount(inv[elems].ravel(), weights=(K[elems] * s[elems, None]).ravel(), minlength=n)


class _Scatter:
    """Local matrices (E, nloc, nloc) on dofs (nloc, E) -> CSR, through a fixed ``bincount`` map."""

    def __init__(self, dofs, N):
        nloc = dofs.shape[0]
        rows = np.repeat(dofs.T, nloc, axis=1).ravel()
        cols = np.tile(dofs.T, (1, nloc)).ravel()
        key = rows.astype(np.int64) * N + cols
        uniq, self.inv = np.unique(key, return_inverse=True)
        r, c = np.divmod(uniq, N)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(r, minlength=N))])
        self.indices = c.astype(np.int32)
        self.N, self.n_entries = N, uniq.size

    def __call__(self, local):
        vals = np.bincount(self.inv, weights=local.ravel(), minlength=self.n_entries)
        return sp.csr_matrix((vals, self.indices, self.indptr), shape=(self.N, self.N))


class SlipPenalty:
    """``int_Gamma beta (u.n)(v.n) ds`` on a set of boundary facets: free slip of any orientation.

    Local matrices at ``beta = 1`` are stored per facet; :meth:`__call__` scales them by a
    per-facet ``beta`` (Pa s/m; 0 switches a facet off).
    """

    def __init__(self, mesh, ub, facets):
        self.facets = np.asarray(facets)
        fb = FacetBasis(mesh, ub.elem, facets=self.facets, intorder=4)
        nloc = len(fb.basis)
        n = fb.normals  # (d, F, nqp)
        un = np.stack([np.einsum("dfq,dfq->fq", np.asarray(fb.basis[i][0]), n) for i in range(nloc)])
        self.K = np.einsum("ifq,jfq,fq->fij", un, un, np.asarray(fb.dx), optimize=True)
        self.scatter = _Scatter(fb.element_dofs, ub.N)

    def __call__(self, beta):
        return self.scatter(self.K * np.asarray(beta)[:, None, None])


@BilinearForm
def _divergence(u, q, _):
    return div(u) * q


class StokesSolution:
    """Velocity (P2 dofs), pressure (P1 dofs), solver statistics."""

    def __init__(self, u, p, iterations, info):
        self.u, self.p, self.iterations, self.info = u, p, iterations, info


class StokesSystem:
    """Taylor-Hood discretization of one mesh; assembles and solves for a given viscosity.

    Parameters
    ----------
    mesh : skfem.MeshTri or skfem.MeshTet
        Coordinates in m.
    """

    def __init__(self, mesh):
        if isinstance(mesh, MeshTri):
            eu, ep = ElementVector(ElementTriP2()), ElementTriP1()
        elif isinstance(mesh, MeshTet):
            eu, ep = ElementVector(ElementTetP2()), ElementTetP1()
        else:
            raise ValueError(f"Stokes needs a MeshTri (2D section) or MeshTet (3D), got {type(mesh).__name__}")
        self.mesh, self.dim = mesh, mesh.dim()
        # grad P2 x grad P2 is quadratic: order 2 is exact for an element-wise constant viscosity
        self.ub = Basis(mesh, eu, intorder=2)
        self.pb = self.ub.with_element(ep)
        self.Nu, self.Np = self.ub.N, self.pb.N
        self.B = asm(_divergence, self.ub, self.pb).tocsr()  # (Np, Nu)
        self.vol = np.asarray(self.ub.dx.sum(axis=1))  # (E,) element measures, m^2 or m^3
        self.viscous = _ViscousAssembler(self.ub)
        self._amg = None
        # the velocity is interpolated by stored P2 shape gradients and integrals (skfem's
        # interpolate was half of a 3D fill step): scalar dofs (10, E), gradients (E, nqp, 10, d)
        sb = self.ub.with_element(ElementTriP2() if self.dim == 2 else ElementTetP2())
        nk = sb.element_dofs.shape[0]
        self._sdofs = sb.element_dofs
        self._sgrad = np.ascontiguousarray(np.stack([np.asarray(sb.basis[k][0].grad) for k in range(nk)])
                                           .transpose(2, 3, 0, 1))
        dx = np.asarray(self.ub.dx)
        self._sint = np.stack([np.asarray(sb.basis[k][0]) * dx for k in range(nk)]).sum(axis=2)  # (10, E)
        self._p1w = np.stack([np.asarray(self.pb.basis[k][0]) * dx for k in range(mesh.t.shape[0])])

    # ---------------------------------------------------------------- fields at quadrature points
    def velocity_gradient(self, u):
        """``du_i/dx_j`` (1/s) of velocity dofs ``u`` at the quadrature points, shape (dim, dim, E, nqp)."""
        uk = np.asarray(u).reshape(-1, self.dim)[self._sdofs]  # (10, E, dim)
        return np.einsum("kec,eqka->caeq", uk, self._sgrad, optimize=True)

    def velocity_integral(self, u):
        """The integral of the velocity over each element, (E, dim) m^4/s (3D)."""
        uk = np.asarray(u).reshape(-1, self.dim)[self._sdofs]
        return np.einsum("kec,ke->ec", uk, self._sint)

    def lumped_weighted_mass(self, eta):
        """Row sums of the P1 mass weighted by ``1 / eta`` (Np,); elements at ``eta = 0`` left out."""
        w = np.where(eta > 0, 1.0 / np.where(eta > 0, eta, 1.0), 0.0)
        t = self.mesh.t
        return sum(np.bincount(t[k], weights=(self._p1w[k] * w).sum(axis=1), minlength=self.Np)
                   for k in range(t.shape[0]))

    def shear_rate(self, u):
        """``sqrt(2 D:D)`` (1/s) of velocity dofs ``u`` at the quadrature points, shape (E, nqp)."""
        du = self.velocity_gradient(u)  # (dim, dim, E, nqp)
        D = 0.5 * (du + du.transpose(1, 0, 2, 3))
        return np.sqrt(2.0 * np.einsum("ijeq,ijeq->eq", D, D))

    def nodal_to_qp(self, f):
        """A P1 nodal field (n_vertices,) interpolated to the quadrature points, shape (E, nqp)."""
        return np.asarray(self.pb.interpolate(f))

    def traction_load(self, facets, pressure):
        """Load vector of a normal traction ``-pressure n`` (Pa) on boundary ``facets``."""
        fb = FacetBasis(self.mesh, self.ub.elem, facets=facets, intorder=3)
        return asm(LinearForm(lambda v, w: -pressure * dot(w.n, v)), fb)

    # ---------------------------------------------------------------- solve
    def solve(self, eta, *, dirichlet, values, load=None, method="auto", rtol=1e-9, x0=None,
              reuse_amg=False, pin_pressure=False, extra=None, p_fixed=None):
        """Solve the Stokes system for viscosity ``eta`` (E, nqp) Pa s.

        Parameters
        ----------
        dirichlet : int array
            Velocity dofs with a set value (inflow, walls, symmetry normals).
        values : ndarray (Nu,)
            Values of those dofs, m/s (other entries ignored).
        load : ndarray (Nu,), optional
            Traction load (:meth:`traction_load`).
        method : {"direct", "gmres", "minres", "auto"}
            "auto": direct in 2D and below ``DIRECT_LIMIT`` condensed unknowns, else GMRES + AMG.
        rtol : float
            Relative residual of the iterative solvers (of the diagonally scaled system).
        x0 : tuple (u (Nu,), p (Np,)), optional
            Warm start of the iterative solvers.
        reuse_amg : bool
            Keep the AMG hierarchies of the previous solve when the free dofs are the same
            (the viscosity changed a little: Picard iterations).
        pin_pressure : bool
            Hold the pressure at vertex 0 at zero (needed when every boundary is Dirichlet).
        extra : sparse matrix (Nu, Nu), optional
            Added to the viscous block (a :class:`SlipPenalty`).
        p_fixed : bool array (Np,), optional
            Pressure dofs held at zero (the open nodes of a melt-only fill: a free surface at
            ``p = 0``); their continuity rows are dropped.
        """
        if method not in SOLVERS:
            raise ValueError(f"unknown Stokes solver {method!r}; valid solvers: {', '.join(SOLVERS)}")
        t0 = time.perf_counter()
        A = self.viscous(eta)
        if extra is not None:
            A = A + extra
        Nu, Np = self.Nu, self.Np
        fixed = np.zeros(Nu, dtype=bool)
        fixed[np.asarray(dirichlet, dtype=int)] = True
        I = np.flatnonzero(~fixed)
        xD = np.where(fixed, values, 0.0)
        f = np.zeros(Nu) if load is None else np.asarray(load, dtype=float)
        A_II = A[I][:, I]
        B_I = self.B[:, I]
        rhs_u = f[I] - A[I] @ xD
        rhs_p = self.B @ xD  # from -int q div(u_D + u_I) = 0
        pkeep = np.arange(Np) if p_fixed is None else np.flatnonzero(~np.asarray(p_fixed, dtype=bool))
        if pin_pressure:
            pkeep = pkeep[pkeep != 0]
        if method == "auto":  # SuperLU while it is fast (2D sections, small 3D systems), else GMRES + AMG
            method = "direct" if self.dim == 2 or I.size + pkeep.size < DIRECT_LIMIT else "gmres"
        B_I = B_I[pkeep]
        rhs_p = rhs_p[pkeep]
        if pkeep.size:
            K = sp.bmat([[A_II, -B_I.T], [-B_I, None]], format="csc")
        else:  # no continuity row left (a melt-only fill before any node is full)
            K = A_II.tocsc()
        b = np.concatenate([rhs_u, rhs_p])
        info = {"method": method, "unknowns": K.shape[0], "assembly_s": time.perf_counter() - t0}
        y0 = None if x0 is None else np.concatenate([np.asarray(x0[0])[I], np.asarray(x0[1])[pkeep]])
        if method == "direct":
            x = spla.splu(K).solve(b)
            it = 1
        else:
            x, it = self._krylov(method, K, b, A_II, B_I, eta, I, pkeep, rtol, y0, reuse_amg, info)
        u = xD.copy()
        u[I] = x[:I.size]
        p = np.zeros(Np)
        p[pkeep] = x[I.size:]
        info["solve_s"] = time.perf_counter() - t0 - info["assembly_s"]
        info.setdefault("residual", 0.0)
        return StokesSolution(u, p, it, info)

    def _krylov(self, method, K, b, A_II, B_I, eta, I, pkeep, tol, y0, reuse, info):
        key = (I.size, pkeep.size, hash(I.tobytes()), hash(pkeep.tobytes()))
        if self._amg is None or not reuse or self._amg[0] != key:
            t0 = time.perf_counter()
            self._amg = (key, *hierarchies(A_II, B_I, self.ub.doflocs[:, I], I % self.dim))
            info["amg_setup_s"] = time.perf_counter() - t0
        minv = 1.0 / self.lumped_weighted_mass(eta)[pkeep]
        return krylov_solve(method, K, b, A_II, B_I, minv, self._amg[1], self._amg[2], tol, y0, info)


def picard(system, eta_of, *, tol=1e-4, max_iter=50, u0=None, **solve_kw):
    """Generalized-Newtonian Picard iteration: ``eta`` from the shear rate of the last iterate.

    Converged when the viscosity the solution implies differs from the one it was solved with
    by less than ``tol`` (volume-weighted, relative: ``int |eta(u) - eta| / int eta``); a warm
    start ``u0`` close to the answer (the last step of a fill) then costs one solve.

    Parameters
    ----------
    system : StokesSystem
    eta_of : callable
        ``eta_of(gamma_dot)`` -> viscosity (E, nqp) Pa s from the shear rate (E, nqp) 1/s.
    tol : float
    max_iter : int
    u0 : ndarray (Nu,), optional
        Start iterate (else a solve at unit viscosity gives the start shear rate).
    **solve_kw
        Passed to :meth:`StokesSystem.solve`; an ``x0`` warm-starts the first solve, each later
        one starts from the last iterate.

    Returns
    -------
    StokesSolution with ``info["picard"]`` the number of solves and ``info["eta_change"]``.
    """
    dx = np.asarray(system.ub.dx)
    warm = solve_kw.pop("x0", None)
    if u0 is None:
        sol = system.solve(np.ones_like(dx), x0=warm, **solve_kw)
        u0 = sol.u
    eta = eta_of(system.shear_rate(u0))
    total, change = 0, np.inf
    for k in range(1, max_iter + 1):
        sol = system.solve(eta, x0=warm, **solve_kw)
        warm = (sol.u, sol.p)
        total += sol.iterations
        eta_new = eta_of(system.shear_rate(sol.u))
        change = float(np.sum(np.abs(eta_new - eta) * dx) / np.sum(eta * dx))
        if change < tol:
            break
        eta = eta_new
    else:
        if max_iter > 1:
            logger.warning("Picard did not converge in %d iterations (viscosity change %.2e)", max_iter, change)
    sol.info.update(picard=k, eta=eta, eta_change=change)
    sol.iterations = total
    return sol
