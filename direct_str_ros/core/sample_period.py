"""
The sample period: one integer number of nanoseconds shared by every node and the clock.

ROS time is kept in integer nanoseconds, so every node's timer, the lockstep clock and the
offline loop use the same rounded period and the same conversion to seconds; a lockstep run
then reproduces the offline loop bit for bit.
"""

from direct_str_ros.core.validation import ParameterError, require_positive

#: The highest sample rate accepted, Hz (a period of 10 microseconds).
MAX_RATE_HZ = 100000.0
#: The lowest sample rate accepted, Hz (a period of 1e6 s, 11.6 days); below it the period
#: in nanoseconds overflowed.
MIN_RATE_HZ = 1.0e-6
#: The longest run accepted, seconds (31.7 years; ROS time's int64 nanoseconds hold 292).
MAX_DURATION = 1.0e9


def period_ns(rate_hz: float) -> int:
    """
    Return the sample period of ``rate_hz`` in whole nanoseconds.

    :param rate_hz: the sample rate, :data:`MIN_RATE_HZ` <= rate_hz <= :data:`MAX_RATE_HZ`
    :return: ``round(1e9 / rate_hz)``
    """
    rate = require_positive('rate_hz', rate_hz)
    if rate > MAX_RATE_HZ:
        raise ParameterError('rate_hz', rate_hz, f'must be <= {MAX_RATE_HZ:g}')
    if rate < MIN_RATE_HZ:
        raise ParameterError('rate_hz', rate_hz, f'must be >= {MIN_RATE_HZ:g} (a period of '
                             f'at most {1.0 / MIN_RATE_HZ:g} s)')
    return round(1e9 / rate)


def seconds(nanoseconds: int) -> float:
    """
    Convert integer nanoseconds to seconds, the one conversion used everywhere.

    :param nanoseconds: a time or duration in nanoseconds
    :return: the same in seconds
    """
    return nanoseconds / 1e9


def tick_count(duration: float, rate_hz: float) -> int:
    """
    Return the number of ticks in ``duration`` seconds at ``rate_hz``.

    :param duration: the run length in seconds, 0 < duration <= :data:`MAX_DURATION`
    :param rate_hz: the sample rate
    :return: ``round(duration / period)``, at least 1
    """
    length = require_positive('duration', duration)
    if length > MAX_DURATION:
        raise ParameterError('duration', duration, f'must be <= {MAX_DURATION:g} s')
    return max(1, round(length * 1e9 / period_ns(rate_hz)))
