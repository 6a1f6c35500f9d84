"""The solver registry: ``[numerics] solver`` name -> the object that runs a case with it.

A solver subclasses :class:`~moldfiber.pipeline.solver.Solver`: it says which case keys it honours
(``honours``: table -> keys, ``"*"`` for all keys of a table), checks a case
against them (:meth:`Solver.check`: a key the case file *set* that the solver
cannot honour is an error naming the key, the solver and the file; a default
left untouched is fine) and runs it (:meth:`Solver.run`, returning the one
:class:`moldfiber.pipeline.summary.Summary`). Registering a new solver is one
:func:`register` call.
"""

from moldfiber.pipeline.hele_shaw import HeleShaw
from moldfiber.pipeline.solver import Solver
from moldfiber.pipeline.stokes import Stokes

__all__ = ["Solver", "SOLVERS", "register", "get_solver"]

#: ``[numerics] solver`` name -> solver object: the built-in solvers, and those added by :func:`register`
SOLVERS = {s.name: s for s in (HeleShaw(), Stokes(2), Stokes(3))}


def register(solver):
    """Add a :class:`Solver` instance to the registry under its name; return it."""
    if not solver.name:
        raise ValueError(f"solver {solver!r} has no name")
    SOLVERS[solver.name] = solver
    return solver


def get_solver(name, where=""):
    """The registered solver ``name``; an unknown name is an error listing the valid ones."""
    if name not in SOLVERS:
        raise ValueError(f"{where}unknown [numerics] solver {name!r}; valid solvers: {', '.join(SOLVERS)}")
    return SOLVERS[name]
