"""The trace's CSV literals (master.trace): a row is written as value-by-value formatting
would write it, whatever its types."""

import numpy as np
import pytest

from master.trace import format_row, format_value

ROWS = [
    [0.0, 0.1, -0.0, 1e-320, 1.7976931348623157e308, float("nan"), float("inf"), 2.5],
    [0.01, np.float64(0.1), np.float64(-3.25e-7)],  # float subclasses: the float's literal
    [0.02, True, 1.5],  # a boolean in a real column: 1, as value by value
    [0.03, np.float32(0.1), 0.5],  # not a float: value by value
    [0.04, 3, np.int64(-2), 2**64 - 1, 0.5],
    [0.05, 'a "quoted", string', "", b"\x00\xff", 1.0],
    [0.06],
]


@pytest.mark.parametrize("row", ROWS)
def test_a_row_is_what_value_by_value_formatting_writes(row):
    assert format_row(row) == ",".join(format_value(v) for v in row)
