"""Generalized-Newtonian Stokes flow with Taylor-Hood P2-P1 elements (scikit-fem).

Weak form on a triangle (plane strain) or tetrahedron mesh: find ``u`` (P2)
and ``p`` (P1) with

    int 2 eta D(u) : D(v) - int p div v = int_Gamma_N t . v ,     - int q div u = 0,

for all ``v`` (zero on the Dirichlet boundary) and ``q``. ``eta`` is given at
the quadrature points; the generalized-Newtonian iteration (:func:`picard`)
evaluates it from ``gamma_dot = sqrt(2 D:D)`` of the previous iterate.

Linear solvers (``StokesSystem.solve(method=...)``): ``"direct"`` (SuperLU
on the condensed saddle-point system; right for 2D sections) and
``"minres"``: MINRES with the block-diagonal preconditioner
``diag(AMG(A)^-1, (M_p/eta)^-1)``: one smoothed-aggregation V-cycle on the
viscous block, the lumped viscosity-weighted pressure mass for the Schur
complement (spectrally equivalent to it for Stokes), so the iteration count
does not grow with the mesh.

References
----------
Taylor, Hood, Comput. Fluids 1 (1973) 73, doi:10.1016/0045-7930(73)90027-3.
Elman, Silvester, Wathen, "Finite Elements and Fast Iterative Solvers", 2nd ed.,
OUP 2014, ch. 4 (block preconditioning of Stokes), doi:10.1093/acprof:oso/9780199678792.001.0001.
"""

import logging
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from skfem import (Basis, BilinearForm, ElementTetP1, ElementTetP2, ElementTriP1, ElementTriP2,
                   ElementVector, FacetBasis, LinearForm, MeshTet, MeshTri, asm)
from skfem.helpers import ddot, div, dot, sym_grad

logger = logging.getLogger(__name__)

__all__ = ["StokesSystem", "StokesSolution", "SlipPenalty", "picard", "SOLVERS"]

SOLVERS = ("direct", "minres", "auto")
# "auto" solves 3D systems below this many unknowns directly: the block-preconditioned MINRES
# converges slowly on two-phase fills (air/melt viscosity 1e-3, slip penalties), see README
DIRECT_LIMIT = 60000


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
        """CSR matrix for viscosity ``eta`` (E, nqp) Pa s."""
        if self.per_qp:
            data = np.einsum("eq,qeij->eij", eta, self.K)
        else:
            data = self.K * eta.mean(axis=1)[:, None, None]
        return self.scatter(data)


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


