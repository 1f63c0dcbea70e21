"""
Exact zero-order-hold steps of linear systems of any order, kept in a table.

A plant or a reference model of order ``n`` (:mod:`~direct_str_ros.core.transfer_function`)
is advanced with ``x+ = Phi x + Gamma u`` over each held-input interval. The steps depend on
the system (one per schedule interval) and on the interval's length, and a sampled loop
takes only a handful of lengths: the full tick (which rounding makes one of a few values
near the period) and the two pieces of a tick that a schedule change splits. So the steps
live in a table with one row per ``(interval, length)``, computed once by scipy's matrix
exponential (:func:`~direct_str_ros.core.transfer_function.zoh`) and looked up afterwards.

The table is a plain NumPy array and the functions that read it are plain functions, so
the nodes and the offline loop (compiled with numba or not) advance a state with the very
same code and get the very same numbers. Only :class:`ExactSteps` adds rows: a node makes
sure the rows of the next step exist (:meth:`ExactSteps.ensure`), the offline loop fills in
every row of a run before it starts (:meth:`ExactSteps.prefill`).

Layout: row 0 holds ``[rows in use, m]`` (``m`` the state's length, 0 for an empty table);
each row after it holds ``[interval, h, Phi (m x m, row by row), Gamma (m)]``.
"""

from typing import Optional, Sequence

from direct_str_ros.core.transfer_function import zoh
import numpy as np

#: Rows a new table has room for (it grows as needed).
INITIAL_ROWS = 16
#: The steps a node's table keeps (``ExactSteps(..., keep=KEPT_STEPS)``): off lockstep a
#: node sees a new step length at nearly every tick, so a step beyond them starts the table
#: anew (each step is computed the same way again: the results do not change).
KEPT_STEPS = 32


def empty_table(m: int = 0, rows: int = INITIAL_ROWS) -> np.ndarray:
    """
    Return a table with no steps, for states of length ``m``.

    :param m: the state's length (0: no system of this kind, the table is never read)
    :param rows: the rows it has room for
    :return: the table
    """
    table = np.zeros((rows + 1, 2 + m * m + m))
    table[0, 1] = float(m)
    return table


def find_step(table: np.ndarray, interval: int, h: float) -> int:
    """
    Return the row holding the step of ``interval`` over ``h`` seconds, 0 if there is none.

    :param table: the table
    :param interval: the schedule interval (0 for a system without a schedule)
    :param h: the step length, seconds
    :return: the row, or 0
    """
    for row in range(1, int(table[0, 0]) + 1):
        if table[row, 1] == h and table[row, 0] == interval:
            return row
    return 0


def step_state(table: np.ndarray, interval: int, state: np.ndarray, u: float,
               h: float) -> float:
    """
    Advance ``state`` in place by ``x+ = Phi x + Gamma u`` with the step of ``(interval, h)``.

    A missing step (a table not filled in for this step) makes the state NaN: a run whose
    table was not prepared shows it at once instead of going on wrong.

    :param table: the table
    :param interval: the schedule interval of the step
    :param state: the state ``x``: its first ``m`` entries, updated in place (the rest, if
        any, is left alone)
    :param u: the input, held over the step
    :param h: the step length, seconds
    :return: the new first state ``x_1`` (the output of an observer form)
    """
    m = int(table[0, 1])
    row = find_step(table, interval, h)
    if row == 0:
        state[:m] = np.nan
        return np.nan
    step = table[row]
    gamma = 2 + m * m
    new = np.empty(m)
    for i in range(m):
        value = step[gamma + i] * u
        base = 2 + i * m
        for j in range(m):
            value += step[base + j] * state[j]
        new[i] = value
    state[:m] = new
    return new[0]


def segment_end(times: Sequence[float], interval: int, t: float, t_end: float) -> float:
    """
    Return where the piece of ``[t, t_end]`` in schedule ``interval`` ends.

    :param times: the schedule's interval start times
    :param interval: the interval in force at ``t``
    :param t: the piece's start
    :param t_end: the end of the whole interval
    :return: the next breakpoint, or ``t_end`` if none comes before it
    """
    if interval + 1 < len(times) and times[interval + 1] < t_end:
        return times[interval + 1]
    return t_end


def schedule_index(times: Sequence[float], t: float) -> int:
    """
    Return the index of the schedule interval in force at ``t`` (0 before the first entry).

    A plain binary search (the offline loop compiles it with numba).

    :param times: the strictly increasing start times of the intervals
    :param t: the time, seconds since the start
    :return: the largest ``i`` with ``times[i] <= t``, or 0
    """
    low, high = 0, len(times)
    while low < high:
        middle = (low + high) // 2
        if times[middle] <= t:
            low = middle + 1
        else:
            high = middle
    return max(low - 1, 0)


