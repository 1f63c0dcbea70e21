"""The reference command ``r(t)``: sine, square, step or constant."""

from dataclasses import dataclass
import math

from direct_str_ros.core.validation import (
    MAX_ANGULAR_FREQUENCY, ParameterError, require_finite)

#: The waveforms a :class:`ReferenceSignal` can generate; :func:`reference_value` takes the
#: index.
WAVEFORMS = ('sine', 'square', 'step', 'constant')
SINE, SQUARE, STEP, CONSTANT = range(len(WAVEFORMS))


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
        offset = require_finite('offset', self.offset)
        amplitude = require_finite('amplitude', self.amplitude)
        if not math.isfinite(abs(offset) + abs(amplitude)):
            raise ParameterError(
                'amplitude', amplitude, f'|offset| + |amplitude| must be finite (offset = '
                f'{offset!r}): the command would be inf')
        object.__setattr__(self, 'offset', offset)
        object.__setattr__(self, 'amplitude', amplitude)
        frequency = require_finite('angular_frequency', self.angular_frequency)
        if frequency < 0.0:
            raise ParameterError('angular_frequency', self.angular_frequency, 'must be >= 0')
        if frequency > MAX_ANGULAR_FREQUENCY:
            raise ParameterError(
                'angular_frequency', self.angular_frequency,
                f'must be <= {MAX_ANGULAR_FREQUENCY:g} rad/s (w*t must stay finite)')
        if self.waveform == 'square' and frequency == 0.0:
            raise ParameterError(
                'angular_frequency', self.angular_frequency, 'must be > 0 for a square wave')
        object.__setattr__(self, 'angular_frequency', frequency)
        object.__setattr__(self, 'step_time', require_finite('step_time', self.step_time))

    def arguments(self) -> tuple[int, float, float, float, float]:
        """
        Return the leading arguments of :func:`reference_value` for this configuration.

        :return: ``(waveform index, offset, amplitude, angular_frequency, step_time)``
        """
        return (WAVEFORMS.index(self.waveform), self.offset, self.amplitude,
                self.angular_frequency, self.step_time)


def reference_value(waveform: int, offset: float, amplitude: float, angular_frequency: float,
                    step_time: float, t: float) -> float:
    """
    Return the command ``r(t)`` of a waveform (see :class:`ReferenceSignalConfig`).

    A plain function of numbers (the offline loop compiles it with numba).

    :param waveform: the waveform's index in :data:`WAVEFORMS`
    :param offset: the offset
    :param amplitude: the amplitude (height of the step)
    :param angular_frequency: ``w`` of sine and square, rad/s
    :param step_time: the time of the step, seconds
    :param t: seconds since the generator started
    :return: the command at ``t``
    """
    if waveform == SINE:
        return offset + amplitude * math.sin(angular_frequency * t)
    if waveform == SQUARE:
        # Python's float modulo is fmod shifted into [0, 2*pi) (and numba implements it).
        phase = (angular_frequency * t) % (2.0 * math.pi)
        return offset + (amplitude if phase < math.pi else -amplitude)
    if waveform == STEP:
        return offset + (amplitude if t >= step_time else 0.0)
    return offset


class ReferenceSignal:
    """
    Evaluates the configured command at a time.

    :param config: the waveform and its shape parameters
    """

    def __init__(self, config: ReferenceSignalConfig) -> None:
        self.config = config
        self._arguments = config.arguments()

    def value(self, t: float) -> float:
        """
        Return ``r(t)``.

        :param t: seconds since the generator started
        :return: the command at ``t``
        """
        return reference_value(*self._arguments, t)
