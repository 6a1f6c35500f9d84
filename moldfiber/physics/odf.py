"""A reference solver of the orientation distribution function (ODF) on the sphere.

The Folgar-Tucker equation for the distribution ``psi(p, t)`` of fiber
directions in a homogeneous flow,

    d psi/dt = - div_s(pdot psi) + CI gamma_dot lap_s psi,
    pdot = W p + xi (D p - (p.D.p) p),

is solved by finite volumes on a latitude-longitude grid of ``n_theta`` bands
and ``2 n_theta`` sectors (the poles are the triangular caps of the first and
last band). Fluxes are exact-geometry face integrals of the normal velocity
(Gauss-Legendre on each face) times the mean of the two cell values (central,
second order) and a two-point diffusive flux; every flux leaves one cell and
enters its neighbour, so ``sum psi_i |cell_i|`` (the probability) is conserved
to round-off. The equation is linear with constant coefficients in a steady
homogeneous flow, so ``psi(t) = exp(M t) psi(0)`` is applied with
:func:`scipy.sparse.linalg.expm_multiply`: there is no time-step error and no
explicit stability limit (the small cells at the poles would impose one).

Moments use the exact cell integrals of ``p p`` and ``p p p p`` (Gauss
quadrature in each cell): ``A = sum psi_i int_cell p p``. The error in A is
second order in the grid spacing ``pi / n_theta`` without diffusion; with
diffusion the observed order is between 1 and 2 (the azimuthal diffusive flux
of the two pole caps is first order). Both are checked in the tests, and the
solution agrees with a Brownian-dynamics simulation of the same equation.

The RSC model (Wang, O'Gara, Tucker 2008) has no linear ODF equation: its
eigenvalue rates are ``kappa`` times those of Folgar-Tucker and its
eigenvectors rotate as in Folgar-Tucker. :func:`solve` takes ``kappa`` and
integrates ``psi' = kappa M psi + (1 - kappa) R(Omega) psi``, ``R(Omega)`` the
rigid rotation of psi at the spin ``Omega`` of the eigenvectors of A under
Folgar-Tucker (with the distribution's own A4), by second-order exponential
steps (``n_steps``; ``kappa = 1`` is the exact linear solve).

This is a test and benchmark reference (numpy/scipy, not a field kernel).
"""

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import expm_multiply as _expm_multiply

_GL = np.polynomial.legendre.leggauss(6)



def expm_multiply(*args, **kwargs):
    """:func:`scipy.sparse.linalg.expm_multiply` with numpy's global generator seeded (its norm
    estimate draws from it) and the caller's state restored: the same result on every run."""
    state = np.random.get_state()
    np.random.seed(0)
    try:
        return _expm_multiply(*args, **kwargs)
    finally:
        np.random.set_state(state)

def _unit(theta, phi):
    st = np.sin(theta)
    return np.stack(np.broadcast_arrays(st * np.cos(phi), st * np.sin(phi), np.cos(theta)), axis=-1)


