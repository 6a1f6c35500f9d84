"""The interface every case solver implements (see :mod:`moldfiber.pipeline.registry`)."""

__all__ = ["Solver"]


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
