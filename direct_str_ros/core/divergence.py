"""
Divergence: the one rule that says a loop's value means the loop has diverged.

A value diverges when it is not finite or exceeds a limit in magnitude; the run's summary
(with :data:`DIVERGENCE_LIMIT`) and the controller's diagnostics (with its parameter
``magnitude_limit``, :data:`DIVERGENCE_LIMIT` by default) decide it by :func:`diverged`.
"""

from typing import Union

import numpy as np

#: A plant output, control or gain beyond this magnitude (or not finite) means divergence.
DIVERGENCE_LIMIT = 1.0e6


def diverged(value: Union[float, np.ndarray],
             limit: float = DIVERGENCE_LIMIT) -> Union[bool, np.ndarray]:
    """
    Return whether ``value`` means divergence: it is not finite, or beyond ``limit``.

    :param value: a value, or an array of values
    :param limit: the largest magnitude that is not divergence
    :return: a bool; for an array, an array of bools, one per value
    """
    if isinstance(value, np.ndarray):
        with np.errstate(invalid='ignore'):
            return ~(np.abs(value) <= limit)
    return not abs(value) <= limit
