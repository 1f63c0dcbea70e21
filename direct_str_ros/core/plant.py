"""
The simulated uncertain plant ``dy/dt = a*y + b*u`` with piecewise-constant ``a`` and ``b``.

The plant is the only place where ``a`` and ``b`` exist. Its input ``u`` is held over each
sample (zero-order hold) and its output is advanced with the exact discretization, split at
every schedule breakpoint inside the step (:func:`advance_output`), so the simulation is
exact for any sample rate.
"""

from dataclasses import dataclass
from typing import Sequence

from direct_str_ros.core.discretization import zoh_coefficients
from direct_str_ros.core.validation import (
    ParameterError, require_finite, require_finite_sequence)


def schedule_index(times: Sequence[float], t: float) -> int:
    """
    Return the index of the schedule interval in force at ``t`` (0 before the first entry).

    A plain binary search (the offline loop compiles it with numba).

    :param times: the strictly increasing start times of the intervals
    :param t: the time, seconds since the plant started
    :return: the largest ``i`` with ``times[i] <= t``, or 0
    """
    low, high = 0, len(times)
    while low < high:
        middle = (low + high) // 2
        if times[middle] <= t:
            low = middle + 1
        else:
            high = middle
    return max(low - 1, 0)


def advance_output(times: Sequence[float], a: Sequence[float], b: Sequence[float], y: float,
                   u: float, t_start: float, t_end: float) -> float:
    """
    Return the plant output at ``t_end`` from ``y`` at ``t_start`` with ``u`` held between.

    The interval is split at every schedule breakpoint inside it and each piece is advanced
    with the exact discretization, so the result is exact even when ``a`` and ``b`` change
    between two samples. A plain function (the offline loop compiles it with numba).

    :param times: the schedule's interval start times
    :param a: the plant coefficient of each interval
    :param b: the plant input gain of each interval
    :param y: the output at ``t_start``
    :param u: the control input, held over the interval
    :param t_start: start of the interval, seconds since the plant started
    :param t_end: end of the interval, >= ``t_start``
    :return: the output at ``t_end``
    """
    t = t_start
    index = schedule_index(times, t)
    while True:
        boundary = times[index + 1] if index + 1 < len(times) else t_end
        segment_end = min(boundary, t_end)
        phi, gamma = zoh_coefficients(a[index], b[index], segment_end - t)
        y = phi * y + gamma * u
        if segment_end >= t_end:
            return y
        t = segment_end
        index += 1


class ScheduleLengthError(ParameterError):
    """The schedule's arrays are each valid but have different lengths."""


@dataclass(frozen=True)
class PlantConfig:
    """
    Configuration of the plant; field names are the plant node's parameter names.

    ``schedule_times[i]`` is the time (seconds since the plant started) from which
    ``a = schedule_a[i]`` and ``b = schedule_b[i]`` hold, until the next entry.
    """

    initial_output: float = 0.0
    schedule_times: Sequence[float] = (0.0, 20.0)
    schedule_a: Sequence[float] = (-0.6, -1.0)
    schedule_b: Sequence[float] = (1.2, 0.8)

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        object.__setattr__(
            self, 'initial_output', require_finite('initial_output', self.initial_output))
        times = require_finite_sequence('schedule_times', self.schedule_times)
        a = require_finite_sequence('schedule_a', self.schedule_a)
        b = require_finite_sequence('schedule_b', self.schedule_b)
        if not times:
            raise ParameterError('schedule_times', list(times), 'must have at least one entry')
        if times[0] != 0.0:
            raise ParameterError(
                'schedule_times', list(times), 'the first entry must be 0.0 (start of the run)')
        for earlier, later in zip(times, times[1:]):
            if later <= earlier:
                raise ParameterError('schedule_times', list(times), 'must be strictly increasing')
        for index, value in enumerate(b):
            if value == 0.0:
                raise ParameterError(
                    'schedule_b', list(b),
                    f'entry {index} is 0: b must be nonzero in every interval '
                    '(the plant must be controllable)')
        # Last, so that this error means every array is right on its own (see
        # ScheduleLengthError).
        for name, values in (('schedule_a', a), ('schedule_b', b)):
            if len(values) != len(times):
                raise ScheduleLengthError(
                    name, list(values),
                    f'must have as many entries as schedule_times ({len(times)})')
        object.__setattr__(self, 'schedule_times', times)
        object.__setattr__(self, 'schedule_a', a)
        object.__setattr__(self, 'schedule_b', b)

    def coefficients_at(self, t: float) -> tuple[float, float]:
        """
        Return ``(a, b)`` in force at time ``t`` (the first interval before time 0).

        :param t: seconds since the plant started
        :return: the plant coefficients ``(a, b)``
        """
        index = schedule_index(self.schedule_times, t)
        return self.schedule_a[index], self.schedule_b[index]


class FirstOrderPlant:
    """
    State of the simulated plant, advanced exactly over each held-input interval.

    :param config: the plant's coefficients schedule and initial output
    """

    def __init__(self, config: PlantConfig) -> None:
        self._config = config
        self._output = config.initial_output

    @property
    def config(self) -> PlantConfig:
        """Return the configuration in force."""
        return self._config

    @property
    def output(self) -> float:
        """Return the current plant output ``y``."""
        return self._output

    def reconfigure(self, config: PlantConfig) -> None:
        """
        Use a new schedule from now on; the current output is kept.

        :param config: the new configuration (its ``initial_output`` applies at the next reset)
        """
        self._config = config

    def reset(self) -> None:
        """Return the output to the configured initial output."""
        self._output = self._config.initial_output

    def advance(self, u: float, t_start: float, t_end: float) -> float:
        """
        Hold ``u`` over ``[t_start, t_end]`` and return the output at ``t_end``.

        :param u: the control input, held over the interval
        :param t_start: start of the interval, seconds since the plant started
        :param t_end: end of the interval, >= ``t_start``
        :return: the plant output at ``t_end`` (see :func:`advance_output`)
        :raises ValueError: if ``t_end < t_start``
        """
        if t_end < t_start:
            raise ValueError(f'interval end {t_end!r} is before its start {t_start!r}')
        c = self._config
        self._output = advance_output(
            c.schedule_times, c.schedule_a, c.schedule_b, self._output, u, t_start, t_end)
        return self._output
