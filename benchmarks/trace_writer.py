"""The trace's CSV formatting, side by side: value by value (``format_value``, which
dispatches on each value's type, row by row) against ``format_block`` (a block of rows
formatted column by column, each column through the one formatter its values' type takes),
for 10^5 rows of 12 reals and of 12 mixed values in blocks of ``BLOCK`` rows; best of 3, the
ratio value-by-value / format_block. The bytes are the same (``tests/unit/test_trace.py``).

Run: ``python benchmarks/trace_writer.py``.
"""

import time

import numpy as np

from master.trace import BLOCK, format_block, format_value

N = 100_000


def by_value(rows) -> str:
    return "".join(",".join(map(format_value, row)) + "\n" for row in rows)


def best_of_3(f, rows) -> float:
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for k in range(0, len(rows), BLOCK):
            f(rows[k:k + BLOCK])
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    reals = [[0.001 * i] + [0.1 * k + 1e-3 * i for k in range(11)] for i in range(N)]
    mixed = [[0.001 * i, i, i % 2 == 0, "s", 0.5] + [0.1 * k for k in range(7)]
             for i in range(N)]
    print(f"{N} rows of 12 values in blocks of {BLOCK} (best of 3)")
    print(f"{'rows':<8}{'value by value':>16}{'format_block':>14}{'ratio':>8}")
    for label, rows in (("reals", reals), ("mixed", mixed)):
        slow = best_of_3(by_value, rows)
        fast = best_of_3(format_block, rows)
        print(f"{label:<8}{slow:15.3f}s{fast:13.3f}s{slow / fast:8.2f}")


if __name__ == "__main__":
    main()
