"""The trace's CSV formatting, side by side: value by value (``format_value``, which
dispatches on each value's type) against ``format_row`` (a row of floats through
``float.__repr__`` at once, other rows value by value), for 10^5 rows of 12 reals and of 12
mixed values; best of 3, the ratio value-by-value / format_row. (The trace writer takes
``format_row`` only where every column is real: the mixed rows show what it would cost
elsewhere.)

Run: ``python benchmarks/trace_writer.py``.
"""

import time

import numpy as np

from master.trace import format_row, format_value

N = 100_000


def best_of_3(f, rows) -> float:
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for row in rows:
            f(row)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    reals = [[0.001 * i] + [0.1 * k + 1e-3 * i for k in range(11)] for i in range(N)]
    mixed = [[0.001 * i, i, i % 2 == 0, "s", 0.5] + [0.1 * k for k in range(7)]
             for i in range(N)]
    print(f"{N} rows of 12 values (best of 3)")
    print(f"{'rows':<8}{'value by value':>16}{'format_row':>12}{'ratio':>8}")
    for label, rows in (("reals", reals), ("mixed", mixed)):
        slow = best_of_3(lambda r: ",".join(map(format_value, r)), rows)
        fast = best_of_3(format_row, rows)
        print(f"{label:<8}{slow:15.3f}s{fast:11.3f}s{slow / fast:8.2f}")


if __name__ == "__main__":
    main()
