"""Generalized-Newtonian Stokes filling for thick and complex parts (Taylor-Hood P2-P1, scikit-fem).

* :mod:`.flow`: the Stokes system, its solvers (direct; MINRES + AMG block
  preconditioner) and the generalized-Newtonian Picard iteration.
* :mod:`.reference`: closed-form slot and duct flows (the tests' references).
"""

from moldfiber.solvers.stokes.flow import SOLVERS, StokesSolution, StokesSystem, picard

__all__ = ["StokesSystem", "StokesSolution", "picard", "SOLVERS"]
