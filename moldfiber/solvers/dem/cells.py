"""Counting sort of items into cells, shared by the pair searches."""

import numpy as np

from moldfiber.jit import jit


@jit
def cell_sort(cid, ntot):
    """Counting sort of items by cell id: ``order[start[c]:start[c + 1]]`` are the items of cell c."""
    start = np.zeros(ntot + 1, np.int64)
    for i in range(cid.size):
        start[cid[i] + 1] += 1
    for c in range(ntot):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(cid.size, np.int64)
    for i in range(cid.size):
        order[fill[cid[i]]] = i
        fill[cid[i]] += 1
    return start, order
