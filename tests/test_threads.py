"""aam.threads.map_on_threads: in order, the items read as the work goes, the first error raised in order."""

import threading
import time

import pytest

from aam.threads import map_on_threads


def test_results_in_order_from_several_threads():
    names = set()

    def slow_square(x):
        names.add(threading.current_thread().name)
        time.sleep(0.002 * (x % 3))            # finished out of order
        return x * x

    assert list(map_on_threads(slow_square, range(20), threads=3)) == [x * x for x in range(20)]
    assert len(names) > 1 and threading.current_thread().name not in names


def test_items_read_as_the_work_goes():
    read = []

    def items():
        for x in range(100):
            read.append(x)
            yield x

    results = map_on_threads(lambda x: x, items(), threads=2, ahead=2)
    assert next(results) == 0
    assert len(read) <= 2 * 2 + 1              # not the whole generator
    results.close()


@pytest.mark.parametrize("threads", [1, 2])
def test_the_first_error_is_raised_in_order(threads):
    def fail_on_three(x):
        if x >= 3:
            raise ValueError(f"item {x}")
        return x

    got = []
    with pytest.raises(ValueError, match="item 3"):
        for value in map_on_threads(fail_on_three, range(10), threads=threads):
            got.append(value)
    assert got == [0, 1, 2]