@BilinearForm
def _weighted_mass(p, q, w):
    return p * q / w["eta"]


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

    # ---------------------------------------------------------------- fields at quadrature points
    def shear_rate(self, u):
        """``sqrt(2 D:D)`` (1/s) of velocity dofs ``u`` at the quadrature points, shape (E, nqp)."""
        du = self.ub.interpolate(u).grad  # (dim, dim, E, nqp)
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
              reuse_amg=False, pin_pressure=False, extra=None):
        """Solve the Stokes system for viscosity ``eta`` (E, nqp) Pa s.

        Parameters
        ----------
        dirichlet : int array
            Velocity dofs with a set value (inflow, walls, symmetry normals).
        values : ndarray (Nu,)
            Values of those dofs, m/s (other entries ignored).
        load : ndarray (Nu,), optional
            Traction load (:meth:`traction_load`).
        method : {"direct", "minres", "auto"}
            "auto": direct in 2D and below ``DIRECT_LIMIT`` unknowns, else MINRES + AMG.
        rtol : float
            Relative residual of MINRES.
        x0 : ndarray (Nu + Np,), optional
            Warm start of MINRES.
        reuse_amg : bool
            Keep the AMG hierarchy of the previous solve (the viscosity changed a little).
        pin_pressure : bool
            Hold the pressure at vertex 0 at zero (needed when every boundary is Dirichlet).
        extra : sparse matrix (Nu, Nu), optional
            Added to the viscous block (a :class:`SlipPenalty`).
        """
        if method not in SOLVERS:
            raise ValueError(f"unknown Stokes solver {method!r}; valid solvers: {', '.join(SOLVERS)}")
        if method == "auto":  # SuperLU while it fits (2D sections, small 3D meshes), else MINRES + AMG
            method = "direct" if self.dim == 2 or self.Nu + self.Np < DIRECT_LIMIT else "minres"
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
        pkeep = np.arange(Np)
        if pin_pressure:
            pkeep = pkeep[1:]
        B_I = B_I[pkeep]
        rhs_p = rhs_p[pkeep]
        K = sp.bmat([[A_II, -B_I.T], [-B_I, None]], format="csc")
        b = np.concatenate([rhs_u, rhs_p])
        info = {"method": method, "unknowns": K.shape[0], "assembly_s": time.perf_counter() - t0}
        if method == "direct":
            x = spla.splu(K).solve(b)
            it = 1
        else:
            x, it = self._minres(K, b, A_II, eta, I, pkeep, rtol, x0, reuse_amg, info)
        u = xD.copy()
        u[I] = x[:I.size]
        p = np.zeros(Np)
        p[pkeep] = x[I.size:]
        info["solve_s"] = time.perf_counter() - t0 - info["assembly_s"]
        info.setdefault("residual", 0.0)
        return StokesSolution(u, p, it, info)

    def _minres(self, K, b, A_II, eta, I, pkeep, tol, x0, reuse_amg, info):
        import pyamg

        t0 = time.perf_counter()
        n_u = I.size
        if self._amg is None or not reuse_amg or self._amg[1] != n_u:
            # near null space: the rigid translations of each velocity component (skfem interleaves them)
            comp = I % self.dim
            Bnull = np.zeros((I.size, self.dim))
            Bnull[np.arange(I.size), comp] = 1.0
            ml = pyamg.smoothed_aggregation_solver(A_II.tocsr(), B=Bnull, symmetry="symmetric", max_coarse=500)
            self._amg = (ml, n_u)
        ml = self._amg[0]
        info["amg_setup_s"] = time.perf_counter() - t0
        Mw = asm(_weighted_mass, self.pb, eta=eta)
        dinv = 1.0 / np.asarray(Mw.sum(axis=1)).ravel()[pkeep]
        amg = ml.aspreconditioner(cycle="V")
        n = K.shape[0]
        # symmetric diagonal scaling: scipy's MINRES stops on ||r|| relative to ||K|| ||x||, which
        # a penalty or a viscosity contrast would make meaningless; scaled, the true residual is checked
        sc = np.concatenate([1.0 / np.sqrt(A_II.diagonal()), np.sqrt(dinv)])
        Ks = sp.diags(sc) @ K @ sp.diags(sc)
        bs = sc * b

        def prec(r):  # P~ = S^-1 P S^-1
            r = r / sc
            return np.concatenate([amg.matvec(r[:n_u]), dinv * r[n_u:]]) / sc

        P = spla.LinearOperator((n, n), matvec=prec, dtype=float)
        count = [0]

        def cb(_):
            count[0] += 1

        y = None if x0 is None else x0 / sc
        # scipy's MINRES stops on its own estimate (relative to ||K~|| ||y||), meaningful on the
        # scaled system; the true scaled residual is reported (restarts did not lower it further)
        y, flag = spla.minres(Ks, bs, M=P, rtol=tol, x0=y, maxiter=2000, callback=cb)
        x = sc * y
        res = np.linalg.norm(bs - Ks @ y) / max(np.linalg.norm(bs), 1e-300)
        if flag != 0:
            logger.debug("MINRES: no convergence in %d iterations (residual %.1e)", count[0], res)
        info["residual"] = res
        return x, count[0]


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
        Passed to :meth:`StokesSystem.solve`.

    Returns
    -------
    StokesSolution with ``info["picard"]`` the number of solves and ``info["eta_change"]``.
    """
    dx = np.asarray(system.ub.dx)
    if u0 is None:
        sol = system.solve(np.ones_like(dx), **solve_kw)
        u0 = sol.u
    eta = eta_of(system.shear_rate(u0))
    total, change = 0, np.inf
    for k in range(1, max_iter + 1):
        sol = system.solve(eta, **solve_kw)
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
