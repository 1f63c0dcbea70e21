"""
Persistence of excitation of the regressor ``phi`` over a sliding window.

The gains converge to the ideal ones only if ``phi`` is persistently exciting: the smallest
eigenvalue of ``(1/T) * integral of phi*phi^T dt`` over the last ``T`` seconds stays away
from zero (the lesson's section on persistent excitation). :func:`excitation_update` keeps
the integral over the last ``window_ticks`` ticks in a ring buffer and returns that
eigenvalue each tick. ``phi`` may have any length ``p``: a row of the buffer holds the
``p(p+1)/2`` products ``phi_i*phi_j*dt`` (``i <= j``, row by row of the upper triangle) and
``dt``; for the lesson's ``phi = [y, r]`` that is ``y^2*dt, y*r*dt, r^2*dt, dt``, and the
eigenvalue has a closed form. Plain functions over NumPy arrays, so the controller node and
the offline loop (compiled or not) compute the same numbers.
"""

import math
from typing import Sequence

import numpy as np

#: Columns of a ring-buffer row and of the running sums for ``p = 2``: y^2*dt, y*r*dt,
#: r^2*dt, dt.
YY, YR, RR, DT = range(4)


def product_count(p: int) -> int:
    """
    Return how many distinct products ``phi_i*phi_j`` a regressor of length ``p`` has.

    :param p: the regressor's length, >= 1
    :return: ``p(p+1)/2``
    """
    return p * (p + 1) // 2


def excitation_buffers(window_ticks: int, p: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """
    Return an empty ring buffer for ``window_ticks`` ticks and its running state.

    :param window_ticks: the number of ticks in the window, >= 1
    :param p: the regressor's length, >= 1
    :return: ``(ring, state)``: ``ring`` of shape ``(window_ticks, p(p+1)/2 + 1)``; ``state``
        holds the running sums of its columns and, last, the index of the next row to write
    """
    columns = product_count(p) + 1
    return np.zeros((window_ticks, columns)), np.zeros(columns + 1)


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


def window_excitation(state: np.ndarray, p: int) -> float:
    """
    Return the smallest eigenvalue of the window's ``(1/T) * sum(phi*phi^T*dt)``.

    For ``p = 2`` the closed form of :func:`smallest_eigenvalue`; otherwise the symmetric
    eigenvalue routine (``numpy.linalg.eigvalsh``).

    :param state: the window's running state (see :func:`excitation_buffers`)
    :param p: the regressor's length
    :return: the eigenvalue, 0 while ``T`` is 0 (and never below 0: a Gram matrix)
    """
    total = state[product_count(p)]
    if total <= 0.0:
        return 0.0
    if p == 2:
        return smallest_eigenvalue(state[YY] / total, state[YR] / total, state[RR] / total)
    matrix = np.empty((p, p))
    column = 0
    for i in range(p):
        for j in range(i, p):
            matrix[i, j] = state[column] / total
            matrix[j, i] = matrix[i, j]
            column += 1
    return max(float(np.linalg.eigvalsh(matrix)[0]), 0.0)


def excitation_update(ring: np.ndarray, state: np.ndarray, phi: Sequence[float],
                      dt: float) -> float:
    """
    Add one tick's ``phi*phi^T*dt`` to the window, drop the oldest, return the excitation.

    The sums are recomputed from the buffer each time it wraps, so rounding does not
    accumulate over long runs.

    :param ring: the ring buffer of :func:`excitation_buffers`
    :param state: its running state
    :param phi: the regressor, ``p`` entries (``[y, r]`` for the lesson; an array or a
        tuple of floats)
    :param dt: the tick's length, seconds
    :return: the smallest eigenvalue of ``(1/T) * sum(phi*phi^T*dt)`` over the window's
        ``T = sum(dt)``; 0 while ``T`` is 0
    """
    p = len(phi)
    columns = ring.shape[1]
    index = int(state[columns])
    for column in range(columns):
        state[column] -= ring[index, column]
    column = 0
    for i in range(p):
        for j in range(i, p):
            ring[index, column] = phi[i] * phi[j] * dt
            column += 1
    ring[index, column] = dt
    index += 1
    if index == ring.shape[0]:
        index = 0
        for column in range(columns):
            state[column] = ring[:, column].sum()
    else:
        for column in range(columns):
            state[column] += ring[index - 1, column]
    state[columns] = index
    return window_excitation(state, p)
