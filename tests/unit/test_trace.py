"""The trace's CSV literals (master.trace): a block of rows, formatted column by column, is
written as value-by-value formatting would write it, whatever its types."""

import numpy as np
import pytest

from master.trace import format_block, format_value

ROWS = [
    [0.0, 0.1, -0.0, 1e-320, 1.7976931348623157e308, float("nan"), float("inf"), 2.5],
    [0.01, np.float64(0.1), np.float64(-3.25e-7)],  # float subclasses: the float's literal
    [0.02, True, 1.5],  # a boolean in a real column: 1, as value by value
    [0.03, np.float32(0.1), 0.5],  # not a float: value by value
    [0.04, 3, np.int64(-2), 2**64 - 1, 0.5],
    [0.05, 'a "quoted", string', "", b"\x00\xff", 1.0],
    [0.06, np.bool_(True), False, "\u00fcber\n2", -(2**63)],
    [0.07],
]


def by_value(rows) -> str:
    return "".join(",".join(format_value(v) for v in row) + "\n" for row in rows)


@pytest.mark.parametrize("row", ROWS)
def test_a_row_is_what_value_by_value_formatting_writes(row):
    assert format_block([row]) == by_value([row])


def test_a_block_whose_columns_mix_types_is_what_value_by_value_writes():
    """Columns of one plain type take the column formatter; a column where rows differ in
    type (an int among floats, a bool among ints, numpy scalars) goes value by value."""
    rows = [[0.1 * i, float(i), i, i % 2 == 0, f"s{i}", i if i % 3 else float(i),
             np.int64(i) if i % 2 else i, True if i == 4 else i] for i in range(9)]
    assert format_block(rows) == by_value(rows)
    assert format_block([]) == ""
