"""The memo of exact steps: it changes no bit, keeps what fits and forgets on a new key."""

from direct_str_ros.core.plant import advance_with_actuator, plant_memo
from direct_str_ros.core.sample_period import period_ns, seconds
from direct_str_ros.core.step_memo import memo_keep, memo_row, MEMO_ROWS, step_memo
import numpy as np


def tick_lengths(rate_hz, ticks):
    """Return t_k - t_(k-1) of the ticks, as the nodes compute them."""
    step = period_ns(rate_hz)
    return [seconds(k * step) - seconds((k - 1) * step) for k in range(1, ticks + 1)]


def remember(memo, key, h):
    """Look ``h`` up; keep it (its value 10*h) if it is not there; return what was found."""
    row, found = memo_row(memo, *key, h)
    if not found:
        memo[row, 1] = 10 * h
        memo_keep(memo, row, h)
    assert memo[row, 1] == 10 * h
    return row, found


def test_a_tick_loop_takes_few_distinct_lengths_and_the_memo_keeps_them_all():
    lengths = tick_lengths(500.0, 20000)
    assert 1 < len(set(lengths)) <= MEMO_ROWS
    memo = step_memo(2)
    found = [remember(memo, (-1.0, 2.0), h)[1] for h in lengths]
    assert found.count(False) == len(set(lengths))
    assert int(memo[0, 2]) == len(set(lengths))


def test_a_full_memo_computes_into_its_last_row_and_keeps_what_it_kept():
    memo = step_memo(2, rows=3)
    lengths = [0.001 * (1 + k) for k in range(6)]
    rows = [remember(memo, (-1.0, 2.0), h)[0] for h in lengths]
    assert rows == [1, 2, 3, 4, 4, 4] and int(memo[0, 2]) == 3
    assert [remember(memo, (-1.0, 2.0), h) for h in lengths[:3]] == [
        (1, True), (2, True), (3, True)]
    assert remember(memo, (-1.0, 2.0), lengths[4]) == (4, False)


def test_a_new_key_forgets_the_old_steps():
    memo = step_memo(2)
    remember(memo, (-1.0, 2.0), 0.01)
    assert memo_row(memo, -1.0, 2.0, 0.01) == (1, True)
    remember(memo, (-3.0, 2.0), 0.01)
    assert int(memo[0, 2]) == 1 and tuple(memo[0, :2]) == (-3.0, 2.0)
    assert memo_row(memo, -1.0, 2.0, 0.01) == (1, False)  # asked again: computed again


def test_actuator_steps_from_the_memo_equal_steps_computed_anew_bit_for_bit():
    kept, fresh = np.zeros(3), np.zeros(3)
    memo = plant_memo()
    schedule = ((0.0, 1.5005), (-1.0, -2.0), (2.0, 1.0))  # changes inside a tick
    for k, h in enumerate(tick_lengths(1000.0, 3000), start=1):
        t0 = seconds((k - 1) * period_ns(1000.0))
        u = np.sin(0.01 * k)
        advance_with_actuator(memo, *schedule, 15.0, 0.9, kept, u, t0, t0 + h)
        advance_with_actuator(plant_memo(), *schedule, 15.0, 0.9, fresh, u, t0, t0 + h)
        assert np.array_equal(kept, fresh), k
