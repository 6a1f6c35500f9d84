"""Sparse SPD solves for the pressure: SuperLU (COLAMD ordering) or smoothed-aggregation AMG + CG.

Measured on 26k unknowns (2 cores): SuperLU with COLAMD 0.37 s, with the
minimum-degree ordering of A^T + A 246 s (!), AMG setup 0.39 s + CG 0.86 s.

Within one step (the Picard iterations) the node set is fixed and only the
fluidities change: the LU factors (or the AMG hierarchy) of the first
iteration precondition CG for the later ones, and the previous pressure is
the initial guess, so a step costs one factorization.
"""

import logging

import numpy as np
import scipy.sparse.linalg as spla

logger = logging.getLogger(__name__)

METHODS = ("auto", "direct", "amg")
AUTO_AMG_ABOVE = 20000  # unknowns; measured crossover on 2 cores (benchmarks/filling.py)


class LinearSolver:
    """Solve ``A x = b`` for the symmetric positive definite pressure matrix.

    Parameters
    ----------
    method : str
        ``"direct"``, ``"amg"`` or ``"auto"``.
    rtol : float
        Relative residual of the iterative solves.
    """

    def __init__(self, method="auto", rtol=1e-11):
        if method not in METHODS:
            raise ValueError(f"unknown linear solver {method!r}; valid: {', '.join(METHODS)}")
        self.method, self.rtol = method, rtol
        self.n_iter = 0
        self.new_system()

    def new_system(self):
        """Forget the factors, the hierarchy and the initial guess (the node set changed)."""
        self._lu, self._ml, self._x = None, None, None

    def _pcg(self, A, b, M):
        count = [0]

        def cb(_):
            count[0] += 1

        x, info = spla.cg(A, b, x0=self._x, rtol=self.rtol, atol=0.0, M=M, maxiter=200, callback=cb)
        self.n_iter += count[0]
        return x, info == 0

    def solve(self, A, b):
        """Solve; within one system (same node set) later calls are preconditioned by the first."""
        A = A.tocsr()
        if np.linalg.norm(b) == 0:
            return np.zeros_like(b)
        use_amg = self.method == "amg" or (self.method == "auto" and A.shape[0] > AUTO_AMG_ABOVE)
        if use_amg:
            import pyamg

            if self._ml is None:
                self._ml = pyamg.smoothed_aggregation_solver(A, symmetry="hermitian", max_coarse=500)
            x, ok = self._pcg(A, b, self._ml.aspreconditioner(cycle="V"))
            if not ok:
                logger.warning("AMG-CG did not reach rtol %.1e; falling back to SuperLU", self.rtol)
                x = spla.splu(A.tocsc(), permc_spec="COLAMD").solve(b)
        elif self._lu is None:
            self._lu = spla.splu(A.tocsc(), permc_spec="COLAMD")
            x = self._lu.solve(b)
        else:  # the factors of the first Picard matrix precondition the later ones
            lu = self._lu
            M = spla.LinearOperator(A.shape, matvec=lu.solve, dtype=float)
            x, ok = self._pcg(A, b, M)
            if not ok:
                self._lu = spla.splu(A.tocsc(), permc_spec="COLAMD")
                x = self._lu.solve(b)
        self._x = x
        return x
