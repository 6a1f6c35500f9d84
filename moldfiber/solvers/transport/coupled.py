"""Coupled implicit SUPG transport of A with its kinetics: no splitting error at steady state.

Per layer, the SUPG test function ``N_i + tau u . grad N_i`` is applied to
the whole residual ``u . grad A - f(A)`` (the time derivative lumped):

    M_i (A_i - A_i^old) / dt + sum_j C_ij A_j = sum_j W_ij f(A_j)

with ``C`` the SUPG convection matrix of :mod:`.supg` and ``W`` the SUPG
source weights ``W_ij = M_i delta_ij + sum_e |e| tau_e (u_e . grad N_i) / 3``
(``f`` interpolated with P1 functions). Weighting the source like the
convection makes the scheme consistent; splitting the source off
(``M_i f(A_i)`` only) leaves a streamline-diffusion error, and operator
splitting an O(dt) error at steady state. Measured on the center-gated disk
(``benchmarks/run_time_vs_error.py``): eigenvalue RMSD 0.023 / 0.0099 /
0.0048 / 0.0030 at 20 / 40 / 80 / 160 rings (observed order ~1.1, flattening
at the finest mesh), against 0.026 for Strang splitting at 80 rings; a fully
lumped source gave 0.044 / 0.025 / 0.014.

The system is solved by nonlinear Gauss-Seidel in the streamwise order
(upstream nodes first, by descending pressure). Node ``i`` with its
neighbours frozen is one backward-Euler step of its own kinetics::

    A_i - h_i f(A_i) = B_i,   h_i = W_ii / (M_i/dt + C_ii) <= min(dt, ~h_e/|u|),

solved by Newton's method with a finite-difference 6x6 Jacobian. Backward
Euler is L-stable: a strain per step ``gamma_dot h_i`` far above 1 (the
layers next to the walls) drives A to its local steady state without
sub-steps. A node whose residual is already below ``tol`` is skipped (flow
stopped, or A steady along its streamline), so the work concentrates at the
front; Newton stops at the same ``tol`` (stopping at ``tol / 2`` cost 8 %
more rate evaluations on the 7.6k plate for the same profiles: RMSD against
tol 1e-5 of 0.0004 / 0.0010 / 0.0013 at pos1..3 either way). Newton works on the trace-1 manifold, keeps each node-layer's
Jacobian between solves (chord iterations, renewed when the contraction is
poor) and is damped (backtracking). Should it fail (far from the solution
at a large ``gamma_dot h_i``, or where the pARD diffusion tensor, defined in
the principal frame, jumps at repeated eigenvalues and the backward-Euler
equation has no solution), the node takes the exact flow map of its
kinetics over ``h_i`` (adaptive DOPRI5) from ``B_i`` projected onto the
realizable set, continuous in ``B_i``; such fallbacks are counted. The
projection matters at large steps: ``B_i`` extrapolates the neighbours with
SUPG weights of either sign and can have a negative eigenvalue, where the
closures and the pARD principal frame are undefined and the flow map can diverge.
Should the flow map fail too (its step
limit, ``20000 + 1000 gamma h_i`` steps up to 1e5, where a smooth rate needs
about ``gamma h_i / 0.05``: a tighter limit of ``1000 + 80 gamma h_i`` made
pARD + linear closure fail 6 local solves on the small disk of
``tests/test_transport_stability.py``), 64 backward-Euler sub-steps of ``h_i / 64``; and should those fail,
the node-layer keeps the projected ``B_i`` (advection only) and is counted as failed. Next to such jumps (and at the
singular corners of recovered velocity gradients) a few node-layers can
oscillate between sweeps; after ``max_visits`` solves in a step a node-layer
keeps its last value, and the step's sweeps finish on the others.

The local solve of one node-layer (Newton, the flow-map and sub-stepping
fallbacks) is :mod:`.node_solve`; this module holds the sweeps and the
layer-major packing.
"""

import numpy as np

from moldfiber.jit import jit, pjit, prange
from moldfiber.physics.kernels import NWORK
from moldfiber.physics.tensors import VOIGT_I as _I6
from moldfiber.physics.tensors import VOIGT_J as _J6
from moldfiber.solvers.transport.node_solve import (  # noqa: F401  (ST_*, N_STATS re-exported with the kernel)
    N_STATS, ST_FAILED, ST_FALLBACK, ST_FROZEN, ST_JAC, ST_NEWTON, ST_PROJ, ST_RATES, ST_SKIPS, ST_SWEEPS,
    ST_UPDATES, backward_euler, fallback, rate6, realize6)


