"""The compiled offline loop: the same tick loop as the pure-Python one, so the same bits."""

from dataclasses import replace

from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.core.control_limits import ControlLimitsConfig
from direct_str_ros.core.controller import ExcitationConfig
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.core.reference_model import ReferenceModelConfig
from direct_str_ros.core.reference_signal import ReferenceSignalConfig, WAVEFORMS
from direct_str_ros.offline.compiled_loop import available, compiled_tick_loop, simulate_compiled
from direct_str_ros.offline.sampled_loop import (
    COMMAND_COLUMNS, CommandCache, run_ticks, Scenario, scenario_columns, simulate)
import numpy as np
import pytest
from test_str_loops import example_3_7

pytestmark = pytest.mark.skipif(not available(), reason='numba is not installed')

SCENARIOS = {
    'lesson': Scenario(),
    'changes inside ticks, negative b, square wave': Scenario(
        rate_hz=1000.0, duration=6.0,
        plant=PlantConfig(initial_output=0.2, schedule_times=[0.0, 1.0005, 3.00025],
                          schedule_a=[-0.6, 0.3, -2.0], schedule_b=[-1.2, -0.5, -2.0]),
        reference=ReferenceSignalConfig(waveform='square', angular_frequency=3.0),
        law=AdaptiveLawConfig(sign_b=-1, gamma_y=0.7, initial_gain_r=-0.3),
        safe_control=0.1),
    'actuator, disturbances, noise, robust law, limits': Scenario(
        rate_hz=500.0, duration=3.0,
        plant=PlantConfig(schedule_times=[0.0, 1.0011], schedule_a=[-1.0, -0.5],
                          schedule_b=[2.0, 1.5], actuator_natural_frequency=15.13,
                          actuator_damping_ratio=0.99, output_disturbance_amplitude=0.1,
                          output_disturbance_frequency=16.1, output_noise_stddev=0.01,
                          noise_seed=3, input_disturbance=0.05, measurement_delay=2,
                          measurement_dropout=0.25),
        law=AdaptiveLawConfig(leakage='sigma', leakage_gain=0.1, dead_zone=0.01,
                              normalization=0.5, gain_y_min=-2.0, gain_y_max=0.5),
        limits=ControlLimitsConfig(control_min=-1.0, control_max=1.5,
                                   control_rate_limit=50.0)),
    'freeze on low excitation, step': Scenario(
        duration=8.0, reference=ReferenceSignalConfig(waveform='step'),
        law=AdaptiveLawConfig(initial_gain_r=1.0),
        excitation=ExcitationConfig(excitation_window=0.5, excitation_threshold=1e-3,
                                    freeze_on_low_excitation=True)),
    'step at 333 Hz': Scenario(
        rate_hz=333.0, duration=4.0,
        reference=ReferenceSignalConfig(waveform='step', step_time=0.5)),
}


@pytest.mark.parametrize('name', SCENARIOS)
def test_compiled_loop_is_bit_identical_to_the_pure_python_loop(name):
    scenario = SCENARIOS[name]
    reference, compiled = simulate(scenario), simulate_compiled(scenario)
    assert set(compiled) == set(reference)
    for column, values in reference.items():
        # lost measurements are published as NaN; nothing else may be non-finite
        lossy = column in ('plant_output', 'tracking_error') and \
            scenario.plant.measurement_dropout > 0.0
        assert lossy or np.all(np.isfinite(values)), column
        assert np.array_equal(compiled[column], values, equal_nan=lossy), column


def assert_same_run(run, fresh):
    assert set(run) == set(fresh)
    for column, values in fresh.items():
        assert np.array_equal(run[column], values, equal_nan=True), column


@pytest.mark.parametrize('compiled', [False, True], ids=['pure Python', 'compiled'])
def test_runs_that_share_their_command_columns_compute_the_bits_of_runs_that_do_not(compiled):
    loop = compiled_tick_loop() if compiled else run_ticks
    lesson = Scenario(duration=4.0)
    tuner = example_3_7(duration=60.0)
    cache = CommandCache()
    # the first run of each command fills the cache; the others of the same command,
    # model and ticks take it (the law, the plant and the limits change nothing in it)
    runs = [lesson, replace(lesson, law=AdaptiveLawConfig(gamma_y=4.0, gamma_r=0.2)),
            replace(lesson, plant=SCENARIOS['changes inside ticks, negative b, square wave']
                    .plant),
            replace(lesson, limits=ControlLimitsConfig(control_max=0.8)),
            tuner, replace(tuner, tuner=replace(tuner.tuner, covariance_initial=3.0)),
            # each of these has commands of its own
            replace(lesson, model=ReferenceModelConfig(a_m=-3.0, b_m=3.0)),
            replace(lesson, model=ReferenceModelConfig(initial_output=0.25)),
            # (given as arrays, told apart in the 13th digit)
            replace(lesson, model=ReferenceModelConfig(
                order=2, numerator=np.array([0.0, 2.25]), denominator=np.array([3.0, 2.25]))),
            replace(lesson, model=ReferenceModelConfig(
                order=2, numerator=np.array([0.0, 2.25]),
                denominator=np.array([3.0, 2.25 + 1e-12]))),
            replace(lesson, reference=ReferenceSignalConfig(amplitude=0.5)),
            replace(lesson, rate_hz=250.0), replace(lesson, duration=3.0)]
    for scenario in runs:
        assert_same_run(simulate(scenario, loop, cache), simulate(scenario, loop))


