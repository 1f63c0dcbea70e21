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

A memo is direct-mapped: a step of length ``h`` has one row, chosen from ``h``'s distance to
the memo's origin, a length it saw (:func:`memo_slot`), so a lookup is one comparison whose outcome
the processor predicts: a scan of the kept lengths, whose exit moved from tick to tick, cost
what the scalar exponentials it saved did (docs/performance.md). Two lengths that share a
row replace each other there.

Layout of a memo: row 0 holds the key ``(key_a, key_b)``, the origin ``h_0`` (the first
length, or the first beyond the spread above it: :func:`memo_row`), ``1/ulp(h_0)`` and the
largest distance to ``h_0`` that is spread over the rows; each row after it holds ``h``
(NaN while it holds none) and then the step's values.
"""

import math

import numpy as np

#: The rows a memo has for steps: a prime, as a length's row is its distance to ``h_0`` in
#: units of ``ulp(h_0)`` modulo it (the lengths of a tick loop differ by multiples of a
#: power of two of those units). At 50, 100, 333, 500 and 1000 Hz, over 400 s of ticks,
#: each length is computed once (tested).
MEMO_ROWS = 61
#: Distances of 2 ** this many units or more (and NaN) all take row 1: ``int`` would overflow.
_LARGEST_UNITS = 62


def step_memo(width: int, rows: int = MEMO_ROWS) -> np.ndarray:
    """
    Return an empty memo for steps of ``width`` values.

    :param width: the number of values in one step, >= 2
    :param rows: the number of rows for steps (best a prime: :func:`memo_slot`)
    :return: the memo: a header row (its key NaN: the first lookup sets it) and ``rows``
        empty rows, of at least five columns
    """
    memo = np.zeros((rows + 1, max(1 + width, 5)))
    memo[:, 0] = math.nan
    memo[0, 1] = math.nan
    return memo


def memo_slot(memo: np.ndarray, h: float) -> int:
    """
    Return the row of ``memo`` a step of length ``h`` has.

    ``(h - h_0) / ulp(h_0)`` is an integer, and exact, for every ``h`` within a factor of two
    of ``h_0`` with no more bits than ``h_0`` (a difference of two such floats is exact, and
    ``1/ulp(h_0)`` a power of two): the row is it modulo the rows, plus one. Any other
    length has a row as well, just not one spread as evenly.

    :param memo: a memo whose key is set (:func:`memo_row`)
    :param h: the step length, seconds
    :return: a row in ``1 .. rows``
    """
    distance = h - memo[0, 2]
    if not abs(distance) < memo[0, 4]:
        return 1
    return 1 + int(distance * memo[0, 3]) % (memo.shape[0] - 1)


def memo_row(memo: np.ndarray, key_a: float, key_b: float, h: float) -> tuple[int, bool]:
    """
    Return the row for the step of length ``h`` with the key, and whether it holds it.

    A different key than the memo's empties the memo and makes it the key's; the origin
    stays (the next interval of a schedule takes the lengths of the last). A length above
    the origin and beyond the spread of its rows becomes the origin, the memo emptied: the
    first length of all, or the rest of a tick split at a breakpoint, can be far shorter
    than the period; each move at least doubles the origin, so there are few. A row that
    does not hold the step is the one to compute it into, then to pass to
    :func:`memo_keep`.

    :param memo: the memo of :func:`step_memo`
    :param key_a: the first coefficient the steps depend on
    :param key_b: the second coefficient the steps depend on
    :param h: the step length, seconds
    :return: ``(row, found)``; ``memo[row, 1:]`` holds the step when ``found``
    """
    moved = h > memo[0, 2] and not h - memo[0, 2] < memo[0, 4]
    if moved:
        # the origin, 1/ulp(h) = 2**(53 - exponent) and 2**62 units; a length that is not
        # finite, or so small or large that these would overflow, spreads no distance
        memo[0, 2], memo[0, 3], memo[0, 4] = 0.0, 0.0, 0.0
        _, exponent = math.frexp(h) if math.isfinite(h) else (0.0, 0)
        if math.isfinite(h) and -900 < exponent < 900:
            memo[0, 2], memo[0, 3] = h, math.ldexp(1.0, 53 - exponent)
            memo[0, 4] = math.ldexp(1.0, _LARGEST_UNITS - 53 + exponent)
    if moved or memo[0, 0] != key_a or memo[0, 1] != key_b:
        memo[0, 0], memo[0, 1] = key_a, key_b
        for row in range(1, memo.shape[0]):
            memo[row, 0] = math.nan
    row = memo_slot(memo, h)
    return row, memo[row, 0] == h


def memo_keep(memo: np.ndarray, row: int, h: float) -> None:
    """
    Keep the step just computed into ``memo[row, 1:]`` as the step of length ``h``.

    :param memo: the memo
    :param row: the row :func:`memo_row` returned
    :param h: the step length
    """
    memo[row, 0] = h
