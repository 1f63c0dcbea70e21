"""
Plants of any order on the real nodes in lockstep, against an oracle written here.

The oracle knows nothing of the package: the observer canonical form written from the
textbook formula (``y = x_1``; its state carries across a schedule change), discretized by
python-control's ``c2d`` (zero-order hold), and a plain state recursion driven by the
control column of results.csv as the plant applied it (the control published at tick
``k - 1``; ``u = 0`` at tick 1, before any control arrived).
"""

import control
from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.core.exact_steps import KEPT_STEPS
from direct_str_ros.core.plant import Plant, PlantConfig
from direct_str_ros.core.reference_model import ReferenceModelConfig
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.offline.sampled_loop import Scenario, simulate
from direct_str_ros.tools.scenario import run_nodes
from helpers import observer_form
import numpy as np
import pytest

#: The DC motor from voltage to angle, 1/(s(s + 1)), then after t = 10 s the plant
#: 2/(s^2 + 3 s + 2): order 2, numerators and denominators one interval after the other.
DC_MOTOR = {'order': 2, 'schedule_times': [0.0, 10.0],
            'schedule_numerators': [0.0, 1.0, 0.0, 2.0],
            'schedule_denominators': [1.0, 0.0, 3.0, 2.0]}
#: A joint with its drive, third order: 1/((s + 1)(s + 2)(s + 3)), then 4/((s + 1)^2 (s + 4)).
JOINT = {'order': 3, 'schedule_times': [0.0, 6.0],
         'schedule_numerators': [0.0, 0.0, 6.0, 0.0, 0.0, 4.0],
         'schedule_denominators': [6.0, 11.0, 6.0, 6.0, 9.0, 4.0]}
#: A slow adaptation so that the loop stays bounded on plants it was not designed for.
GENTLE_LAW = {'gamma_y': 0.05, 'gamma_r': 0.05}
#: At 2 Hz a node's inputs are stale only after more than two periods.
TIMEOUT = {'input_timeout': 2.0}


def table(plant):
    """Return the nodes' parameters of a run at 2 Hz with this plant."""
    return {'plant': {**plant, **TIMEOUT}, 'controller': {**GENTLE_LAW, **TIMEOUT},
            'reference_model': TIMEOUT}


def oracle_outputs(plant, control_applied, period):
    """Return the output at each tick of the plant driven by the held controls, by c2d."""
    n, times = plant['order'], plant['schedule_times']
    steps = []
    for i in range(len(times)):
        a, b, c, _ = observer_form(plant['schedule_numerators'][i * n:(i + 1) * n],
                                   plant['schedule_denominators'][i * n:(i + 1) * n])
        discrete = control.c2d(control.ss(a, b, c, np.zeros((1, 1))), period, method='zoh')
        steps.append((np.asarray(discrete.A), np.asarray(discrete.B).reshape(n)))
    x = np.zeros(n)
    outputs = []
    for k, u in enumerate(control_applied, start=1):
        start = (k - 1) * period
        interval = max(i for i in range(len(times)) if times[i] <= start)
        phi, gamma = steps[interval]
        x = phi @ x + gamma * u
        outputs.append(x[0])
    return np.array(outputs)


def applied(columns):
    """Return the control the plant held over tick k: what the controller published at k - 1."""
    return np.concatenate([[0.0], columns['control'][:-1]])


@pytest.mark.parametrize('plant, duration', [(DC_MOTOR, 20.0), (JOINT, 12.0)],
                         ids=['dc_motor', 'third_order'])
def test_a_plant_of_higher_order_on_the_nodes_is_its_exact_zoh_discretization(plant, duration):
    rate_hz = 2.0
    run = run_nodes(table(plant), duration=duration,
                    rate_hz=rate_hz)
    columns = run.columns
    assert columns['time'].size == round(duration * rate_hz)
    assert np.all(np.isfinite(columns['plant_output'])), 'the run must stay bounded'
    expected = oracle_outputs(plant, applied(columns), 1.0 / rate_hz)
    scale = max(1.0, float(np.max(np.abs(expected))))
    assert np.max(np.abs(columns['plant_output'] - expected)) <= 1e-12 * scale
    # the schedule changed inside the run, and the output went on from where it was
    change = round(plant['schedule_times'][1] * rate_hz)
    assert columns['plant_output'][change] != 0.0


#: A second-order reference model with unit DC gain, 4/(s^2 + 2.8 s + 4).
SECOND_ORDER_MODEL = {'order': 2, 'numerator': [0.0, 4.0], 'denominator': [2.8, 4.0]}


@pytest.mark.parametrize('model', [{}, SECOND_ORDER_MODEL], ids=['lesson_model', 'model_2'])
def test_the_offline_loop_runs_a_higher_order_plant_bit_identical_to_the_nodes(model):
    nodes = table(DC_MOTOR)
    nodes['reference_model'] = {**nodes['reference_model'], **model}
    run = run_nodes(nodes, duration=20.0, rate_hz=2.0)
    scenario = Scenario(plant=PlantConfig(**DC_MOTOR), law=AdaptiveLawConfig(**GENTLE_LAW),
                        model=ReferenceModelConfig(**model), rate_hz=2.0, duration=20.0)
    offline = simulate(scenario)
    for name, values in run.columns.items():
        assert np.array_equal(values, offline[name]), name
    if model:  # the model's output is its exact discretization, by c2d here
        a, b, c, _ = observer_form(model['numerator'], model['denominator'])
        discrete = control.c2d(control.ss(a, b, c, 0.0), 0.5, method='zoh')
        x, expected = np.zeros(2), []
        commands = np.concatenate([[0.0], run.columns['reference'][:-1]])  # held r(k - 1)
        for r in commands:
            x = np.asarray(discrete.A) @ x + np.asarray(discrete.B).reshape(2) * r
            expected.append(x[0])
        assert np.max(np.abs(run.columns['model_output'] - expected)) <= 1e-12


