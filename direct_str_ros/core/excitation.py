"""
Persistence of excitation of the regressor ``phi = [y, r]`` over a sliding window.

The gains converge to the ideal ones only if ``phi`` is persistently exciting: the smallest
eigenvalue of ``(1/T) * integral of phi*phi^T dt`` over the last ``T`` seconds stays away
from zero (the lesson's section on persistent excitation). :func:`excitation_update` keeps
the integral over the last ``window_ticks`` ticks in a ring buffer and returns that
eigenvalue each tick. Plain functions over NumPy arrays, so the controller node and the
offline loop (compiled or not) compute the same numbers.
"""

import math

import numpy as np

#: Columns of a ring-buffer row and of the running sums: y^2*dt, y*r*dt, r^2*dt, dt.
YY, YR, RR, DT = range(4)


def excitation_buffers(window_ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """
    Return an empty ring buffer for ``window_ticks`` ticks and its running state.

    :param window_ticks: the number of ticks in the window, >= 1
    :return: ``(ring, state)``: ``ring`` of shape ``(window_ticks, 4)``; ``state`` holds the
        four running sums and, last, the index of the next row to write
    """
    return np.zeros((window_ticks, 4)), np.zeros(5)


def smallest_eigenvalue(yy: float, yr: float, rr: float) -> float:
    """
    Return the smaller eigenvalue of the symmetric matrix ``[[yy, yr], [yr, rr]]``.

    :param yy: the top-left entry
    :param yr: the off-diagonal entry
    :param rr: the bottom-right entry
    :return: the smaller eigenvalue (here the matrix is a Gram matrix: never below 0, so
        a rounding error below 0 is returned as 0)
    """
    mean = 0.5 * (yy + rr)
    radius = math.sqrt((0.5 * (yy - rr)) ** 2 + yr * yr)
    return max(mean - radius, 0.0)


def excitation_update(ring: np.ndarray, state: np.ndarray, y: float, r: float,
                      dt: float) -> float:
    """
    Add one tick's ``phi*phi^T*dt`` to the window, drop the oldest, return the excitation.

    The sums are recomputed from the buffer each time it wraps, so rounding does not
    accumulate over long runs.

    :param ring: the ring buffer of :func:`excitation_buffers`
    :param state: its running state
    :param y: the measured plant output
    :param r: the reference command
    :param dt: the tick's length, seconds
    :return: the smallest eigenvalue of ``(1/T) * sum(phi*phi^T*dt)`` over the window's
        ``T = sum(dt)``; 0 while ``T`` is 0
    """
    index = int(state[4])
    for column in range(4):
        state[column] -= ring[index, column]
    ring[index, YY] = y * y * dt
    ring[index, YR] = y * r * dt
    ring[index, RR] = r * r * dt
    ring[index, DT] = dt
    index += 1
    if index == ring.shape[0]:
        index = 0
        for column in range(4):
            state[column] = ring[:, column].sum()
    else:
        for column in range(4):
            state[column] += ring[index - 1, column]
    state[4] = index
    if state[DT] <= 0.0:
        return 0.0
    return smallest_eigenvalue(state[YY] / state[DT], state[YR] / state[DT],
                               state[RR] / state[DT])
