"""
The simulated uncertain plant ``dy/dt = a*y + b*u`` with piecewise-constant ``a`` and ``b``.

The plant is the only place where ``a`` and ``b`` exist. Its input ``u`` is held over each
sample (zero-order hold) and its output is advanced with the exact discretization, split at
every schedule breakpoint inside the step (:func:`advance_output`), so the simulation is
exact for any sample rate.
"""

from collections import deque
from dataclasses import dataclass
import math
from typing import Optional, Sequence

from direct_str_ros.core.discretization import zoh_coefficients
from direct_str_ros.core.step_memo import memo_keep, memo_row, step_memo
from direct_str_ros.core.validation import (
    ParameterError, require_finite, require_finite_sequence)
import numpy as np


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


def zoh_matrices(a: float, b: float, natural_frequency: float, damping: float,
                 h: float) -> np.ndarray:
    """
    Return the exact ZOH step of the plant with an actuator: ``x+ = Phi x + Gamma u``.

    The state is ``x = [y, p, v]``: ``dy/dt = a*y + b*p`` with the actuator's position ``p``,
    ``dp/dt = v``, ``dv/dt = wn^2*(u - p) - 2*zeta*wn*v`` (unit DC gain). ``[Phi, Gamma]`` is
    the top of ``expm([[A, B], [0, 0]] * h)``, computed by scaling and squaring with a
    Taylor series of degree 16 (relative error below 1e-15 after scaling to norm <= 1/2).
    A plain function of numbers and arrays (numba compiles it).

    :param a: the plant coefficient
    :param b: the plant input gain
    :param natural_frequency: the actuator's ``wn``, rad/s, > 0
    :param damping: the actuator's damping ratio, > 0
    :param h: the step, seconds, >= 0
    :return: a 3x4 array ``[Phi | Gamma]``
    """
    m = np.zeros((4, 4))
    m[0, 0], m[0, 1] = a * h, b * h
    m[1, 2] = h
    m[2, 1] = -natural_frequency * natural_frequency * h
    m[2, 2] = -2.0 * damping * natural_frequency * h
    m[2, 3] = natural_frequency * natural_frequency * h
    norm = 0.0
    for i in range(4):
        row = 0.0
        for j in range(4):
            row += abs(m[i, j])
        norm = max(norm, row)
    squarings = 0
    while norm > 0.5:
        norm *= 0.5
        squarings += 1
    scale = 0.5 ** squarings
    for i in range(4):
        for j in range(4):
            m[i, j] *= scale
    result = np.eye(4)
    term = np.eye(4)
    for order in range(1, 17):
        term = _matmul4(term, m) / order
        result = result + term
    for _ in range(squarings):
        result = _matmul4(result, result)
    return result[:3, :]