@dataclass
class SphereGrid:
    """Latitude-longitude finite-volume grid; cell index ``i * n_phi + j`` (band i, sector j)."""

    n_theta: int

    def __post_init__(self):
        nt = self.n_theta
        npf = 2 * nt
        self.n_phi = npf
        self.theta_f = np.linspace(0.0, np.pi, nt + 1)
        self.phi_f = np.linspace(0.0, 2.0 * np.pi, npf + 1)
        self.n = nt * npf
        dphi = 2.0 * np.pi / npf
        band = np.cos(self.theta_f[:-1]) - np.cos(self.theta_f[1:])
        self.area = np.repeat(band * dphi, npf)
        # cell moments int p p and int p p p p by Gauss quadrature in each cell
        x, wg = _GL
        ht = 0.5 * np.diff(self.theta_f)
        th = (self.theta_f[:-1] + ht)[:, None] + ht[:, None] * x[None, :]          # (nt, g)
        wt = ht[:, None] * wg[None, :] * np.sin(th)
        hp = 0.5 * np.diff(self.phi_f)
        ph = (self.phi_f[:-1] + hp)[:, None] + hp[:, None] * x[None, :]            # (npf, g)
        wp = hp[:, None] * wg[None, :]
        p = _unit(th[:, None, :, None], ph[None, :, None, :])                      # (nt, npf, g, g, 3)
        w = wt[:, None, :, None] * wp[None, :, None, :]
        self.m2 = np.einsum("abcd,abcdi,abcdj->abij", w, p, p).reshape(self.n, 3, 3)
        self.m4 = np.einsum("abcd,abcdi,abcdj,abcdk,abcdl->abijkl", w, p, p, p, p).reshape(self.n, 3, 3, 3, 3)

    def operator(self, L, xi=1.0, Dr=0.0):
        """Sparse M with ``dpsi/dt = M psi`` for a velocity gradient L (1/s) and diffusivity Dr (1/s)."""
        L = np.asarray(L, dtype=float)
        D = 0.5 * (L + L.T)
        W = 0.5 * (L - L.T)

        def pdot(p):
            Dp = p @ D.T
            return p @ W.T + xi * (Dp - np.sum(p * Dp, axis=-1, keepdims=True) * p)


        nt, npf = self.n_theta, self.n_phi
        x, wg = _GL
        dth = np.pi / nt
        dph = 2.0 * np.pi / npf
        tc = 0.5 * (self.theta_f[:-1] + self.theta_f[1:])
        idx = np.arange(self.n).reshape(nt, npf)
        # faces at phi = phi_f[j + 1] between (i, j) and (i, j + 1): normal e_phi, ds = dtheta
        ht = 0.5 * dth
        th = (self.theta_f[:-1] + ht)[:, None] + ht * x[None, :]                    # (nt, g)
        phf = self.phi_f[1:]                                                        # (npf,)
        pf = _unit(th[:, None, :], phf[None, :, None])                              # (nt, npf, g, 3)
        e_phi = np.stack([-np.sin(phf), np.cos(phf), np.zeros_like(phf)], axis=-1)  # (npf, 3)
        flux_p = np.einsum("g,abgi,bi->ab", ht * wg, pdot(pf), e_phi)
        diff_p = np.broadcast_to((Dr * dth / (np.sin(tc) * dph))[:, None], (nt, npf))
        a_p, b_p = idx, np.roll(idx, -1, axis=1)
        # faces at theta = theta_f[i + 1] between (i, j) and (i + 1, j): normal e_theta, ds = sin dphi
        hp = 0.5 * dph
        ph = (self.phi_f[:-1] + hp)[:, None] + hp * x[None, :]                      # (npf, g)
        thf = self.theta_f[1:-1]                                                    # (nt - 1,)
        pt = _unit(thf[:, None, None], ph[None, :, :])                              # (nt-1, npf, g, 3)
        c, s_ = np.cos(thf)[:, None, None], np.sin(thf)[:, None, None]
        e_th = np.stack(np.broadcast_arrays(c * np.cos(ph)[None], c * np.sin(ph)[None], -s_), axis=-1)
        flux_t = np.einsum("g,abgi,abgi->ab", hp * wg, pdot(pt), e_th) * np.sin(thf)[:, None]
        diff_t = np.broadcast_to((Dr * np.sin(thf) * dph / dth)[:, None], (nt - 1, npf))
        a_t, b_t = idx[:-1], idx[1:]
        a = np.concatenate([a_p.ravel(), a_t.ravel()])
        b = np.concatenate([b_p.ravel(), b_t.ravel()])
        f = np.concatenate([flux_p.ravel(), flux_t.ravel()])
        d = np.concatenate([diff_p.ravel(), diff_t.ravel()])
        # flux f from a to b with the central face value, diffusion d (psi_b - psi_a)
        rows = np.concatenate([a, a, b, b])
        cols = np.concatenate([a, b, a, b])
        vals = np.concatenate([-0.5 * f - d, -0.5 * f + d, 0.5 * f + d, 0.5 * f - d])
        M = sparse.csr_matrix((vals, (rows, cols)), shape=(self.n, self.n))
        # the fluxes change psi_i |cell_i|: divide by the cell areas
        return sparse.diags(1.0 / self.area) @ M

    def isotropic(self):
        return np.full(self.n, 1.0 / (4.0 * np.pi))

    def probability(self, psi):
        return psi @ self.area

    def a2(self, psi):
        return np.einsum("...n,nij->...ij", psi, self.m2)

    def a4(self, psi):
        return np.einsum("...n,nijkl->...ijkl", psi, self.m4)


