"""The one way to hand a fill's steps to several consumers: a list of callables called in order."""

__all__ = ["StepCallbacks"]


class StepCallbacks(list):
    """Fill-step callback that calls each of its members with every step, in order.

    A solver takes one ``callback``; frame writers, recorders and orientation transports are
    plain callables ``f(step)`` collected here. ``None`` members are skipped when added.
    """

    def __init__(self, *fns):
        super().__init__(fn for fn in fns if fn is not None)

    def __call__(self, step):
        for fn in self:
            fn(step)
