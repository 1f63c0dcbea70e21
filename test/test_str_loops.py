"""
The direct self-tuner in the offline loops: Example 3.7 of Astrom and Wittenmark, same tick.

The oracle is the indirect design for the true plant (the Diophantine equation solved in
test_direct_str from scipy's sampled motor, not the book's printed numbers), and the book's
numbers are checked against it there.
"""

import math

from direct_str_ros.core.control_law import ControlLawConfig
from direct_str_ros.core.direct_str import DirectStrConfig
from direct_str_ros.core.divergence import diverged
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.core.reference_signal import ReferenceSignalConfig
from direct_str_ros.core.tracking_metrics import rms_after
from direct_str_ros.offline import compiled_loop
from direct_str_ros.offline.sampled_loop import COLUMNS, Scenario, scenario_columns, simulate
import numpy as np
import pytest
import scipy.signal
from test_direct_str import indirect_design, model_poles, motor

#: The DC motor 1/(s(s + 1)) from voltage to angle.
MOTOR = PlantConfig(order=2, schedule_times=[0.0], schedule_numerators=[0.0, 1.0],
                    schedule_denominators=[1.0, 0.0])
#: A square wave of amplitude 1 and period 50 s, +1 in its first half.
SQUARE = ReferenceSignalConfig(waveform='square', offset=0.0, amplitude=1.0,
                               angular_frequency=2.0 * math.pi / 50.0)


def example_3_7(duration=500.0, trigger='input', **tuner):
    """Return Example 3.7 as a scenario: h = 0.5 s, A_m from zeta = 0.7, omega = 1."""
    a_m = model_poles()
    return Scenario(plant=MOTOR, reference=SQUARE, rate_hz=2.0, duration=duration,
                    control_law=ControlLawConfig(law='direct_str', trigger=trigger),
                    tuner=DirectStrConfig(model_denominator_q=tuple(a_m[1:]), **tuner))


def test_example_3_7_offline_reaches_the_indirect_design_and_the_desired_response():
    run = simulate(example_3_7())
    assert tuple(run) == COLUMNS[:6] + ('r0', 'r1', 's0', 's1', 't0')
    b, a = motor()
    a_m = model_poles()
    r0, r1, s0, s1, t0 = (run[name][-1] for name in ('r0', 'r1', 's0', 's1', 't0'))
    assert (r1 / r0, s0 / r0, s1 / r0, t0 / r0) == pytest.approx(
        indirect_design(b, a, a_m), abs=0.01)
    # y follows q A_m(1)/A_m u_c: u(t) acts on y(t + h), the loop's one sample
    desired = scipy.signal.lfilter([0.0, np.sum(a_m)], a_m, run['reference'])
    assert np.max(np.abs(run['plant_output'][-100:] - desired[-100:])) < 1e-2


def test_the_compiled_loop_runs_the_self_tuner_bit_identical():
    if not compiled_loop.available():
        pytest.skip('numba is not installed')
    scenario = example_3_7(duration=100.0, forgetting=0.98)
    plain, fast = simulate(scenario), compiled_loop.simulate_compiled(scenario)
    for name in plain:
        assert np.array_equal(plain[name], fast[name]), name


def test_with_the_timers_sample_of_delay_example_3_7_is_no_longer_the_books_loop():
    # trigger: timer puts a sample of delay on the controller's edge: the plant as the tuner
    # sees it has d0 = 2, and the tuner designed for d0 = 1 loses the loop
    scenario = example_3_7(trigger='timer')
    run = simulate(scenario)
    assert scenario_columns(scenario)[6:] == ('r0', 'r1', 's0', 's1', 't0')
    assert diverged(run['plant_output']).any()


def test_the_lessons_study_with_same_tick_actuation_keeps_its_rms():
    today = simulate(Scenario())
    same_tick = simulate(Scenario(control_law=ControlLawConfig(trigger='input')))
    assert not np.array_equal(today['control'], same_tick['control'])
    rms = rms_after(same_tick['time'], same_tick['tracking_error'], 25.0)
    assert rms == pytest.approx(rms_after(today['time'], today['tracking_error'], 25.0),
                                rel=0.05)