def _matmul4(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Return ``x @ y`` for 4x4 arrays, by explicit loops (the same sums everywhere)."""
    out = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            total = 0.0
            for k in range(4):
                total += x[i, k] * y[k, j]
            out[i, j] = total
    return out


def advance_with_actuator(memo: np.ndarray, times: Sequence[float], a: Sequence[float],
                          b: Sequence[float], natural_frequency: float, damping: float,
                          state: np.ndarray, u: float, t_start: float, t_end: float) -> float:
    """
    Advance ``state = [y, p, v]`` exactly over ``[t_start, t_end]`` with ``u`` held.

    Split at every schedule breakpoint inside the interval, as :func:`advance_output`.

    :param memo: the plant's memo of steps (:func:`plant_memo`)
    :param times: the schedule's interval start times
    :param a: the plant coefficient of each interval
    :param b: the plant input gain of each interval
    :param natural_frequency: the actuator's ``wn``, rad/s
    :param damping: the actuator's damping ratio
    :param state: ``[y, p, v]``, updated in place
    :param u: the control, held over the interval
    :param t_start: start of the interval, seconds since the plant started
    :param t_end: end of the interval
    :return: the output ``y`` at ``t_end``
    """
    t = t_start
    index = schedule_index(times, t)
    while True:
        boundary = times[index + 1] if index + 1 < len(times) else t_end
        segment_end = min(boundary, t_end)
        h = segment_end - t
        row, found = memo_row(memo, a[index], b[index], h)
        if not found:
            step = zoh_matrices(a[index], b[index], natural_frequency, damping, h)
            for i in range(3):
                for j in range(4):
                    memo[row, 1 + 4 * i + j] = step[i, j]
            memo_keep(memo, row, h)
        y = apply_zoh(memo[row, 1:], state, u)
        if segment_end >= t_end:
            return y
        t = segment_end
        index += 1


def apply_zoh(step: np.ndarray, state: np.ndarray, u: float) -> float:
    """
    Apply one exact step ``x+ = Phi x + Gamma u`` to ``state = [y, p, v]`` in place.

    :param step: ``[Phi | Gamma]`` of :func:`zoh_matrices`, row by row (12 values)
    :param state: the state, updated in place
    :param u: the held input
    :return: the new ``y``
    """
    y = step[0] * state[0] + step[1] * state[1] + step[2] * state[2] + step[3] * u
    p = step[4] * state[0] + step[5] * state[1] + step[6] * state[2] + step[7] * u
    v = step[8] * state[0] + step[9] * state[1] + step[10] * state[2] + step[11] * u
    state[0], state[1], state[2] = y, p, v
    return y


_MASK = (1 << 64) - 1


def _splitmix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & _MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK
    return x ^ (x >> 31)


def measurement_noise(seed: int, tick: int) -> float:
    """
    Return the standard normal noise sample of a tick: a function of ``(seed, tick)`` only.

    Counter-based (splitmix64, then Box-Muller), so a run is reproducible whatever the order
    in which samples are drawn, in any process, and lockstep runs stay byte-identical.

    :param seed: the noise seed, >= 0
    :param tick: the tick index
    :return: a sample of N(0, 1)
    """
    first = _splitmix64((seed << 33) ^ (2 * tick))
    second = _splitmix64((seed << 33) ^ (2 * tick + 1))
    u1 = ((first >> 11) + 1) * 2.0 ** -53  # in (0, 1]
    u2 = (second >> 11) * 2.0 ** -53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def dropout_draw(seed: int, tick: int) -> float:
    """
    Return the uniform draw in [0, 1) that decides whether a tick's measurement is lost.

    Counter-based like :func:`measurement_noise` (from another stream of the same seed).

    :param seed: the seed, >= 0
    :param tick: the tick index
    :return: the draw; the sample is lost when it is below ``measurement_dropout``
    """
    return (_splitmix64(((seed << 33) ^ tick) + 0x5DEECE66D) >> 11) * 2.0 ** -53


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


#: The longest measurement delay accepted, ticks.
MAX_MEASUREMENT_DELAY = 100000


class ScheduleLengthError(ParameterError):
    """The schedule's arrays are each valid but have different lengths."""


@dataclass(frozen=True)
class PlantConfig:
    """
    Configuration of the plant; field names are the plant node's parameter names.

    ``schedule_times[i]`` is the time (seconds since the plant started) from which
    ``a = schedule_a[i]`` and ``b = schedule_b[i]`` hold, until the next entry. The rest
    makes the plant show why robustness matters; the defaults leave it the lesson's plant:
    unmodelled second-order actuator dynamics with unit DC gain between ``u`` and the plant
    (``actuator_natural_frequency`` > 0), a sinusoidal disturbance and seeded Gaussian
    noise on the measured output, and a constant disturbance added to ``u``.
    """

    initial_output: float = 0.0
    schedule_times: Sequence[float] = (0.0, 20.0)
    schedule_a: Sequence[float] = (-0.6, -1.0)
    schedule_b: Sequence[float] = (1.2, 0.8)
    actuator_natural_frequency: float = 0.0
    actuator_damping_ratio: float = 1.0
    output_disturbance_amplitude: float = 0.0
    output_disturbance_frequency: float = 0.0
    output_noise_stddev: float = 0.0
    noise_seed: int = 0
    input_disturbance: float = 0.0
    measurement_delay: int = 0
    measurement_dropout: float = 0.0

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
        for name in ('actuator_natural_frequency', 'output_disturbance_frequency',
                     'output_noise_stddev'):
            value = require_finite(name, getattr(self, name))
            if value < 0.0:
                raise ParameterError(name, value, 'must be >= 0 (0: none)')
            object.__setattr__(self, name, value)
        damping = require_finite('actuator_damping_ratio', self.actuator_damping_ratio)
        if damping <= 0.0:
            raise ParameterError('actuator_damping_ratio', damping, 'must be > 0')
        object.__setattr__(self, 'actuator_damping_ratio', damping)
        for name in ('output_disturbance_amplitude', 'input_disturbance'):
            object.__setattr__(self, name, require_finite(name, getattr(self, name)))
        for name in ('noise_seed', 'measurement_delay'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ParameterError(name, value, 'must be a whole number >= 0')
        if self.measurement_delay > MAX_MEASUREMENT_DELAY:
            raise ParameterError('measurement_delay', self.measurement_delay,
                                 f'must be <= {MAX_MEASUREMENT_DELAY} ticks')
        dropout = require_finite('measurement_dropout', self.measurement_dropout)
        if not 0.0 <= dropout < 1.0:
            raise ParameterError('measurement_dropout', dropout, 'must be in [0, 1)')
        object.__setattr__(self, 'measurement_dropout', dropout)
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

    :param config: the plant's coefficients schedule, initial output and disturbances
    """

    def __init__(self, config: PlantConfig) -> None:
        self._config = config
        self._state = np.array([config.initial_output, 0.0, 0.0])
        self._memo = plant_memo()
        self._delayed: Optional[deque] = None

    @property
    def config(self) -> PlantConfig:
        """Return the configuration in force."""
        return self._config

    @property
    def output(self) -> float:
        """Return the current plant output ``y`` (without the measurement disturbances)."""
        return float(self._state[0])

    def reconfigure(self, config: PlantConfig) -> None:
        """
        Use a new configuration from now on; the current state is kept.

        :param config: the new configuration (its ``initial_output`` applies at the next reset)
        """
        self._config = config
        self._memo = plant_memo()

    def reset(self) -> None:
        """Return the output to the configured initial output, the actuator to rest."""
        self._state[:] = (self._config.initial_output, 0.0, 0.0)

    def advance(self, u: float, t_start: float, t_end: float) -> float:
        """
        Hold ``u`` over ``[t_start, t_end]`` and return the output at ``t_end``.

        :param u: the control input, held over the interval (``input_disturbance`` is added)
        :param t_start: start of the interval, seconds since the plant started
        :param t_end: end of the interval, >= ``t_start``
        :return: the plant output at ``t_end`` (see :func:`advance_output`)
        :raises ValueError: if ``t_end < t_start``
        """
        if t_end < t_start:
            raise ValueError(f'interval end {t_end!r} is before its start {t_start!r}')
        # A diverging loop overflows the state to inf and NaN, which the nodes report;
        # NumPy's warning about every such operation would only repeat it on stderr.
        with np.errstate(over='ignore', invalid='ignore'):
            return self._advance(u, t_start, t_end)

    def _advance(self, u: float, t_start: float, t_end: float) -> float:
        c = self._config
        self._state[0] = plant_step(
            self._memo, c.schedule_times, c.schedule_a, c.schedule_b,
            c.actuator_natural_frequency, c.actuator_damping_ratio, c.input_disturbance,
            self._state, u, t_start, t_end)
        return float(self._state[0])

    def channel(self, measurement: float, tick: int) -> float:
        """
        Pass a measurement through the simulated channel: delayed, and perhaps lost.

        The value published at tick ``k`` is the measurement of tick ``k - measurement_delay``
        (the initial output before that), or NaN when the channel lost it (probability
        ``measurement_dropout``): NaN keeps the lockstep protocol's one sample per tick, and
        a receiver holds its last good value and counts the loss.

        :param measurement: this tick's measurement
        :param tick: the tick index (from 1)
        :return: what the plant publishes
        """
        c = self._config
        delay = c.measurement_delay
        if delay:
            if self._delayed is None or self._delayed.maxlen != delay + 1:
                self._delayed = deque([c.initial_output] * (delay + 1), maxlen=delay + 1)
            self._delayed.append(measurement)
            measurement = self._delayed[0]
        if c.measurement_dropout > 0.0 and \
                dropout_draw(c.noise_seed, tick) < c.measurement_dropout:
            return math.nan
        return measurement

    def measured(self, t: float, tick: int) -> float:
        """
        Return the output as measured at tick ``tick`` (time ``t``): with the disturbances.

        :param t: seconds since the plant started
        :param tick: the tick index (the noise sample's counter)
        :return: the measurement
        """
        c = self._config
        noise = c.output_noise_stddev * measurement_noise(c.noise_seed, tick) \
            if c.output_noise_stddev > 0.0 else 0.0
        return measure(float(self._state[0]), c.output_disturbance_amplitude,
                       c.output_disturbance_frequency, noise, t)


def plant_memo() -> np.ndarray:
    """
    Return an empty memo of the plant's exact steps with the actuator, for :func:`plant_step`.

    The actuator's step (a 4x4 matrix exponential) costs far more than applying it; the
    scalar step without the actuator (two ``exp``) costs about what a lookup does, so only
    the actuator's steps are kept. The memo is keyed by ``(a, b)`` and holds the steps of one
    actuator (``wn``, damping): a plant whose actuator changes takes a new memo.

    :return: the memo (steps of 12 values: the actuator's ``[Phi | Gamma]``)
    """
    return step_memo(12)


def plant_step(memo: np.ndarray, times: Sequence[float], a: Sequence[float],
               b: Sequence[float], natural_frequency: float, damping: float,
               input_disturbance: float, state: np.ndarray, u: float, t_start: float,
               t_end: float) -> float:
    """
    Advance the plant's state over one interval: with or without the actuator.

    :param memo: the plant's memo of the actuator's steps (:func:`plant_memo`)
    :param times: the schedule's interval start times
    :param a: the plant coefficient of each interval
    :param b: the plant input gain of each interval
    :param natural_frequency: the actuator's ``wn`` (0: no actuator dynamics)
    :param damping: the actuator's damping ratio
    :param input_disturbance: added to ``u``
    :param state: ``[y, p, v]`` (only ``y`` without an actuator); updated in place by the
        actuator path, the caller stores ``y``
    :param u: the control, held over the interval
    :param t_start: start of the interval
    :param t_end: end of the interval
    :return: ``y`` at ``t_end``
    """
    if input_disturbance != 0.0:
        u = u + input_disturbance
    if natural_frequency > 0.0:
        return advance_with_actuator(memo, times, a, b, natural_frequency, damping, state, u,
                                     t_start, t_end)
    return advance_output(times, a, b, state[0], u, t_start, t_end)


def measure(y: float, amplitude: float, frequency: float, noise: float, t: float) -> float:
    """
    Return the measured output: ``y + amplitude*sin(frequency*t) + noise``.

    :param y: the plant output
    :param amplitude: the sinusoidal disturbance's amplitude (0: none)
    :param frequency: its angular frequency, rad/s
    :param noise: this tick's noise sample (already scaled)
    :param t: seconds since the plant started
    :return: the measurement
    """
    if amplitude != 0.0:
        y = y + amplitude * math.sin(frequency * t)
    if noise != 0.0:
        y = y + noise
    return y
