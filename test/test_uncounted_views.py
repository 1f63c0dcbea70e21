"""The compiled loop's views without reference counts: every array, found from the types."""

from typing import NamedTuple

from direct_str_ros.offline.compiled_loop import available
import numpy as np
import pytest

pytestmark = pytest.mark.skipif(not available(), reason='numba is not installed')


class Inner(NamedTuple):
    """A named tuple inside another, as the self-tuner's settings and state are."""

    values: np.ndarray
    scale: float


class Outer(NamedTuple):
    """A run's part: arrays, a number, a tuple of numbers and a named tuple."""

    first: np.ndarray
    count: int
    pair: tuple[float, float]
    inner: Inner
    second: np.ndarray


def _probes():
    """Return compiled probes: whether an array is counted, and a write through the views."""
    import numba
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    from direct_str_ros.offline.compiled_loop import _uncounted

    @intrinsic
    def counted(typing_context, array):
        """Tell whether numba holds a reference count of ``array`` (its meminfo not null)."""
        def generate(context, builder, signature, arguments):
            view = context.make_array(signature.args[0])(context, builder, arguments[0])
            null = cgutils.get_null_value(view.meminfo.type)
            return builder.icmp_unsigned('!=', view.meminfo, null)
        return types.boolean(array), generate

    @numba.njit
    def probe(outer, table):
        """Return, for each array, whether it is counted before and after ``_uncounted``."""
        viewed, viewed_table = _uncounted((outer, table))
        return ((counted(outer.first), counted(outer.inner.values), counted(outer.second),
                 counted(table)),
                (counted(viewed.first), counted(viewed.inner.values), counted(viewed.second),
                 counted(viewed_table)))

    @numba.njit
    def write(outer, table):
        """Write through the views into every array; return the views' other fields."""
        viewed, viewed_table = _uncounted((outer, table))
        viewed.first[1] = 10.0
        viewed.inner.values[0] = 20.0
        viewed.second[2] = 30.0
        viewed_table[1, 0] = 40.0
        return viewed.count, viewed.pair, viewed.inner.scale, viewed.first.shape[0], \
            viewed_table.shape

    return probe, write


def run_part():
    return Outer(np.zeros(3), 7, (0.5, -1.5), Inner(np.ones(2), 2.5), np.arange(4.0)), \
        np.zeros((2, 3))


def test_every_array_at_any_depth_is_viewed_without_counts():
    probe, _ = _probes()
    before, after = probe(*run_part())
    # the probe sees the counts numba holds of the arrays it was given...
    assert before == (True, True, True, True)
    # ...and none on the views, the named tuple's inside it included
    assert after == (False, False, False, False)


def test_the_views_are_of_the_callers_memory_and_the_rest_is_unchanged():
    _, write = _probes()
    part, table = run_part()
    others = write(part, table)
    assert others == (7, (0.5, -1.5), 2.5, 3, (2, 3))
    assert part.first.tolist() == [0.0, 10.0, 0.0]
    assert part.inner.values.tolist() == [20.0, 1.0]
    assert part.second.tolist() == [0.0, 1.0, 30.0, 3.0]
    assert table.tolist() == [[0.0, 0.0, 0.0], [40.0, 0.0, 0.0]]