def _rotation_generators(grid, operator_cache={}):
    key = grid.n_theta
    if key not in operator_cache:
        gens = []
        for a in range(3):
            Wa = np.zeros((3, 3))
            b, c = (a + 1) % 3, (a + 2) % 3
            Wa[c, b], Wa[b, c] = 1.0, -1.0  # spin about axis a
            gens.append((Wa, grid.operator(Wa, xi=1.0, Dr=0.0)))
        operator_cache[key] = gens
    return operator_cache[key]


def _ft_rate(A, A4, L, xi, Dr):
    D = 0.5 * (L + L.T)
    W = 0.5 * (L - L.T)
    return (W @ A - A @ W + xi * (D @ A + A @ D - 2.0 * np.einsum("ijkl,kl->ij", A4, D))
            + 2.0 * Dr * (np.eye(3) - 3.0 * A))


def solve(L, times, *, xi=1.0, CI=0.0, kappa=1.0, n_theta=48, psi0=None, n_steps=400, grid=None):
    """A(t) (len(times), 3, 3) of the Folgar-Tucker (``kappa = 1``) or RSC ODF from isotropy.

    Parameters
    ----------
    L : (3, 3) velocity gradient (1/s), steady.
    times : increasing output times (s), the first >= 0.
    xi, CI, kappa : shape factor, interaction coefficient, RSC strain reduction factor.
    n_theta : bands of the grid (``2 n_theta`` sectors).
    psi0 : initial cell values (default isotropic).
    n_steps : exponential steps over ``times[-1]`` for RSC (``kappa < 1``).

    grid : a :class:`SphereGrid` to reuse (then ``n_theta`` is ignored).

    Returns
    -------
    A : (len(times), 3, 3) second moments of the distribution at ``times``.
    """
    L = np.asarray(L, dtype=float)
    times = np.asarray(times, dtype=float)
    grid = grid or SphereGrid(n_theta)
    gd = np.sqrt(2.0 * np.sum((0.5 * (L + L.T)) ** 2))
    Dr = CI * gd
    M = grid.operator(L, xi, Dr)
    psi = grid.isotropic() if psi0 is None else np.asarray(psi0, dtype=float)
    if kappa == 1.0:
        if len(times) == 1:
            out = expm_multiply(M * times[0], psi)[None]
        else:
            out = expm_multiply(M, psi, start=times[0], stop=times[-1], num=len(times), endpoint=True)
            if not np.allclose(np.linspace(times[0], times[-1], len(times)), times, rtol=0, atol=1e-12 * times[-1]):
                out = np.array([expm_multiply(M * t, psi) for t in times])
        return grid.a2(out)
    gens = _rotation_generators(grid)
    h = times[-1] / n_steps

    def spin(ps):
        A = grid.a2(ps)
        rate = _ft_rate(A, grid.a4(ps), L, xi, Dr)
        lam, R = np.linalg.eigh(A)
        rh = R.T @ rate @ R
        Om = np.zeros((3, 3))
        for i in range(3):
            for j in range(3):
                if i != j and abs(lam[j] - lam[i]) > 1e-12:
                    Om[i, j] = rh[i, j] / (lam[j] - lam[i])
        Omega = R @ Om @ R.T  # dR/dt R^T: the spin of the eigenvectors
        # R(Omega) = sum of the generators weighted by the components of Omega
        return sum(Omega[(a + 2) % 3, (a + 1) % 3] * G for a, (_, G) in enumerate(gens))

    out = []
    t = 0.0
    k = 0
    while k < len(times) and times[k] <= 0.0:
        out.append(grid.a2(psi))
        k += 1
    while k < len(times):
        Rm = spin(psi)
        half = expm_multiply((kappa * M + (1.0 - kappa) * Rm) * (0.5 * h), psi)
        Rm = spin(half)
        step = h if t + h <= times[k] + 1e-12 * h else times[k] - t
        psi = expm_multiply((kappa * M + (1.0 - kappa) * Rm) * step, psi)
        t += step
        if t >= times[k] - 1e-12 * h:
            out.append(grid.a2(psi))
            k += 1
    return np.array(out)
