"""The one JSON helper: numpy values become plain JSON values."""

import json

import numpy as np

from moldfiber.io.jsonable import to_jsonable


def test_numpy_values_round_trip_through_json():
    data = {"a": np.arange(3.0), 1: (np.float64(0.5), np.int64(2)), "b": [np.bool_(True), "s", None]}
    out = json.loads(json.dumps(to_jsonable(data)))
    assert out == {"a": [0.0, 1.0, 2.0], "1": [0.5, 2], "b": [True, "s", None]}
    assert type(out["1"][1]) is int
