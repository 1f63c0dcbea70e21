"""
The simulated uncertain plant ``dy/dt = a*y + b*u`` with piecewise-constant ``a`` and ``b``.

The plant is the only place where ``a`` and ``b`` exist. Its input ``u`` is held over each
sample (zero-order hold) and its output is advanced with the exact discretization, split at
every schedule breakpoint inside the step, so the simulation is exact for any sample rate.
"""

from bisect import bisect_right
from dataclasses import dataclass
from typing import Sequence

from direct_str_ros.discretization import zoh_step
from direct_str_ros.validation import ParameterError, require_finite, require_finite_sequence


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
        if len(a) != len(times):
            raise ParameterError(
                'schedule_a', list(a),
                f'must have as many entries as schedule_times ({len(times)})')
        if len(b) != len(times):
            raise ParameterError(
                'schedule_b', list(b),
                f'must have as many entries as schedule_times ({len(times)})')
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
        object.__setattr__(self, 'schedule_times', times)
        object.__setattr__(self, 'schedule_a', a)
        object.__setattr__(self, 'schedule_b', b)

    def coefficients_at(self, t: float) -> tuple[float, float]:
        """
        Return ``(a, b)`` in force at time ``t`` (the first interval before time 0).

        :param t: seconds since the plant started
        :return: the plant coefficients ``(a, b)``
        """
        index = max(bisect_right(self.schedule_times, t) - 1, 0)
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

        The interval is split at every schedule breakpoint inside it, so the result is the
        exact solution even when ``a`` and ``b`` change between two samples.

        :param u: the control input, held over the interval
        :param t_start: start of the interval, seconds since the plant started
        :param t_end: end of the interval, >= ``t_start``
        :return: the plant output at ``t_end``
        """
        if t_end < t_start:
            raise ValueError(f'interval end {t_end!r} is before its start {t_start!r}')
        times = self._config.schedule_times
        y = self._output
        t = t_start
        index = max(bisect_right(times, t) - 1, 0)
        while True:
            boundary = times[index + 1] if index + 1 < len(times) else float('inf')
            segment_end = min(boundary, t_end)
            y = zoh_step(self._config.schedule_a[index], self._config.schedule_b[index],
                         y, u, segment_end - t)
            if segment_end >= t_end:
                break
            t = segment_end
            index += 1
        self._output = y
        return y
