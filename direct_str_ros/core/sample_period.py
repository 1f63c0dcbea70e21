"""
The sample period: one integer number of nanoseconds shared by every node and the clock.

ROS time is kept in integer nanoseconds, so every node's timer, the lockstep clock and the
offline loop use the same rounded period and the same conversion to seconds; a lockstep run
then reproduces the offline loop bit for bit.
"""

from direct_str_ros.core.validation import ParameterError, require_finite, require_positive

#: The highest sample rate accepted, Hz (a period of 10 microseconds).
MAX_RATE_HZ = 100000.0
#: The lowest sample rate accepted, Hz (a period of 1e6 s, 11.6 days); below it the period
#: in nanoseconds overflowed.
MIN_RATE_HZ = 1.0e-6
#: The longest run accepted, seconds (31.7 years; ROS time's int64 nanoseconds hold 292).
MAX_DURATION = 1.0e9
#: A node's ``input_timeout`` by default, and the longest accepted: a longer one would all
#: but switch off the detection of a dead producer.
DEFAULT_INPUT_TIMEOUT = 0.5
MAX_INPUT_TIMEOUT = 10.0


def require_input_timeout(timeout: float, rate_hz: float, rate_changed: bool = False) -> float:
    """
    Check a node's ``input_timeout`` against its rate: longer than two sample periods.

    A shorter one would call an input stale between two of its samples. The nodes check it,
    and ``sweep`` does for each run (the nodes would refuse the run).

    :param timeout: the ``input_timeout``
    :param rate_hz: the node's ``rate_hz``
    :param rate_changed: True to name ``rate_hz`` when the two disagree (it is the value
        being changed)
    :return: the timeout as a float
    :raises ParameterError: naming the rule and both values
    """
    timeout = require_finite('input_timeout', timeout)
    if timeout > MAX_INPUT_TIMEOUT:
        raise ParameterError('input_timeout', timeout,
                             f'must be <= {MAX_INPUT_TIMEOUT:g} s (a longer timeout all but '
                             'switches off the detection of a dead producer)')
    shortest = 2.0 * seconds(period_ns(rate_hz))
    if timeout <= shortest:
        name, value = ('rate_hz', rate_hz) if rate_changed else ('input_timeout', timeout)
        raise ParameterError(
            name, value, f'input_timeout must be longer than two sample periods '
            f'(input_timeout = {timeout:g} s, 2/rate_hz = {shortest:g} s)')
    return timeout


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
