"""
Errors and checks shared by every configuration object of the package.

Every configuration error names the offending parameter, its value and the rule it breaks,
so a node can refuse a value at start or at runtime with a reason a user can act on.
"""

import math
from typing import Sequence


#: The longest period of a node's own wall-clock timer (reports, store saves, retries), s:
#: rclpy refuses a timer of 1e10 s with a TypeError; a day is already longer than any use.
MAX_TIMER_PERIOD = 86400.0
#: The largest angular frequency of a signal (the command's sine or square, the output
#: disturbance), rad/s: ``w*t`` stays finite for every accepted duration (1e9 s), and far
#: above the fastest sample rate (1e5 Hz) a signal only aliases.
MAX_ANGULAR_FREQUENCY = 1.0e12


class ParameterError(ValueError):
    """
    A parameter value breaks a rule.

    :param name: the parameter's name, as the node declares it
    :param value: the offending value
    :param rule: the rule, in words (for example ``'must be < 0'``)
    """

    def __init__(self, name: str, value: object, rule: str) -> None:
        self.name = name
        self.value = value
        self.rule = rule
        super().__init__(f"parameter '{name}' = {value!r} is invalid: {rule}")


def _as_float(name: str, value: float) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, 'must be a number') from None


def require_finite(name: str, value: float) -> float:
    """
    Return ``value`` as a float if it is finite, else raise :class:`ParameterError`.

    :param name: the parameter's name
    :param value: the value to check
    :return: ``float(value)``
    """
    number = _as_float(name, value)
    if not math.isfinite(number):
        raise ParameterError(name, value, 'must be finite')
    return number


def require_number(name: str, value: float) -> float:
    """
    Return ``value`` as a float if it is a number other than NaN (infinities are allowed).

    For limits, where ``-inf`` and ``inf`` mean "no limit".

    :param name: the parameter's name
    :param value: the value to check
    :return: ``float(value)``
    """
    number = _as_float(name, value)
    if math.isnan(number):
        raise ParameterError(name, value, 'must not be NaN')
    return number


def require_positive(name: str, value: float) -> float:
    """
    Return ``value`` as a float if it is finite and > 0, else raise :class:`ParameterError`.

    :param name: the parameter's name
    :param value: the value to check
    :return: ``float(value)``
    """
    number = require_finite(name, value)
    if number <= 0.0:
        raise ParameterError(name, value, 'must be > 0')
    return number


def require_between(name: str, value: float, low: float, high: float, why: str) -> float:
    """
    Return ``value`` as a float if it is finite and in ``[low, high]``, else raise.

    :param name: the parameter's name
    :param value: the value to check
    :param low: the smallest value accepted
    :param high: the largest value accepted
    :param why: the reason for the bounds, said with the rule
    :return: ``float(value)``
    :raises ParameterError: naming the bounds and why
    """
    number = require_finite(name, value)
    if not low <= number <= high:
        raise ParameterError(name, value, f'must be in [{low:g}, {high:g}] ({why})')
    return number


def require_finite_sequence(name: str, values: Sequence[float]) -> tuple[float, ...]:
    """
    Return ``values`` as a tuple of floats if every entry is finite.

    :param name: the parameter's name
    :param values: the sequence to check
    :return: the values as a tuple of floats
    """
    result = []
    for value in values:
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ParameterError(name, list(values), 'every entry must be a number') from None
        if not math.isfinite(number):
            raise ParameterError(name, list(values), 'every entry must be finite')
        result.append(number)
    return tuple(result)
