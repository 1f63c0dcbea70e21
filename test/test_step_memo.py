"""The memo of exact steps: it changes no bit, finds a kept step at once, forgets on a new key."""

from fractions import Fraction
import math

from direct_str_ros.core.discretization import zoh_coefficients
from direct_str_ros.core.exact_steps import empty_table
from direct_str_ros.core.plant import (
    advance_output, advance_with_actuator, plant_memo, plant_step)
from direct_str_ros.core.sample_period import period_ns, seconds
from direct_str_ros.core.step_memo import memo_keep, memo_row, MEMO_ROWS, memo_slot, step_memo
import numpy as np
import pytest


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


@pytest.mark.parametrize('rate_hz', [50.0, 100.0, 333.0, 500.0, 1000.0])
def test_a_tick_loops_few_lengths_take_rows_of_their_own_and_are_computed_once(rate_hz):
    lengths = tick_lengths(rate_hz, int(400 * rate_hz))  # 400 s of ticks
    distinct = set(lengths)
    assert 1 < len(distinct) <= 30
    memo = step_memo(2)  # (lengths that share a row never alternate: each computed once)
    found = [remember(memo, (-1.0, 2.0), h)[1] for h in lengths]
    assert found.count(False) == len(distinct)
    # each row by hand: the distance to the first length in its units, exact fractions
    first = Fraction(lengths[0])
    unit = Fraction(math.ulp(lengths[0]))
    for h in distinct:
        distance = (Fraction(h) - first) / unit
        assert distance.denominator == 1
        assert memo_slot(memo, h) == 1 + int(distance) % MEMO_ROWS


def test_two_lengths_that_share_a_row_replace_each_other_and_are_never_confused():
    memo = step_memo(2, rows=1)  # one row: every length shares it
    assert [remember(memo, (-1.0, 2.0), h) for h in (0.01, 0.01, 0.02, 0.01)] == [
        (1, False), (1, True), (1, False), (1, False)]


@pytest.mark.parametrize('origin', [0.002, math.nan, math.inf, 0.0, 1e-300])
@pytest.mark.parametrize('h', [math.nan, math.inf, -math.inf, 0.0, -0.002, 1e300, 3e-7])
def test_any_length_has_a_row_in_the_memo_whatever_its_origin(origin, h):
    memo = step_memo(2)
    memo_row(memo, -1.0, 2.0, origin)
    row = memo_slot(memo, h)
    assert 1 <= row <= MEMO_ROWS
    assert memo_row(memo, -1.0, 2.0, h) == (row, memo[row, 0] == h)


def test_a_new_key_forgets_the_old_steps():
    memo = step_memo(2)
    row, _ = remember(memo, (-1.0, 2.0), 0.01)
    assert memo_row(memo, -1.0, 2.0, 0.01) == (row, True)
    remember(memo, (-3.0, 2.0), 0.01)
    assert tuple(memo[0, :2]) == (-3.0, 2.0)
    assert np.isnan(memo[1:, 0]).sum() == MEMO_ROWS - 1  # the one step of the new key
    assert memo_row(memo, -1.0, 2.0, 0.01) == (row, False)  # asked again: computed again


@pytest.mark.parametrize('scalar_steps', [True, False], ids=['kept', 'computed'])
def test_first_order_steps_from_the_memo_equal_the_exponentials_bit_for_bit(scalar_steps):
    # the plant's own step against zoh_coefficients computed at every piece, by hand; the
    # compiled loop's memo keeps the scalar steps, the nodes' (CPython) computes them
    memo = plant_memo(scalar_steps)
    times, a, b = (0.0, 1.5005), (-1.0, -2.0), (2.0, 1.0)  # changes inside a tick
    y = expected = 0.3
    for k, h in enumerate(tick_lengths(1000.0, 3000), start=1):
        t0 = seconds((k - 1) * period_ns(1000.0))
        u = math.sin(0.01 * k)
        y = advance_output(memo, times, a, b, y, u, t0, t0 + h)
        t, interval = t0, 0 if t0 < times[1] else 1
        while True:
            end = min(times[1], t0 + h) if interval == 0 else t0 + h
            phi, gamma = zoh_coefficients(a[interval], b[interval], end - t)
            expected = phi * expected + gamma * u
            if end >= t0 + h:
                break
            t, interval = end, 1
        assert y == expected, k
    kept = np.count_nonzero(~np.isnan(memo[1:, 0]))
    assert (kept > 0) == scalar_steps  # (the lengths of the last key: since the breakpoint)
    state = np.array([0.3, 0.0, 0.0])
    assert plant_step(plant_memo(), empty_table(), times, a, b, 0.0, 0.0, 0.0, state, 1.0,
                      0.0, 0.002) == zoh_coefficients(-1.0, 2.0, 0.002)[0] * 0.3 + \
        zoh_coefficients(-1.0, 2.0, 0.002)[1]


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


@pytest.mark.parametrize('first', ['the period', 'a rest of a tick'])
def test_a_tick_split_at_a_breakpoint_leaves_the_later_lengths_their_rows(first):
    # 600 Hz, a breakpoint 1e-6 s before a tick: the split tick's second piece, far shorter
    # than the period, is the first length of the new key; the ticks after it are looked
    # up as before (each length computed once), not all in one row
    step = period_ns(600.0)
    split_at = seconds(3000 * step) - 1e-6
    lengths = tick_lengths(600.0, 18000)
    memo = step_memo(2)
    if first == 'a rest of a tick':  # the very first length is tiny: the origin moves up
        remember(memo, (-1.0, 2.0), 1e-6)
    misses = {(-1.0, 2.0): set(), (-2.0, 1.0): set()}
    computed = 0
    for k, h in enumerate(lengths, start=1):
        t0, t1 = seconds((k - 1) * step), seconds(k * step)
        pieces = [((-1.0, 2.0), h)] if t1 <= split_at else [((-2.0, 1.0), h)]
        if t0 < split_at < t1:
            pieces = [((-1.0, 2.0), split_at - t0), ((-2.0, 1.0), t1 - split_at)]
        for key, length in pieces:
            if not remember(memo, key, length)[1]:
                computed += 1
                misses[key].add(length)
    assert computed == sum(len(lengths) for lengths in misses.values())  # each once
    assert computed <= 2 * len(set(lengths)) + 2