def advance_state(table: np.ndarray, times: Sequence[float], state: np.ndarray, u: float,
                  t_start: float, t_end: float) -> float:
    """
    Advance ``state`` exactly over ``[t_start, t_end]`` with ``u`` held, split at breakpoints.

    :param table: the steps (every ``(interval, length)`` this interval takes must be in it)
    :param times: the schedule's interval start times
    :param state: the state, updated in place
    :param u: the input, held over the interval
    :param t_start: start of the interval, seconds
    :param t_end: end of the interval
    :return: the first state at ``t_end``
    """
    t = t_start
    interval = schedule_index(times, t)
    while True:
        end = segment_end(times, interval, t, t_end)
        y = step_state(table, interval, state, u, end - t)
        if end >= t_end:
            return y
        t = end
        interval += 1


def missing_step(table: np.ndarray, times: Sequence[float], t_start: float,
                 t_end: float) -> tuple[int, float]:
    """
    Return the first step :func:`advance_state` would need over the interval and not find.

    :param table: the table
    :param times: the schedule's interval start times
    :param t_start: start of the interval
    :param t_end: its end
    :return: ``(interval, h)``, or ``(-1, 0.0)`` when every step is there
    """
    t = t_start
    interval = schedule_index(times, t)
    while True:
        end = segment_end(times, interval, t, t_end)
        if find_step(table, interval, end - t) == 0:
            return interval, end - t
        if end >= t_end:
            return -1, 0.0
        t = end
        interval += 1


class ExactSteps:
    """
    The table of exact steps of one system per schedule interval; adds the rows it lacks.

    :param systems: ``(A, B)`` of each interval (all of the same order ``m``)
    :param keep: the most steps kept (None: all, as an offline run's prefilled table)
    """

    def __init__(self, systems: Sequence[tuple[np.ndarray, np.ndarray]],
                 keep: Optional[int] = None) -> None:
        orders = {a.shape[0] for a, _ in systems}
        if len(orders) != 1:
            raise ValueError(f'every interval needs a system of the same order, not {orders}')
        self._systems = [(np.array(a, dtype=float), np.array(b, dtype=float))
                         for a, b in systems]
        self._table = empty_table(orders.pop())
        self._keep = keep

    @property
    def table(self) -> np.ndarray:
        """Return the steps (a new array after rows were added: read it again then)."""
        return self._table

    @property
    def order(self) -> int:
        """Return the state's length ``m``."""
        return int(self._table[0, 1])

    def add(self, interval: int, h: float) -> None:
        """
        Compute the step of ``(interval, h)`` and add it (NaN if it is not finite).

        :param interval: the schedule interval
        :param h: the step length, seconds, >= 0
        """
        if find_step(self._table, interval, h):
            return
        a, b = self._systems[interval]
        m = a.shape[0]
        try:
            phi, gamma = zoh(a, b, h)
        except ValueError:  # unstable and too long a step: the run diverges, visibly
            phi, gamma = np.full((m, m), np.nan), np.full(m, np.nan)
        used = int(self._table[0, 0])
        if self._keep is not None and used >= self._keep:  # full: start anew
            self._table = empty_table(m)
            used = 0
        if used + 1 >= self._table.shape[0]:
            grown = empty_table(m, 2 * (self._table.shape[0] - 1))
            grown[:used + 1] = self._table[:used + 1]
            self._table = grown
        row = self._table[used + 1]
        row[0], row[1] = float(interval), h
        row[2:2 + m * m] = phi.reshape(-1)
        row[2 + m * m:] = gamma
        self._table[0, 0] = float(used + 1)

    def ensure(self, times: Sequence[float], t_start: float, t_end: float) -> np.ndarray:
        """
        Make sure every step of ``[t_start, t_end]`` is in the table.

        :param times: the schedule's interval start times
        :param t_start: start of the interval
        :param t_end: its end
        :return: the table to advance with
        """
        while True:
            interval, h = missing_step(self._table, times, t_start, t_end)
            if interval < 0:
                return self._table
            self.add(interval, h)

    def prefill(self, times: Sequence[float], step_ns: int, ticks: int) -> np.ndarray:
        """
        Add every step of ticks ``1..ticks`` (tick ``k`` ends at ``k * step_ns``).

        The lengths are formed as the loop forms them, ``seconds(k*step_ns) -
        seconds((k-1)*step_ns)``; ticks that a breakpoint splits go through :meth:`ensure`.

        :param times: the schedule's interval start times
        :param step_ns: the sample period, nanoseconds
        :param ticks: the number of ticks of the run
        :return: the table
        """
        ends = np.arange(ticks + 1, dtype=np.int64) * step_ns / 1e9
        lengths = np.diff(ends)
        starts = np.searchsorted(np.asarray(times, dtype=float), ends[:-1], side='right') - 1
        stops = np.searchsorted(np.asarray(times, dtype=float), ends[1:], side='left') - 1
        whole = np.maximum(starts, 0) == np.maximum(stops, 0)
        for interval, h in sorted(set(zip(np.maximum(starts[whole], 0).tolist(),
                                          lengths[whole].tolist()))):
            self.add(interval, h)
        for k in np.flatnonzero(~whole).tolist():
            self.ensure(times, float(ends[k]), float(ends[k + 1]))
        return self._table
