"""
The plant's simulated measurement channel: a delay of whole ticks, and lost samples.

The value published at tick ``k`` is the measurement of tick ``k - delay`` (the initial output
before there was one), or NaN when the channel lost it (the tick's draw below the dropout
probability, :func:`~direct_str_ros.core.plant.dropout_draw`). The history is a ring buffer
of at least ``delay + 1`` slots: the plant node keeps the last
:data:`~direct_str_ros.core.plant.MAX_MEASUREMENT_DELAY` measurements, so that a delay changed
at runtime goes on with the true past ones; the offline loop keeps ``delay + 1``. A plain
function over numbers and an array, which the node and the offline loop (compiled or not)
share.
"""

import math

import numpy as np


def channel_step(history: np.ndarray, tick: int, measurement: float, delay: int,
                 initial: float, lost: bool) -> float:
    """
    Pass tick ``tick``'s measurement through the channel; return what the plant publishes.

    :param history: the ring buffer (the measurement of tick ``k`` in slot ``k % len``),
        at least ``delay + 1`` slots; updated in place
    :param tick: the tick, from 1
    :param measurement: this tick's measurement
    :param delay: the delay, ticks, ``0 <= delay < len(history)``
    :param initial: what is published before the first delayed measurement exists
    :param lost: True if the channel loses this tick's sample
    :return: the delayed measurement, or NaN if lost
    """
    slots = history.shape[0]
    history[tick % slots] = measurement
    if lost:
        return math.nan
    if delay == 0:
        return measurement
    older = tick - delay
    return history[older % slots] if older >= 1 else initial
