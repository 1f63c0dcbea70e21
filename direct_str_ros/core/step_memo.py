"""
A memo of exact discretization steps, keyed by the step length.

The plant's exact step with the actuator (a 4x4 matrix exponential) costs far more than
applying it, and a sampled loop takes a handful of distinct step lengths: the length of
tick ``k`` is ``t_k - t_(k-1)`` of two times in seconds, which rounding makes one of about
fifteen values near the period. The memo remembers the step of each length seen for one set
of coefficients and forgets them all when the coefficients change, so a looked-up step is
the very one the plain function returns (the loop's results do not change by a bit;
tested). Plain functions over a NumPy array, so the nodes and the offline loop (compiled or
not) share them.

Layout of a memo: row 0 holds the key ``(key_a, key_b)`` and the number of rows in use;
each row after it holds ``h`` and then the step's values.
"""

import math

import numpy as np

#: The step lengths a memo keeps; more distinct lengths are computed without being kept.
MEMO_ROWS = 32


def step_memo(width: int, rows: int = MEMO_ROWS) -> np.ndarray:
    """
    Return an empty memo for steps of ``width`` values.

    :param width: the number of values in one step, >= 2
    :param rows: the number of step lengths it keeps
    :return: the memo: a header row, ``rows`` rows to keep steps in and a last row for a step
        that finds the memo full (its key is NaN: the first lookup starts it)
    """
    memo = np.zeros((rows + 2, 1 + width))
    memo[0, 0] = memo[0, 1] = math.nan
    return memo


def memo_row(memo: np.ndarray, key_a: float, key_b: float, h: float) -> tuple[int, bool]:
    """
    Return the row for the step of length ``h`` with the key, and whether it holds it.

    A different key than the memo's clears the memo and makes it the key's. A row that
    does not hold the step is the one to compute it into, then to pass to :func:`memo_keep`.

    :param memo: the memo of :func:`step_memo`
    :param key_a: the first coefficient the steps depend on
    :param key_b: the second coefficient the steps depend on
    :param h: the step length, seconds
    :return: ``(row, found)``; ``memo[row, 1:]`` holds the step when ``found``
    """
    if memo[0, 0] != key_a or memo[0, 1] != key_b:
        memo[0, 0], memo[0, 1], memo[0, 2] = key_a, key_b, 0.0
    used = int(memo[0, 2])
    for row in range(1, used + 1):
        if memo[row, 0] == h:
            return row, True
    return min(used + 1, memo.shape[0] - 1), False


def memo_keep(memo: np.ndarray, row: int, h: float) -> None:
    """
    Keep the step just computed into ``memo[row, 1:]`` as the step of length ``h``.

    :param memo: the memo
    :param row: the row :func:`memo_row` returned
    :param h: the step length
    """
    memo[row, 0] = h
    if row < memo.shape[0] - 1:  # the last row is not kept: the memo is full
        memo[0, 2] = float(row)
