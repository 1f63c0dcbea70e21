"""
Actuator limits: the control is clamped to ``[control_min, control_max]`` and rate-limited.

A real actuator saturates; the controller publishes a control that respects the limits and
tells the adaptive law in which direction it was limited, so that the law does not wind up
(see ``anti_windup`` in :mod:`~direct_str_ros.core.adaptive_law`).
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

from direct_str_ros.core.validation import ParameterError, require_number

#: ``saturation`` values: the control was lowered to the upper limit, raised to the lower one,
#: or is as the law computed it.
SATURATED_HIGH, SATURATED_LOW, UNSATURATED = 1, -1, 0


class ControlLimits(NamedTuple):
    """The limits as plain numbers (a tuple, so numba can compile the functions using it)."""

    control_min: float
    control_max: float
    #: the largest change of the control per second, inf for none
    control_rate_limit: float


@dataclass(frozen=True)
class ControlLimitsConfig:
    """Configuration of the limits; field names are the controller's parameter names."""

    control_min: float = -math.inf
    control_max: float = math.inf
    control_rate_limit: float = math.inf

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        low = require_number('control_min', self.control_min)
        high = require_number('control_max', self.control_max)
        if low == math.inf:
            raise ParameterError('control_min', low, 'must be < inf')
        if high == -math.inf:
            raise ParameterError('control_max', high, 'must be > -inf')
        if not low < high:
            raise ParameterError('control_max', high,
                                 f'must be greater than control_min ({low:g})')
        rate = require_number('control_rate_limit', self.control_rate_limit)
        if not rate > 0.0:
            raise ParameterError('control_rate_limit', rate, 'must be > 0 (inf: no limit)')
        object.__setattr__(self, 'control_min', low)
        object.__setattr__(self, 'control_max', high)
        object.__setattr__(self, 'control_rate_limit', rate)

    def limits(self) -> ControlLimits:
        """
        Return the limits as plain numbers.

        :return: the limits
        """
        return ControlLimits(self.control_min, self.control_max, self.control_rate_limit)

    def bounds(self, safe_control: float) -> None:
        """
        Check that the safe control lies within the limits.

        :param safe_control: the controller's ``safe_control``
        :raises ParameterError: if it does not
        """
        if not self.control_min <= safe_control <= self.control_max:
            raise ParameterError(
                'safe_control', safe_control,
                f'must lie within [control_min, control_max] = [{self.control_min:g}, '
                f'{self.control_max:g}]')


def limit_control(limits: ControlLimits, command: float, previous: float,
                  dt: float) -> tuple[float, int]:
    """
    Return the control within the limits, and in which direction it was limited.

    The command is first held within ``previous +- control_rate_limit * dt``, then clamped to
    ``[control_min, control_max]`` (the position limits win where the two disagree). A NaN
    command (an overflow in the law) is replaced by the previous control.

    :param limits: the limits
    :param command: the control the law computed
    :param previous: the control published at the previous tick
    :param dt: seconds since the previous tick
    :return: ``(control, saturation)``: :data:`SATURATED_HIGH` if the control is below the
        command, :data:`SATURATED_LOW` if above, else :data:`UNSATURATED`
    """
    if math.isnan(command):
        command = previous
    u = command
    if limits.control_rate_limit < math.inf:
        step = limits.control_rate_limit * dt
        u = min(max(u, previous - step), previous + step)
    u = min(max(u, limits.control_min), limits.control_max)
    if u < command:
        return u, SATURATED_HIGH
    if u > command:
        return u, SATURATED_LOW
    return u, UNSATURATED
