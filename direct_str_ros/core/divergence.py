"""
Divergence: the one rule that says a loop's value means the loop has diverged.

A value diverges when it is not finite or exceeds a limit in magnitude; the run's summary
(with :data:`DIVERGENCE_LIMIT`) and the controller's diagnostics (with its parameter
``magnitude_limit``, :data:`DIVERGENCE_LIMIT` by default) decide it by :func:`diverged`.
"""

from typing import Optional, Union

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


def first_divergence(values: np.ndarray, limit: float = DIVERGENCE_LIMIT,
                     ignore: Optional[np.ndarray] = None) -> Optional[int]:
    """
    Return the index of the first value that means divergence (:func:`diverged`), if any.

    A run that did not diverge is told by two reductions, without an array of bools:
    ``-limit <= min`` and ``max <= limit`` both hold only when every value is finite and
    within the limit (a NaN or an infinity makes one of them false; then the values are
    looked at one by one).

    :param values: the values, in order
    :param limit: the largest magnitude that is not divergence
    :param ignore: True for each value to leave out (None: none)
    :return: the index of the first diverged value not left out, None if there is none
    """
    if values.size == 0:
        return None
    if (ignore is None or not ignore.any()) and -limit <= values.min() and \
            values.max() <= limit:
        return None
    rows = diverged(values, limit)
    if ignore is not None:
        rows &= ~ignore
    return int(np.argmax(rows)) if rows.any() else None