def test_a_schedule_change_inside_a_tick_splits_the_step_exactly():
    # the change at 1.25 s falls in the middle of the tick from 1.0 to 1.5 s
    config = PlantConfig(order=2, schedule_times=[0.0, 1.25],
                         schedule_numerators=[0.0, 1.0, 0.0, 2.0],
                         schedule_denominators=[1.0, 0.0, 3.0, 2.0])
    plant = Plant(config)
    controls = [1.0, -0.5, 0.25, 2.0, -1.0]
    outputs = [plant.advance(u, 0.5 * k, 0.5 * (k + 1)) for k, u in enumerate(controls)]
    x = np.zeros(2)
    expected = []
    first, second = observer_form([0.0, 1.0], [1.0, 0.0]), observer_form([0.0, 2.0], [3.0, 2.0])
    for k, u in enumerate(controls):
        start, end = 0.5 * k, 0.5 * (k + 1)
        pieces = [(first, start, min(end, 1.25)), (second, max(start, 1.25), end)]
        for (a, b, c, _), t0, t1 in pieces:
            if t1 > t0:
                discrete = control.c2d(control.ss(a, b, c, 0.0), t1 - t0, method='zoh')
                x = np.asarray(discrete.A) @ x + np.asarray(discrete.B).reshape(2) * u
        expected.append(x[0])
    assert np.max(np.abs(np.array(outputs) - np.array(expected))) <= 1e-12


@pytest.mark.parametrize('values, name, words', [
    ({'order': 2}, 'schedule_numerators', 'order 2 needs schedule_numerators'),
    ({'schedule_a': [-1.0, -2.0], 'schedule_numerators': [1.0, 2.0]}, 'schedule_a',
     'give one form'),
    ({'order': 2, 'schedule_numerators': [0.0, 1.0],
      'schedule_denominators': [1.0, 0.0]}, 'schedule_numerators', '2 x 2 = 4 entries'),
    ({'order': 2, 'schedule_times': [0.0], 'schedule_numerators': [0.0, 0.0],
      'schedule_denominators': [1.0, 0.0]}, 'schedule_numerators', 'zero numerator'),
    ({'order': 9}, 'order', 'from 1 to 8'),
])
def test_a_plant_described_wrong_is_refused_with_the_rule(values, name, words):
    with pytest.raises(ParameterError) as caught:
        PlantConfig(**values)
    assert caught.value.name == name
    assert words in str(caught.value)


def test_a_first_order_plant_given_as_transfer_functions_is_the_shorthand_bit_for_bit():
    shorthand = simulate(Scenario(duration=30.0))
    transfer = simulate(Scenario(
        plant=PlantConfig(schedule_numerators=[1.2, 0.8], schedule_denominators=[0.5, 1.0]),
        duration=30.0))
    lesson = simulate(Scenario(
        plant=PlantConfig(schedule_a=[-0.5, -1.0]), duration=30.0))
    assert np.array_equal(transfer['plant_output'], lesson['plant_output'])
    assert not np.array_equal(shorthand['plant_output'], transfer['plant_output'])


def test_sweep_takes_a_plant_of_higher_order_and_equals_the_offline_loop(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    from direct_str_ros.offline.results_file import summarize_columns
    params = tmp_path / 'motor.yaml'
    params.write_text(
        '/**:\n  ros__parameters:\n    rate_hz: 2.0\n    input_timeout: 2.0\n'
        'plant:\n  ros__parameters:\n    order: 2\n    schedule_times: [0.0, 10.0]\n'
        '    schedule_numerators: [0.0, 1.0, 0.0, 2.0]\n'
        '    schedule_denominators: [1.0, 0.0, 3.0, 2.0]\n'
        'lockstep_clock:\n  ros__parameters:\n    duration: 20.0\n')
    out = tmp_path / 'sweep'
    result = subprocess.run(
        [str(Path(sys.executable).parent / 'sweep'), '--params-file', str(params),
         '--vary', 'controller.gamma_y=0.05:0.1:2', '--vary', 'controller.gamma_r=0.05',
         '--rms-from', '0', '--output-dir', str(out)],
        capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    rows = (out / 'sweep.csv').read_text().splitlines()
    header, first = rows[0].split(','), rows[1].split(',')
    scenario = Scenario(plant=PlantConfig(**DC_MOTOR), rate_hz=2.0, duration=20.0,
                        law=AdaptiveLawConfig(gamma_y=0.05, gamma_r=0.05))
    expected = summarize_columns(simulate(scenario), 0.0)['rms_tracking_error']
    assert float(first[header.index('rms_tracking_error')]) == expected


def test_a_plant_node_off_lockstep_keeps_a_bounded_table_and_stays_exact():
    # off lockstep nearly every tick has a new length: the table keeps KEPT_STEPS of them
    config = PlantConfig(order=2, schedule_times=[0.0], schedule_numerators=[0.0, 1.0],
                         schedule_denominators=[1.0, 0.0])
    plant = Plant(config)
    a, b, c, _ = observer_form([0.0, 1.0], [1.0, 0.0])
    x, t = np.zeros(2), 0.0
    for k in range(3 * KEPT_STEPS):
        h = 0.01 + 1e-5 * k
        discrete = control.c2d(control.ss(a, b, c, 0.0), h, method='zoh')
        x = np.asarray(discrete.A) @ x + np.asarray(discrete.B).reshape(2) * 1.0
        assert plant.advance(1.0, t, t + h) == pytest.approx(x[0], abs=1e-12)
        assert plant._steps.table[0, 0] <= KEPT_STEPS  # (the node's own table)
        t += h