def test_a_run_given_command_columns_uses_them_and_the_cache_keeps_the_last_ones():
    lesson = Scenario(duration=1.0)
    cache = CommandCache(size=2)
    fresh = simulate(lesson, run_ticks, cache)
    key = CommandCache.key(lesson, 2_000_000, 500)
    stored = cache.get(key)
    names = scenario_columns(lesson)
    for row, column in enumerate(COMMAND_COLUMNS):
        assert np.array_equal(stored[row], fresh[names[column]])
    # a run given other columns acts on them: the loop does not compute them again
    cache.put(key, stored + np.array([[0.0], [0.5], [0.0]]))
    given = simulate(replace(lesson, law=AdaptiveLawConfig(gamma_y=2.0)), run_ticks, cache)
    assert np.array_equal(given['reference'], fresh['reference'] + 0.5)
    # the least recently used commands go first
    for rate in (250.0, 100.0):
        simulate(replace(lesson, rate_hz=rate), run_ticks, cache)
    assert cache.get(key) is None
    assert cache.get(CommandCache.key(replace(lesson, rate_hz=250.0), 4_000_000, 250)) \
        is not None


@pytest.mark.parametrize('waveform', WAVEFORMS)
def test_every_waveform_compiles_to_the_same_command(waveform):
    scenario = Scenario(duration=2.0, reference=ReferenceSignalConfig(
        waveform=waveform, angular_frequency=2.0, step_time=0.5))
    assert np.array_equal(simulate_compiled(scenario)['reference'],
                          simulate(scenario)['reference'])


@pytest.mark.parametrize('module, edited', [
    ('direct_str_ros.core.plant', 'advance_output'), ('direct_str_ros.core.plant', 'measure'),
    ('direct_str_ros.offline.compiled_loop', '_uncounted_value'),
    ('direct_str_ros.offline.compiled_loop', '_uncounted_typing')])
def test_the_cache_is_keyed_by_the_source_of_every_compiled_function(monkeypatch, module,
                                                                     edited):
    import importlib
    import inspect

    from direct_str_ros.offline import compiled_loop
    key = compiled_loop.source_key()
    assert compiled_loop.cache_directory().name == key
    # a change in a core function the loop inlines (advance_output) or calls (measure), or
    # in the code generation of the views it runs on, changes the key: nothing stale is
    # loaded
    real = inspect.getsource
    target = getattr(importlib.import_module(module), edited)

    def getsource(function):
        return real(function) + ('    # edited\n' if function is target else '')
    monkeypatch.setattr(inspect, 'getsource', getsource)
    assert compiled_loop.source_key() != key


def _traced_core_calls(scenarios):
    """Return the core functions run_ticks called, found by tracing pure-Python runs."""
    import sys

    from direct_str_ros.offline.sampled_loop import run_ticks
    called, depth = set(), [0]

    def profile(frame, event, argument):
        if event == 'call':
            if frame.f_code is run_ticks.__code__:
                depth[0] += 1
            elif depth[0] and frame.f_globals.get('__name__', '').startswith(
                    'direct_str_ros.core.'):
                called.add((frame.f_globals['__name__'], frame.f_code.co_name))
        elif event == 'return' and frame.f_code is run_ticks.__code__:
            depth[0] -= 1
    sys.setprofile(profile)
    try:
        for scenario in scenarios:
            simulate(scenario)
    finally:
        sys.setprofile(None)
    return called


def test_numba_is_given_every_core_function_the_loop_calls_found_in_its_source():
    from direct_str_ros.core.control_law import ControlLawConfig
    from direct_str_ros.core.direct_str import DirectStrConfig
    from direct_str_ros.offline.compiled_loop import core_calls
    from direct_str_ros.offline.sampled_loop import run_ticks
    # an independent account: what the pure-Python loop is seen calling, every path taken
    motor = PlantConfig(order=2, schedule_times=[0.0], schedule_numerators=[0.0, 1.0],
                        schedule_denominators=[1.0, 0.0])
    self_tuner = Scenario(
        plant=motor, rate_hz=2.0, duration=20.0,
        reference=ReferenceSignalConfig(waveform='square', angular_frequency=0.1256),
        control_law=ControlLawConfig(law='direct_str', trigger='input'),
        tuner=DirectStrConfig(covariance_max=1e3, leading_coefficient_min=0.5))
    traced = _traced_core_calls([*SCENARIOS.values(), self_tuner])
    derived = {(function.__module__, function.__name__) for function in core_calls(run_ticks)}
    assert traced, 'the trace saw no core function'
    assert traced <= derived, sorted(traced - derived)


def test_an_inlined_function_the_loop_does_not_call_is_refused(monkeypatch):
    from direct_str_ros.core import adaptive_law
    from direct_str_ros.offline import compiled_loop
    monkeypatch.setattr(compiled_loop, '_INLINED',
                        (*compiled_loop._INLINED, adaptive_law.gain_rate))
    with pytest.raises(RuntimeError, match='gain_rate'):
        compiled_loop.source_key()


def test_a_second_process_loads_the_compiled_loop_from_the_cache(tmp_path):
    import os
    import subprocess
    import sys
    program = ('from direct_str_ros.offline.compiled_loop import simulate_compiled\n'
               'from direct_str_ros.offline.sampled_loop import Scenario\n'
               'run = simulate_compiled(Scenario(duration=0.5))\n'
               'print(len(run["time"]))\n')
    environment = dict(os.environ, DIRECT_STR_ROS_CACHE=str(tmp_path), NUMBA_DEBUG_CACHE='1')
    outputs = [subprocess.run([sys.executable, '-c', program], env=environment, timeout=240,
                              capture_output=True, text=True, check=True).stdout
               for _ in range(2)]
    assert outputs[0].splitlines()[-1] == outputs[1].splitlines()[-1] == '250'
    assert 'data saved to' in outputs[0] and 'data saved to' not in outputs[1]
    assert 'index loaded from' in outputs[1]
