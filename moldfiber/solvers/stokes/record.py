"""Per-node records of a Stokes fill: the flow type when the front passes (seed Fig. 14b)."""

import numpy as np

__all__ = ["AtFill"]


class AtFill:
    """Callback that keeps, for every node, Mz and L of the first step in which it is full.

    The seed paper's Figure 14b plots Mz through the thickness "once the node is fully filled
    for the first time": the flow type of the front passing the node. ``mz`` (n,) and ``L``
    (n, 3, 3) hold it (NaN / 0 for nodes never reached); combine it with other callbacks in a
    :class:`moldfiber.solvers.callbacks.StepCallbacks`. Nodes that fill in the last step keep the value of their last step as a partly
    filled (front) node; nodes a step fills from empty (overflow) have none (NaN).
    """

    def __init__(self, n_nodes):
        self.mz = np.full(n_nodes, np.nan)
        self.L = np.zeros((n_nodes, 3, 3))
        self.done = np.zeros(n_nodes, dtype=bool)

    def __call__(self, step):
        sel = (step.filled | step.wet) & ~self.done  # a wet node's value is provisional until it is full
        self.mz[sel] = step.mz[sel, 0]
        self.L[sel] = step.L[sel, 0]
        self.done |= step.filled
