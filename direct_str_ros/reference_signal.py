"""The reference command ``r(t)``: sine, square, step or constant."""

from dataclasses import dataclass
import math

from direct_str_ros.validation import ParameterError, require_finite
import numpy as np

#: The waveforms a :class:`ReferenceSignal` can generate.
WAVEFORMS = ('sine', 'square', 'step', 'constant')


@dataclass(frozen=True)
class ReferenceSignalConfig:
    """
    Configuration of the command; field names are the generator node's parameter names.

    - ``sine``: ``offset + amplitude*sin(angular_frequency*t)``
    - ``square``: ``offset + amplitude*sgn(sin(angular_frequency*t))``, ``+amplitude`` in the
      first half period (and at ``t = 0``)
    - ``step``: ``offset`` before ``step_time``, ``offset + amplitude`` from it on
    - ``constant``: ``offset``
    """

    waveform: str = 'sine'
    offset: float = 1.0
    amplitude: float = 0.35
    angular_frequency: float = 0.6
    step_time: float = 1.0

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        if self.waveform not in WAVEFORMS:
            raise ParameterError('waveform', self.waveform, f'must be one of {list(WAVEFORMS)}')
        object.__setattr__(self, 'offset', require_finite('offset', self.offset))
        object.__setattr__(self, 'amplitude', require_finite('amplitude', self.amplitude))
        frequency = require_finite('angular_frequency', self.angular_frequency)
        if frequency < 0.0:
            raise ParameterError('angular_frequency', self.angular_frequency, 'must be >= 0')
        if self.waveform == 'square' and frequency == 0.0:
            raise ParameterError(
                'angular_frequency', self.angular_frequency, 'must be > 0 for a square wave')
        object.__setattr__(self, 'angular_frequency', frequency)
        object.__setattr__(self, 'step_time', require_finite('step_time', self.step_time))


class ReferenceSignal:
    """
    Evaluates the configured command at a time.

    :param config: the waveform and its shape parameters
    """

    def __init__(self, config: ReferenceSignalConfig) -> None:
        self.config = config

    def value(self, t: float) -> float:
        """
        Return ``r(t)``.

        :param t: seconds since the generator started
        :return: the command at ``t``
        """
        c = self.config
        if c.waveform == 'sine':
            return c.offset + c.amplitude * math.sin(c.angular_frequency * t)
        if c.waveform == 'square':
            phase = math.fmod(c.angular_frequency * t, 2.0 * math.pi)
            if phase < 0.0:
                phase += 2.0 * math.pi
            return c.offset + (c.amplitude if phase < math.pi else -c.amplitude)
        if c.waveform == 'step':
            return c.offset + (c.amplitude if t >= c.step_time else 0.0)
        return c.offset

    def values(self, t: np.ndarray) -> np.ndarray:
        """
        Return ``r`` at many times at once (NumPy; equal to :meth:`value` to rounding).

        :param t: seconds since the generator started
        :return: the command at each time
        """
        c = self.config
        t = np.asarray(t, dtype=float)
        if c.waveform == 'sine':
            return c.offset + c.amplitude * np.sin(c.angular_frequency * t)
        if c.waveform == 'square':
            phase = np.mod(c.angular_frequency * t, 2.0 * math.pi)
            return c.offset + np.where(phase < math.pi, c.amplitude, -c.amplitude)
        if c.waveform == 'step':
            return c.offset + np.where(t >= c.step_time, c.amplitude, 0.0)
        return np.full(t.shape, c.offset)
