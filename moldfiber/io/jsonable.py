"""numpy values as plain JSON values: the one helper of every JSON writer."""

import numpy as np

__all__ = ["to_jsonable"]


def to_jsonable(x):
    """``x`` with numpy arrays as lists, numpy scalars as Python numbers, dict keys as str.

    Dicts, lists and tuples are converted recursively; anything else is
    returned as it is (``json.dumps`` then rejects what it cannot write).
    Use as ``json.dumps(to_jsonable(obj))``.
    """
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x
