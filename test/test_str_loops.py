"""
The direct self-tuner in the offline loops: Example 3.7 of Astrom and Wittenmark, same tick.

The oracle is the indirect design for the true plant (the Diophantine equation solved in
test_direct_str from scipy's sampled motor, not the book's printed numbers), and the book's
numbers are checked against it there.
"""

import math
from pathlib import Path

from direct_str_ros.core.control_law import ControlLawConfig
from direct_str_ros.core.direct_str import DirectStrConfig
from direct_str_ros.core.divergence import diverged
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.core.reference_signal import ReferenceSignalConfig
from direct_str_ros.core.tracking_metrics import rms_after
from direct_str_ros.offline import compiled_loop
from direct_str_ros.offline.sampled_loop import (COLUMNS, Scenario, scenario_columns,
                                                 scenario_from_parameters, simulate)
import numpy as np
import pytest
import scipy.signal
from test_direct_str import indirect_design, model_poles, motor
import yaml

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


# -- the lesson's study under the self-tuner (config/lesson_study_direct_str.yaml) -------------

REPO = Path(__file__).resolve().parents[1]


def fast_run(scenario):
    """Run a scenario with the compiled loop where numba is installed (bit for bit the same)."""
    if compiled_loop.available():
        return compiled_loop.simulate_compiled(scenario)
    return simulate(scenario)


def shipped_study(name):
    """Return the scenario of a shipped configuration, as run_scenario builds it."""
    nodes = yaml.safe_load((REPO / 'config' / name).read_text())
    table = {node: values['ros__parameters'] for node, values in nodes.items()
             if node not in ('/**', 'lockstep_clock')}
    rate = nodes['/**']['ros__parameters']['rate_hz']
    duration = nodes['lockstep_clock']['ros__parameters']['duration']
    scenario, _ = scenario_from_parameters(table, duration, rate)
    return scenario


def test_the_lessons_study_under_the_self_tuner_reaches_the_ideal_estimate():
    scenario = shipped_study('lesson_study_direct_str.yaml')
    lesson = shipped_study('lesson_study.yaml')
    # the same plant, reference, reference model and rate as the lesson's study
    assert (scenario.plant, scenario.reference, scenario.model, scenario.rate_hz) == (
        lesson.plant, lesson.reference, lesson.model, lesson.rate_hz)
    run = fast_run(scenario)
    h, a_m = 1.0 / scenario.rate_hz, scenario.model.a_m
    # the ideal first-order estimate of the plant after t = 20 s, solved here from its
    # exact sampling: y(k+1) = e^(ah) y(k) + b (e^(ah) - 1)/a u(k), A_m = q - e^(a_m h);
    # t0 = A_m(1) is the design's, not estimated: it says the file's A_m is the lesson's model
    a, b = scenario.plant.schedule_a[-1], scenario.plant.schedule_b[-1]
    ideal = {'r0': b * (math.exp(a * h) - 1.0) / a,
             's0': math.exp(a * h) - math.exp(a_m * h), 't0': 1.0 - math.exp(a_m * h)}
    for name, value in ideal.items():
        assert run[name][-1] == pytest.approx(value, rel=1e-9), name
    # the lesson's continuous model, its command held over each period, is the desired
    # response q^-1 A_m(1)/A_m*: y_m(k) = A_m(1) r(k - 1) + e^(a_m h) y_m(k - 1), r(k) the
    # command published at tick k (as the discrete model with discrete_delay 1 computes it)
    desired = scipy.signal.lfilter([0.0, ideal['t0']], [1.0, -math.exp(a_m * h)],
                                   run['reference'])
    assert np.max(np.abs(run['model_output'] - desired)) < 1e-12
    # tracking: far closer than the MRAC on the same run once settled, and before the change
    mrac = fast_run(lesson)
    rms, rms_mrac = (rms_after(r['time'], r['tracking_error'], 25.0) for r in (run, mrac))
    assert rms < rms_mrac / 10
    before = (run['time'] >= 1.0) & (run['time'] < 20.0)
    assert np.max(np.abs(run['tracking_error'][before])) < \
        np.max(np.abs(mrac['tracking_error'][before])) / 10


def test_docs_print_the_runs_of_both_laws_on_the_lessons_study():
    runs = {law: fast_run(shipped_study(name)) for law, name in (
        ('str', 'lesson_study_direct_str.yaml'), ('mrac', 'lesson_study.yaml'))}
    text = (REPO / 'docs' / 'direct_str.md').read_text()
    section = text[text.index("## The lesson's study with the self-tuner"):
                   text.index('## The desired response as the reference model')]
    cells = []
    for run in runs.values():
        after = run['time'] >= 20.0
        worst = int(np.argmax(np.abs(run['tracking_error'][after])))
        cells += [f"{rms_after(run['time'], run['tracking_error'], 25.0):.4e}",
                  f"{abs(run['tracking_error'][after][worst]):.3f} at t = "
                  f"{run['time'][after][worst]:.2f} s"]
    for cell in cells:
        assert cell.replace('e-0', 'e-') in section, cell
    readme = (REPO / 'README.md').read_text()
    (peak, *_, at, _), (peak_mrac, *_) = (cells[index].split() for index in (1, 3))
    assert f"|e| reaches {float(peak):.2f} at t = {float(at):.1f} s (the MRAC's " \
        f'{float(peak_mrac):.2f})' in readme.replace('\n', ' ')
