"""The solver registry: ``[numerics] solver`` name -> the object that runs a case with it.

A solver subclasses :class:`Solver`: it says which case keys it honours
(``honours``: table -> keys, ``"*"`` for all keys of a table), checks a case
against them (:meth:`Solver.check`: a key the case file *set* that the solver
cannot honour is an error naming the key, the solver and the file; a default
left untouched is fine) and runs it (:meth:`Solver.run`, returning the one
:class:`moldfiber.pipeline.summary.Summary`). Registering a new solver is one
:func:`register` call.
"""

__all__ = ["Solver", "SOLVERS", "register", "get_solver"]

SOLVERS = {}


class Solver:
    """The interface of a case solver.

    Attributes
    ----------
    name : str
        The ``[numerics] solver`` name.
    honours : dict of str -> set of str or "*"
        Per table of the case file, the keys this solver uses (``"*"``: every key of the table).
        A table not listed is not used at all.
    notes : dict of str -> str
        Optional reason per ``table.key`` or table, added to the error message.
    """

    name = ""
    honours = {}
    notes = {}

    def check(self, case):
        """Raise ``ValueError`` for the first key the case file set that this solver does not honour."""
        for dotted in sorted(case.given):
            table, _, key = dotted.partition(".")
            if not key:
                continue
            keys = self.honours.get(table, set())
            if keys == "*" or key in keys:
                continue
            what = f"[{table}] {key}"
            note = self.notes.get(dotted) or self.notes.get(table)
            raise ValueError(f"case file {case.path}: {what} is not used by solver {self.name}"
                             + (f" ({note})" if note else ""))

    def run(self, case, out, *, progress=True, on_step=()):
        """Run ``case`` into the folder ``out``; return its :class:`~moldfiber.pipeline.summary.Summary`.

        ``on_step``: extra callables, each called with every fill step after the solver's own.
        """
        raise NotImplementedError


def register(solver):
    """Add a :class:`Solver` instance to the registry under its name; return it."""
    if not solver.name:
        raise ValueError(f"solver {solver!r} has no name")
    SOLVERS[solver.name] = solver
    return solver


def get_solver(name, where=""):
    """The registered solver ``name``; an unknown name is an error listing the valid ones."""
    _load_builtin()
    if name not in SOLVERS:
        raise ValueError(f"{where}unknown [numerics] solver {name!r}; valid solvers: {', '.join(SOLVERS)}")
    return SOLVERS[name]


def _load_builtin():
    """Import the built-in solvers (they register themselves)."""
    import moldfiber.pipeline.hele_shaw  # noqa: F401
    import moldfiber.pipeline.stokes  # noqa: F401