@jit
def pack_layer_major(A, A6):
    """``A`` (N, K, 3, 3) into the layer-major Voigt array ``A6`` (K, N, 6).

    Serial: a copy this light gains nothing from threads (and waits for them on a busy machine).
    """
    n, n_layers = A.shape[0], A.shape[1]
    for k in range(n_layers):
        for i in range(n):
            for c in range(6):
                A6[k, i, c] = A[i, k, _I6[c], _J6[c]]


@jit
def rotate6(R, v, out):
    """``R X R^T`` of the symmetric tensor ``X`` given by its Voigt 6-vector ``v``, into ``out`` (Voigt)."""
    X = np.empty((3, 3))
    for c in range(6):
        X[_I6[c], _J6[c]] = v[c]
        X[_J6[c], _I6[c]] = v[c]
    for c in range(6):
        a, b = _I6[c], _J6[c]
        s = 0.0
        for r in range(3):
            t = 0.0
            for q in range(3):
                t += X[r, q] * R[b, q]
            s += R[a, r] * t
        out[c] = s


def connection(normal, rows, cols):
    """Rotations (M, 3, 3) taking each ``normal[cols]`` to ``normal[rows]`` by the smallest angle:
    ``R = I + [w]x + [w]x^2 / (1 + c)``, ``w = n_j x n_i``, ``c = n_j . n_i`` (the identity for equal normals)."""
    a, b = normal[cols], normal[rows]
    w = np.cross(a, b)
    c = np.einsum("ij,ij->i", a, b)
    W = np.zeros((len(w), 3, 3))
    W[:, 0, 1], W[:, 0, 2], W[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    W[:, 1, 0], W[:, 2, 0], W[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    return np.eye(3)[None] + W + (W @ W) / (1.0 + c)[:, None, None]


@jit
def unpack_layer_major(A6, A):
    """The layer-major Voigt array ``A6`` (K, N, 6) into ``A`` (N, K, 3, 3), symmetric (serial)."""
    n, n_layers = A.shape[0], A.shape[1]
    for i in range(n):
        for k in range(n_layers):
            for c in range(6):
                A[i, k, _I6[c], _J6[c]] = A6[k, i, c]
                A[i, k, _J6[c], _I6[c]] = A6[k, i, c]


@pjit
def refresh_gradients(L, L_prev, l_tol, fresh, Lk):
    """Where L changed by more than ``l_tol`` (relative, Frobenius norm: the same in any frame) or
    ``fresh`` is set: ``L_prev <- L``.

    ``L``, ``L_prev`` (N, K, 3, 3); ``fresh`` (K, N) bool, in: forced, out: refreshed;
    ``Lk`` (K, N, 3, 3) receives ``L_prev`` layer-major (the gradients the rates belong to).
    """
    n, n_layers = L.shape[0], L.shape[1]
    for k in prange(n_layers):
        for i in range(n):
            d2 = 0.0
            l2 = 0.0
            for a in range(3):
                for b in range(3):
                    d2 += (L[i, k, a, b] - L_prev[i, k, a, b]) ** 2
                    l2 += L[i, k, a, b] ** 2
            if fresh[k, i] or d2 > l_tol * l_tol * l2:
                fresh[k, i] = True
                for a in range(3):
                    for b in range(3):
                        L_prev[i, k, a, b] = L[i, k, a, b]
            for a in range(3):
                for b in range(3):
                    Lk[k, i, a, b] = L_prev[i, k, a, b]



@pjit
def coupled_gauss_seidel(indptr, indices, diag, C, W, mass, dt, solve_row, fresh, order, A_old, L, P,
                         closure, flowdep, A, F, Jst, jac_ok, tol, max_sweeps, max_newton, max_visits, tol_real, stats,
                         change, rot, rot_on):
    """Nonlinear streamwise Gauss-Seidel on the coupled system, per layer (parallel over layers).

    Layer-major arrays (contiguous per layer): ``A`` (K, N, 6) Voigt, in:
    initial guess, out: solution; ``F`` (K, N, 6)
    the rates ``f(A, L)``, valid on entry where ``fresh`` is False (they
    are recomputed where ``fresh`` is True, e.g. where L changed) and kept
    consistent with ``A``. ``A_old`` (K, N, 6) the previous step, ``L`` (K, N, 3, 3). ``Jst``
    (K, N, 5, 5) and ``jac_ok`` (K, N) keep each node-layer's kinetics
    Jacobian between solves (and steps). A node-layer solved ``max_visits``
    times in one call keeps its last value (counted in ``ST_FROZEN``).
    ``stats[k]`` receives the counters ``ST_*``; ``stats[k, ST_SWEEPS]``
    is -1 if the sweeps did not converge below ``tol``. ``change`` (K, N)
    receives each node-layer's largest update in the last sweep. ``solve_row`` (K, N):
    the node-layers solved (the others keep ``A``). Where ``rot_on[p]`` (nnz,) bool, ``rot[p]`` (nnz, 3, 3)
    turns the neighbour ``j = indices[p]``'s A and rate into row ``i``'s tangent frame (``R A R^T``, the
    smallest rotation between their normals: the connection of a curved or folded midsurface; a planar
    mesh passes ``rot_on`` of length 1, all False).
    """
    n_layers = A.shape[0]
    n = order.shape[0]
    half = (n_layers + 1) // 2
    for p_layer in prange(n_layers):
        # even layers first, then odd: the static chunks of prange then mix core and wall layers
        # (the core costs ~1.6x a wall layer; contiguous chunks left one thread 1.3x the work)
        k = 2 * p_layer if p_layer < half else 2 * (p_layer - half) + 1
        a = np.empty((3, 3))
        r = np.empty((3, 3))
        wk = np.empty((NWORK, 3, 3))
        lam = np.zeros(3)
        R = np.zeros((3, 3))
        xp = np.empty(6)
        fp = np.empty(6)
        res = np.empty(6)
        J = np.empty((6, 6))
        work = (a, r, wk, lam, R, xp, fp, res, J)
        x = np.empty(6)
        fx = np.empty(6)
        B = np.empty(6)
        x0 = np.empty(6)
        kst = np.empty((7, 3, 3))
        ra = np.empty(6)
        rf = np.empty(6)
        st = np.zeros(N_STATS, dtype=np.int64)   # local counters (no false sharing between threads)
        for i in range(A.shape[1]):
            if fresh[k, i]:
                for c in range(6):
                    x[c] = A[k, i, c]
                rate6(x, L[k, i], P, closure, flowdep, a, r, wk, lam, R, fx)
                for c in range(6):
                    F[k, i, c] = fx[c]
                st[ST_RATES] += 1
        st[ST_SWEEPS] = -1
        dirty = np.ones(A.shape[1], dtype=np.bool_)
        visits = np.zeros(A.shape[1], dtype=np.int64)
        for sweep in range(max_sweeps):
            dmax = 0.0
            for q in range(n):
                i = order[q]
                if not dirty[i]:
                    continue
                dirty[i] = False
                change[k, i] = 0.0
                if not solve_row[k, i]:
                    continue
                d = mass[i] / dt + C[k, diag[i]]
                h = W[k, diag[i]] / d
                for c in range(6):
                    B[c] = mass[i] / dt * A_old[k, i, c]
                for p in range(indptr[i], indptr[i + 1]):
                    j = indices[p]
                    if j != i:
                        cp = C[k, p]
                        wp = W[k, p]
                        if rot_on.size > 1 and rot_on[p]:
                            rotate6(rot[p], A[k, j], ra)
                            rotate6(rot[p], F[k, j], rf)
                            for c in range(6):
                                B[c] += wp * rf[c] - cp * ra[c]
                        else:
                            for c in range(6):
                                B[c] += wp * F[k, j, c] - cp * A[k, j, c]
                rmax = 0.0
                for c in range(6):
                    B[c] /= d
                    x[c] = A[k, i, c]
                    fx[c] = F[k, i, c]
                    rmax = max(rmax, abs(x[c] - h * fx[c] - B[c]))
                if rmax < tol:
                    st[ST_SKIPS] += 1
                    continue
                visits[i] += 1
                if visits[i] > max_visits:  # oscillates (see the module notes): keep the last value
                    st[ST_FROZEN] += 1
                    continue
                st[ST_UPDATES] += 1
                ok, jok = backward_euler(x, fx, B, h, L[k, i], P, closure, flowdep, tol, max_newton, work,
                                          Jst[k, i], jac_ok[k, i], st)
                jac_ok[k, i] = jok
                if not ok:  # the fallbacks (node_solve.fallback): flow map, sub-steps, the advected value
                    st[ST_FALLBACK] += 1
                    jac_ok[k, i] = False
                    fallback(x, fx, B, h, L[k, i], P, closure, flowdep, tol, max_newton, tol_real, work, kst,
                             x0, Jst[k, i], st)
                realize6(x, fx, L[k, i], P, closure, flowdep, tol_real, work, st)
                for c in range(6):
                    change[k, i] = max(change[k, i], abs(x[c] - A[k, i, c]))
                    A[k, i, c] = x[c]
                    F[k, i, c] = fx[c]
                dmax = max(dmax, change[k, i])
                if change[k, i] >= tol:  # the neighbours see a new value: visit them again
                    for p in range(indptr[i], indptr[i + 1]):
                        dirty[indices[p]] = True
            if dmax < tol:
                st[ST_SWEEPS] = sweep + 1
                break
        for m in range(N_STATS):
            stats[k, m] = st[m]
