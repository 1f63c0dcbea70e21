"""The reference command's waveforms and their validation."""

import math

from direct_str_ros.core.reference_signal import ReferenceSignal, ReferenceSignalConfig
from direct_str_ros.core.sample_period import MAX_DURATION
from direct_str_ros.core.validation import MAX_ANGULAR_FREQUENCY, ParameterError
import pytest


def signal(**kwargs):
    return ReferenceSignal(ReferenceSignalConfig(**kwargs))


def test_default_is_the_lessons_sine():
    r = signal()
    for t in (0.0, 1.3, 7.7, 39.9):
        assert r.value(t) == 1.0 + 0.35 * math.sin(0.6 * t)


def test_square_is_positive_in_the_first_half_period():
    r = signal(waveform='square', offset=1.0, amplitude=0.5, angular_frequency=math.pi)
    assert r.value(0.0) == 1.5
    assert r.value(0.5) == 1.5
    assert r.value(0.999) == 1.5
    assert r.value(1.001) == 0.5
    assert r.value(1.999) == 0.5
    assert r.value(2.001) == 1.5


def test_step_switches_at_step_time():
    r = signal(waveform='step', offset=0.2, amplitude=1.0, step_time=2.0)
    assert r.value(1.999) == 0.2
    assert r.value(2.0) == 1.2


def test_constant_is_the_offset():
    assert signal(waveform='constant', offset=0.7).value(123.0) == 0.7


def test_the_largest_accepted_signal_stays_finite_for_the_longest_run():
    for waveform in ('sine', 'square'):
        config = signal(waveform=waveform, offset=-1e308, amplitude=7e307,
                        angular_frequency=MAX_ANGULAR_FREQUENCY)
        assert all(math.isfinite(config.value(t)) for t in (0.0, 1.0, MAX_DURATION))


@pytest.mark.parametrize('kwargs, name', [
    ({'waveform': 'triangle'}, 'waveform'),
    ({'amplitude': math.nan}, 'amplitude'),
    ({'angular_frequency': -1.0}, 'angular_frequency'),
    ({'waveform': 'square', 'angular_frequency': 0.0}, 'angular_frequency'),
    ({'angular_frequency': 1.7e308}, 'angular_frequency'),  # w*t overflows: sin(inf)
    ({'offset': 1.7e308, 'amplitude': 1.7e308}, 'amplitude'),  # the command is inf
])
def test_invalid_configuration_is_refused(kwargs, name):
    with pytest.raises(ParameterError) as caught:
        ReferenceSignalConfig(**kwargs)
    assert caught.value.name == name
