"""
The RMS tracking error: the one rule every summary, study and test measures a run by.

It covers the samples at or after a start time and leaves out the lost ones (a measurement
the plant's channel lost). The squares are summed one by one in sample order, so a run summed
up as its samples come (:func:`rms_of_squares` of the running sum) and the same run summed up
whole (:func:`rms_after`) give the same number, bit for bit.
"""

import math
from typing import Optional

import numpy as np


def rms_of_squares(sum_of_squares: float, count: int) -> float:
    """
    Return the root of the mean square of ``count`` samples whose squares sum to the given sum.

    :param sum_of_squares: the squares of the samples, summed in sample order
    :param count: how many samples were summed
    :return: the RMS, NaN if ``count`` is 0 (not finite if a square overflowed)
    """
    if count == 0:
        return math.nan
    return math.sqrt(sum_of_squares / count)


def rms_after(time: np.ndarray, error: np.ndarray, start: float,
              lost: Optional[np.ndarray] = None) -> float:
    """
    Return the RMS of ``error`` over the samples with ``time >= start`` that were not lost.

    :param time: sample times, seconds
    :param error: the tracking error at those times
    :param start: the first time included, seconds
    :param lost: True for each sample that was lost and is left out (None: none was)
    :return: the RMS, NaN if no sample qualifies (not finite if a square overflowed)
    """
    counted = time >= start
    if lost is not None:
        counted &= ~lost
    errors = error[counted]
    if errors.size == 0:
        return math.nan
    with np.errstate(over='ignore', invalid='ignore'):
        return rms_of_squares(float(np.cumsum(errors * errors)[-1]), errors.size)
