"""The JSON every writer uses: the json module's reading of it is the object written, NaN refused, values on one line."""

import json
import math

import pytest

from isu_bench.rig.fileio import json_bytes


def test_what_is_written_reads_back_as_the_json_modules_own_encoding():
    obj = {"a": [1, 2.5, None, "s", True], "b": {}, "c": [], "d": [{"x": 1e-300}, [3, [4]], "t"], 7: False,
           "nested": {"q": [[1, 2], [3]], "e": {"f": "ü"}}, "tuple": (1, 2)}
    text = json_bytes(obj).decode()
    assert json.loads(text) == json.loads(json.dumps(obj))
    assert text.endswith("}\n") and '"a": [1, 2.5, null, "s", true]' in text  # plain values on one line
    assert '\n  "d": [\n    {\n      "x": 1e-300\n    },' in text  # objects indented by two spaces a level


def test_a_nan_is_refused():
    with pytest.raises(ValueError):
        json_bytes({"a": [1.0, math.nan]})
