"""The offline sampled-data loop against the lesson's continuous-time study."""

import math
import re

from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.core.controller import (
    ADAPTED, AdaptiveController, ControllerConfig, ExcitationConfig, FROZEN)
from direct_str_ros.core.reference_signal import ReferenceSignalConfig
from direct_str_ros.core.tracking_metrics import rms_after
from direct_str_ros.offline.continuous_study import simulate_continuous
from direct_str_ros.offline.sampled_loop import Scenario, simulate
import numpy as np
import pytest

LESSON_RMS = 1.81e-2
LESSON_GAINS = (-0.0404, 1.2213)


def lesson_rk4():
    run = simulate_continuous(Scenario())
    names = ('plant_output', 'model_output', 'gain_y', 'gain_r')
    state = np.column_stack([run[name] for name in names])
    return run['time'], state


@pytest.fixture(scope='module')
def study():
    return simulate(Scenario())


def test_study_matches_the_lesson(study):
    rms = rms_after(study['time'], study['tracking_error'], 25.0)
    assert abs(rms - LESSON_RMS) <= 0.02 * LESSON_RMS
    assert abs(study['gain_y'][-1] - LESSON_GAINS[0]) <= 0.02
    assert abs(study['gain_r'][-1] - LESSON_GAINS[1]) <= 0.02


def test_study_matches_an_independent_continuous_time_integration(study):
    time, state = lesson_rk4()
    reference_rms = rms_after(time, state[:, 0] - state[:, 1], 25.0)
    assert reference_rms == pytest.approx(LESSON_RMS, rel=0.01)
    assert state[-1, 2] == pytest.approx(LESSON_GAINS[0], abs=1e-4)
    assert state[-1, 3] == pytest.approx(LESSON_GAINS[1], abs=1e-4)
    rms = rms_after(study['time'], study['tracking_error'], 25.0)
    assert rms == pytest.approx(reference_rms, rel=0.02)
    assert np.interp(study['time'], time, state[:, 0]) == pytest.approx(
        study['plant_output'], abs=0.01)


def test_sampled_loop_converges_to_the_continuous_study_as_the_rate_grows():
    time, state = lesson_rk4()
    errors = []
    for rate in (100.0, 500.0, 2500.0):
        run = simulate(Scenario(rate_hz=rate))
        errors.append(abs(run['gain_y'][-1] - state[-1, 2]))
    assert errors[0] > errors[1] > errors[2]


def test_first_tick_has_no_inputs_yet(study):
    assert study['time'][0] == 0.002
    assert study['control'][0] == 0.0
    assert study['model_output'][0] == 0.0
    assert study['plant_output'][0] == 0.0
    assert study['model_output'][1] > 0.0


def test_tick_count_and_timing(study):
    assert study['time'].size == 20000
    assert study['time'][-1] == 40.0
    assert np.all(np.diff(study['time']) > 0)


@pytest.mark.parametrize('duration, rate_hz, name, rule', [
    (40.0, 1e-300, 'rate_hz', 'must be >= 1e-06 (a period of at most 1e+06 s)'),
    (1e300, 500.0, 'duration', 'must be <= 1e+09 s'),
    (40.0, 0.0, 'rate_hz', 'must be > 0'),
])
def test_a_period_or_a_run_beyond_what_ros_time_holds_is_refused(duration, rate_hz, name, rule):
    # round(1e9 / 1e-300) and round(1e300 * 1e9 / period) overflowed to OverflowError
    from direct_str_ros.core.sample_period import tick_count
    from direct_str_ros.core.validation import ParameterError
    with pytest.raises(ParameterError, match=f"'{name}' = .* is invalid: {re.escape(rule)}"):
        tick_count(duration, rate_hz)
    assert tick_count(1e9, 1e-6) == 1000  # the bounds themselves


def test_rms_of_an_empty_window_is_nan():
    assert math.isnan(rms_after(np.array([1.0, 2.0]), np.array([1.0, 1.0]), 3.0))


def test_the_offline_scenario_refuses_the_sigma_leakage_the_node_refuses():
    from direct_str_ros.core.validation import ParameterError
    from direct_str_ros.offline.sampled_loop import scenario_from_parameters
    table = {'controller': {'leakage': 'sigma', 'leakage_gain': 1000.0}}
    with pytest.raises(ParameterError, match="'leakage_gain' = 1000.0 .* 2\\*rate_hz"):
        scenario_from_parameters(table, 1.0, 500.0)
    scenario_from_parameters({'controller': {'leakage': 'sigma', 'leakage_gain': 999.0}},
                             1.0, 500.0)


@pytest.mark.parametrize('freeze', [False, True], ids=['no freeze', 'freeze'])
def test_the_offline_controller_is_the_nodes_controller_tick_for_tick(freeze):
    # The node's controller (AdaptiveController, which measures the excitation every tick)
    # replayed on the offline run's samples: at tick k it gets those of tick k - 1. A step
    # command makes the regressor rank one once y settles: with the freeze the gains stop.
    # (Started at k_r = 1, so that y moves at all: from k = 0 the freeze would hold them.)
    scenario = Scenario(duration=8.0, reference=ReferenceSignalConfig(waveform='step'),
                        law=AdaptiveLawConfig(initial_gain_r=1.0),
                        excitation=ExcitationConfig(excitation_window=0.5,
                                                    excitation_threshold=1e-3,
                                                    freeze_on_low_excitation=freeze))
    run = simulate(scenario)
    period = 1.0 / scenario.rate_hz
    controller = AdaptiveController(ControllerConfig(
        scenario.law, scenario.limits, scenario.excitation, scenario.safe_control), period)
    assert run['control'][0] == scenario.safe_control
    adaptations = []
    for k in range(1, run['time'].size):
        u, _, _, adaptation = controller.update(
            run['plant_output'][k - 1], run['reference'][k - 1], run['model_output'][k - 1],
            period)
        adaptations.append(adaptation)
        assert (u, *controller.gains) == (
            run['control'][k], run['gain_y'][k], run['gain_r'][k]), k
    assert (FROZEN in adaptations) == freeze and ADAPTED in adaptations
