"""The checkpoint layout (format 3, issue 20): arrays as base64 of their little-endian bytes,
read back bit for bit and checked against their type and shape; the log rows as columns."""
import base64
import json
import math

import numpy as np
import pytest

from search.problem.archive import LOG_COLUMNS
from search.runs.checkpoint import (FORMAT, CheckpointError, read_checkpoint,
                                    write_checkpoint)
from search.runs.runner import columns_of_rows, rows_of_columns


def test_arrays_come_back_bit_for_bit(tmp_path):
    """Floats of every kind (NaN with a payload, -0.0, infinities, subnormals), int64 extremes,
    booleans, empty and 3-D arrays, beside plain numbers: the same bytes, types and shapes."""
    payload_nan = np.frombuffer(np.array([0x7FF8_0000_0000_1234], dtype="<u8").tobytes(),
                                dtype="<f8")[0]
    floats = np.array([payload_nan, -0.0, np.inf, -np.inf, 5e-324, 1 / 3, -1e308])
    state = {"floats": floats, "ints": np.array([-2**63, 2**63 - 1, 0]),
             "flags": np.array([[True, False], [False, True]]), "empty": np.zeros((0, 4)),
             "cube": np.arange(24.0).reshape(2, 3, 4), "strided": np.arange(10.0)[::3],
             "big_endian": np.arange(3.0).astype(">f8"), "plain": [1, 2.5, None],
             "nested": {"x": np.array([7])}}
    path = tmp_path / "checkpoint.json"
    write_checkpoint(path, state)
    text = path.read_text()
    assert json.loads(text)["format"] == FORMAT == 3
    back = read_checkpoint(path)
    for key in ("floats", "ints", "flags", "empty", "cube", "strided", "big_endian"):
        native = state[key].astype(state[key].dtype.newbyteorder("="))
        assert back[key].dtype == native.dtype and back[key].shape == native.shape, key
        assert back[key].tobytes() == np.ascontiguousarray(native).tobytes(), key
        assert back[key].flags.writeable
    assert back["big_endian"].tolist() == [0.0, 1.0, 2.0]
    assert back["plain"] == [1, 2.5, None] and back["nested"]["x"].tolist() == [7]
    encoded = json.loads(text)["floats"]
    assert base64.b64decode(encoded["base64"]) == floats.astype("<f8").tobytes()


def test_another_array_type_is_refused_when_written(tmp_path):
    """float32 is not read back, so it is not written: TypeError naming the type."""
    with pytest.raises(TypeError, match="float32"):
        write_checkpoint(tmp_path / "checkpoint.json", {"x": np.zeros(2, dtype=np.float32)})


def good_array():
    return {"__array__": "float64", "shape": [2],
            "base64": base64.b64encode(np.array([1.0, 2.0]).tobytes()).decode()}


#: Malformed arrays, and what the error says.
BAD_ARRAYS = {
    "bytes-short": ({**good_array(), "shape": [3]}, "shape (3,) and type float64 in 16 bytes"),
    "bytes-long": ({**good_array(), "shape": [1]}, "in 16 bytes"),
    "int-bytes-of-floats": ({**good_array(), "__array__": "int64", "shape": [3]},
                            "type int64 in 16 bytes"),
    "shape-negative": ({**good_array(), "shape": [-2]}, "array of shape"),
    "shape-text": ({**good_array(), "shape": ["2"]}, "array of shape"),
    "shape-bool": ({**good_array(), "shape": [True, 2]}, "array of shape"),
    "shape-not-list": ({**good_array(), "shape": 2}, "array of shape"),
    "type": ({**good_array(), "__array__": "object"}, "unexpected type"),
    "not-base64": ({**good_array(), "base64": "!!!!"}, "damaged checkpoint"),
    "base64-number": ({**good_array(), "base64": 5}, "damaged checkpoint"),
    "format-2-data": ({"__array__": "float64", "shape": [2], "data": [1.0, 2.0]},
                      "damaged checkpoint"),
}


@pytest.mark.parametrize("array, says", BAD_ARRAYS.values(), ids=BAD_ARRAYS.keys())
def test_malformed_arrays_are_a_damaged_checkpoint(tmp_path, array, says):
    """An array whose bytes do not make its type and shape: CheckpointError naming the file
    and what is wrong."""
    path = tmp_path / "checkpoint.json"
    path.write_text(json.dumps({"format": FORMAT, "archive": {"genomes": array}}))
    with pytest.raises(CheckpointError, match="checkpoint.json.*--force") as error:
        read_checkpoint(path)
    assert says in str(error.value)


def test_a_checkpoint_of_format_2_is_refused(tmp_path):
    """The earlier layout (arrays as JSON numbers) is refused, not guessed at."""
    path = tmp_path / "checkpoint.json"
    path.write_text(json.dumps({"format": 2, "rows": [], "archive": {
        "genomes": {"__array__": "float64", "shape": [1], "data": [1.0]}}}))
    with pytest.raises(CheckpointError, match="not a checkpoint of format 3.*--force"):
        read_checkpoint(path)


def test_log_rows_round_trip_as_columns(tmp_path):
    """Rows -> columns -> checkpoint -> rows: the same values of the same Python types (the
    counts ints, the rest floats: convergence.csv is written from them again)."""
    rows = [dict(zip(LOG_COLUMNS, (g, 16 * (g + 1), math.inf if g == 0 else 1e-5 / (g + 1),
                                   math.nan if g == 0 else -0.0, 0.25, g, 1 / 3, 16 - g,
                                   0.1 * g)))
            for g in range(3)]
    path = tmp_path / "checkpoint.json"
    write_checkpoint(path, {"rows": columns_of_rows(rows)})
    back = rows_of_columns(read_checkpoint(path)["rows"])
    assert repr(back) == repr(rows)
    assert [type(v) for v in back[1].values()] == [type(v) for v in rows[1].values()]
    assert rows_of_columns(columns_of_rows([])) == []
    columns = columns_of_rows(rows)
    with pytest.raises(ValueError):
        rows_of_columns({**columns, "generation": columns["generation"][:2]})
    with pytest.raises(ValueError):
        rows_of_columns({k: v for k, v in columns.items() if k != "wall_time"})
    with pytest.raises(ValueError):
        rows_of_columns({**columns, "generation": [0, 1, 2]})
