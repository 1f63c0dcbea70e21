"""
The controller node with ``law: direct_str``: Example 3.7 on the nodes, and the safety shell.

Example 3.7 runs on the four real nodes and the lockstep clock, with ``trigger: input``;
its oracle is the indirect design for the true plant (the Diophantine equation solved in
test_direct_str from scipy's sampled motor) and the offline loop (bit for bit). The safety
tests step simulated time by hand and play the other nodes, as test_controller_node does.
"""

from dataclasses import replace
import math

from diagnostic_msgs.msg import DiagnosticStatus
from direct_str_ros.core.direct_str import DirectStrConfig, str_applied, str_state, str_step
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.offline.sampled_loop import simulate
from direct_str_ros.tools.scenario import run_nodes, ScenarioError
from helpers import sim_params, spin_until
import numpy as np
import pytest
from rclpy.parameter import Parameter
import scipy.signal
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import Trigger
from test_controller_node import Loop, values_of
from test_direct_str import indirect_design, model_poles, motor
from test_str_loops import example_3_7

#: At 2 Hz an input is stale only after more than two periods.
TIMEOUT = {'input_timeout': 2.0}


def example_table():
    """Return Example 3.7 as the nodes' parameters (the scenario of test_str_loops)."""
    tuner = example_3_7().tuner
    return {
        'plant': {'order': 2, 'schedule_times': [0.0], 'schedule_numerators': [0.0, 1.0],
                  'schedule_denominators': [1.0, 0.0], **TIMEOUT},
        'reference_generator': {'waveform': 'square', 'offset': 0.0, 'amplitude': 1.0,
                                'angular_frequency': 2.0 * math.pi / 50.0},
        'reference_model': TIMEOUT,
        'controller': {'law': 'direct_str', 'trigger': 'input',
                       'model_denominator_q': list(tuner.model_denominator_q), **TIMEOUT},
    }


@pytest.mark.slow
def test_example_3_7_on_the_nodes_reaches_the_design_bit_identical_to_the_offline_loop():
    run = run_nodes(example_table(), duration=500.0, rate_hz=2.0)
    columns = run.columns
    assert tuple(columns)[6:] == ('r0', 'r1', 's0', 's1', 't0')
    r0, r1, s0, s1, t0 = (columns[name][-1] for name in ('r0', 'r1', 's0', 's1', 't0'))
    b, a = motor()
    a_m = model_poles()
    assert (r1 / r0, s0 / r0, s1 / r0, t0 / r0) == pytest.approx(
        indirect_design(b, a, a_m), abs=0.01)
    desired = scipy.signal.lfilter([0.0, np.sum(a_m)], a_m, columns['reference'])
    assert np.max(np.abs(columns['plant_output'][-100:] - desired[-100:])) < 1e-2
    offline = simulate(example_3_7())
    for name, values in columns.items():
        assert np.array_equal(values, offline[name]), name


def test_lost_samples_drive_no_estimation_on_the_nodes_as_offline():
    # measurement_dropout: a lost sample is NaN in its place; the self-tuner does not estimate
    # on the held value (its law goes on from it), on the nodes as in the offline loop (bit
    # for bit)
    table = example_table()
    table['plant'].update({'measurement_dropout': 0.2, 'noise_seed': 4})
    run = run_nodes(table, duration=100.0, rate_hz=2.0)
    scenario = example_3_7(duration=100.0)
    scenario = replace(scenario, plant=replace(scenario.plant, measurement_dropout=0.2,
                                               noise_seed=4))
    offline = simulate(scenario)
    assert np.isnan(offline['plant_output']).sum() > 10
    for name, values in run.columns.items():
        assert np.array_equal(values, offline[name], equal_nan=True), name
    # a tick whose sample was lost keeps the estimate (its control comes from the last good
    # sample, and the estimation waits until that one has left the filter's memory)
    lost = np.flatnonzero(np.isnan(offline['plant_output'][:-1]) & (np.arange(199) > 0))
    assert all(offline['r0'][k] == offline['r0'][k - 1] for k in lost)


class TunerLoop(Loop):
    """The controller with the self-tuner, fed by hand; also records its estimate topics."""

    def __init__(self, ros, **parameters):
        values = {'law': 'direct_str', 'str_order': 1, 'model_denominator_q': [-0.5],
                  'initial_parameters': [1.0, 0.0]}
        values.update(parameters)
        super().__init__(ros, **values)
        self.estimates, self.predictions = [], []
        self.driver.create_subscription(
            Float64MultiArray, 'controller/parameters', self.estimates.append, 100)
        self.driver.create_subscription(
            Float64, 'controller/prediction_error',
            lambda message: self.predictions.append(message.data), 100)

    def step_estimate(self, **samples):
        """Feed samples (if any), tick, and return the outputs and the estimate published."""
        count, predicted = len(self.estimates), len(self.predictions)
        if samples:
            self.feed(**samples)
        out = self.step()
        spin_until(self.executor, lambda: len(self.estimates) > count and
                   len(self.predictions) > predicted, what='the estimate')
        return out, self.estimates[-1]


def plain_tuner(samples):
    """Return the first-order tuner's (control, estimate) after each (y, u_c): the oracle."""
    config = DirectStrConfig(str_order=1, model_denominator_q=(-0.5,),
                             initial_parameters=(1.0, 0.0))
    settings, state = config.settings(), str_state(config)
    results = []
    for y, u_c in samples:
        v, _ = str_step(settings, state, y, u_c, True)
        str_applied(settings, state, v)
        results.append((v, state.theta.copy()))
    return results


def test_the_estimate_is_published_labelled_with_t0_and_the_gains_are_nan(ros):
    loop = TunerLoop(ros)
    samples = [(0.5, 1.0), (0.7, 1.0), (0.6, -1.0)]
    expected = plain_tuner(samples)
    for (y, r), (v, theta) in zip(samples, expected):
        out, estimate = loop.step_estimate(reference=r, plant_output=y, model_output=0.4)
        assert out['control'] == v
        assert list(estimate.data) == [*theta, 0.5]  # t0 = A_m(1) = 1 - 0.5
        assert math.isnan(out['gain_y']) and math.isnan(out['gain_r'])
    assert estimate.layout.dim[0].label == 'r0,s0,t0'
    assert len(loop.predictions) >= 3 and math.isfinite(loop.predictions[-1])


def test_stale_or_non_finite_inputs_hold_safe_control_and_freeze_the_estimate(ros):
    loop = TunerLoop(ros)
    for _ in range(3):
        _, estimate = loop.step_estimate(reference=1.0, plant_output=0.5, model_output=0.4)
    learned = list(estimate.data)
    # a NaN sample is discarded: the held one does not drive another step
    out, estimate = loop.step_estimate(reference=1.0, plant_output=math.nan, model_output=0.4)
    assert list(estimate.data) == learned
    # the plant output goes silent: stale after input_timeout, safe_control, estimate held
    outs = []
    for _ in range(8):
        out, estimate = loop.step_estimate(reference=1.0, model_output=0.4)
        outs.append(out['control'])
    assert loop.controller.state == 'stale'
    assert outs[-1] == 0.25
    assert list(estimate.data) == learned
    # the fresh samples re-fill the signal history (the regressor's oldest sample past the
    # memory of 1/A_m* = 1/(1 - 0.5 q^-1): 0.5^20 < 1e-6), then it learns
    refill = math.ceil(math.log(1e-6) / math.log(0.5))
    for k in range(refill):
        out, estimate = loop.step_estimate(reference=1.0, plant_output=0.5 + 0.01 * k,
                                           model_output=0.4)
        assert loop.controller.state == 'adapting'
        assert list(estimate.data) == learned
    out, estimate = loop.step_estimate(reference=1.0, plant_output=0.6, model_output=0.4)
    assert list(estimate.data) != learned


def test_adapt_false_and_reset(ros):
    loop = TunerLoop(ros, adapt=False)
    for _ in range(3):
        _, estimate = loop.step_estimate(reference=1.0, plant_output=0.5, model_output=0.4)
    assert list(estimate.data) == [1.0, 0.0, 0.5]
    assert loop.controller.set_parameters([Parameter('adapt', value=True)])[0].successful
    _, estimate = loop.step_estimate(reference=1.0, plant_output=0.6, model_output=0.4)
    assert list(estimate.data)[:2] != [1.0, 0.0]
    client = loop.driver.create_client(Trigger, '/controller/reset')
    spin_until(loop.executor, client.service_is_ready, what='the reset service')
    future = client.call_async(Trigger.Request())
    spin_until(loop.executor, future.done, what='the reset response')
    assert future.result().success and 'initial_parameters' in future.result().message
    assert list(loop.controller.law.parameters) == [1.0, 0.0]


@pytest.mark.parametrize('name, value, words', [
    ('forgetting', 1.5, 'out of range'),  # the descriptor's range, from rcl
    ('forgetting', 0.0, 'must be in (0, 1]'),
    ('leading_coefficient_min', 0.0, 'must be > 0'),
])
def test_a_bad_value_at_runtime_is_refused_with_the_rule(ros, name, value, words):
    node = ros.node(ControllerNode(context=ros.context, parameter_overrides=sim_params(
        law='direct_str', str_order=1, model_denominator_q=[-0.5],
        initial_parameters=[1.0, 0.0])))
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and words in result.reason, result.reason
    assert node.get_parameter(name).value != value


@pytest.mark.parametrize('name, value', [('law', 'mrac'), ('str_order', 3), ('str_delay', 2),
                                         ('model_denominator_q', [-0.4])])
def test_the_structure_is_read_only(ros, name, value):
    node = ros.node(ControllerNode(context=ros.context, parameter_overrides=sim_params(
        law='direct_str')))
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful


def test_the_self_tuners_rate_cannot_change_under_its_estimate(ros):
    # R, S and T belong to one sample period; the lesson's law integrates at any rate
    node = ros.node(ControllerNode(context=ros.context, parameter_overrides=sim_params(
        law='direct_str', rate_hz=100.0)))
    result = node.set_parameters([Parameter('rate_hz', value=20.0)])[0]
    assert not result.successful and result.reason.endswith(
        "'rate_hz' = 20.0 is invalid: cannot change with law direct_str: its estimate is a "
        'discrete-time model of the sample period it was learned at, 1/100 s; start the node '
        'with the new rate_hz'), result.reason
    assert node.get_parameter('rate_hz').value == 100.0
    assert node.set_parameters([Parameter('rate_hz', value=100.0)])[0].successful  # the same
    mrac = ros.node(ControllerNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0)))
    assert mrac.set_parameters([Parameter('rate_hz', value=20.0)])[0].successful


@pytest.mark.parametrize('values, name', [
    ({'initial_parameters': [1.0, 0.0]}, 'initial_parameters'),
    ({'law': 'indirect'}, 'law'),
    ({'gain_store': '/nonexistent/direct_str_gains.json'}, 'gain_store'),
    ({'str_order': 1, 'model_denominator_q': [-1.5], 'initial_parameters': [1.0, 0.0]},
     'model_denominator_q'),
])
def test_a_bad_self_tuner_is_refused_at_start_with_the_rule(ros, values, name):
    with pytest.raises(ParameterError) as caught:
        ControllerNode(context=ros.context, parameter_overrides=sim_params(
            **{'law': 'direct_str', **values}))
    assert caught.value.name == name


def test_run_scenario_refuses_a_bad_self_tuner_before_it_starts():
    table = example_table()
    table['controller']['forgetting'] = 0.0
    with pytest.raises(ScenarioError, match='forgetting'):
        run_nodes(table, duration=1.0, rate_hz=2.0)


@pytest.mark.slow
def test_the_readme_recipes_of_the_self_tuner_run_as_written(tmp_path):
    import json
    from pathlib import Path
    import re
    import shlex
    import subprocess
    import sys
    repo = Path(__file__).resolve().parents[1]
    text = (repo / 'README.md').read_text()
    section = text[text.index('## A second law'):text.index('## Build and run the ROS way')]
    blocks = re.findall(r'```(bash)?\n(.*?)```', section, re.S)
    scenario, printed, sweep, lesson, lesson_printed = (block for _, block in blocks)
    results = {}
    for name, block in (('example', scenario), ('sweep', sweep), ('lesson', lesson)):
        words = shlex.split(block.replace('\\\n', ' '))
        directory = words[words.index('--output-dir') + 1]
        out = tmp_path / Path(directory).name  # the one change: a directory of the test's
        words = [str(Path(sys.executable).parent / Path(words[0]).name),
                 *[str(out) if word == directory else word for word in words[1:]]]
        result = subprocess.run(words, cwd=repo, capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stderr
        results[name] = (result, out)
    # the lesson's study under the self-tuner: as printed, and on the nodes as offline
    result, out = results['lesson']
    assert lesson_printed.strip() in result.stdout
    from direct_str_ros.offline.sampled_loop import simulate
    from test_str_loops import shipped_study
    offline = simulate(shipped_study('lesson_study_direct_str.yaml'))
    final = json.loads((out / 'summary.json').read_text())['final_parameters']
    assert final == {name: float(offline[name][-1]) for name in ('r0', 's0', 't0')}
    result, out = results['example']
    assert printed.strip() in result.stdout  # the final estimates, as the README shows them
    final = json.loads((out / 'summary.json').read_text())['final_parameters']
    ratios = [final[name] / final['r0'] for name in ('r1', 's0', 's1', 't0')]
    shown = re.search(r'= ([-\d., ]+) are those', section).group(1)
    assert [round(value, 4) for value in ratios] == [float(v) for v in shown.split(', ')]
    _, out = results['sweep']
    assert (out / 'sweep.png').is_file()
    assert len((out / 'sweep.csv').read_text().splitlines()) == 1 + 11 * 7


# -- the signals after a hold, the covariance's health, the fault table's rows ----------------

#: Example 3.7's self-tuner on the hand-fed node: n = 2, d0 = 1, no observer.
EXAMPLE = {'str_order': 2, 'model_denominator_q': [-1.3205, 0.4966],
           'initial_parameters': [1.0, 0.0, 0.0, 0.0]}


def fed(loop, samples):
    """Feed ``(r, y)`` samples one tick each; return the controls and estimates published."""
    controls, estimates = [], []
    for r, y in samples:
        out, estimate = loop.step_estimate(reference=r, plant_output=y, model_output=0.0)
        controls.append(out['control'])
        estimates.append(list(estimate.data)[:-1])
    return controls, np.array(estimates)


def test_after_a_hold_the_first_estimation_step_uses_samples_taken_after_it_only(ros):
    from direct_str_ros.core.direct_str import DirectStrConfig
    from helpers import refill_oracle
    from test_str_store import plain_rls, rst
    loop = TunerLoop(ros, **EXAMPLE)
    before = [(1.0, 0.1 * k) for k in range(1, 7)]
    controls, estimates = fed(loop, before)
    # the oracle from the start: signals at rest, RLS from the initial values
    oracle = plain_rls(np.array([1.0, 0.0, 0.0, 0.0]), 100.0 * np.eye(4), controls,
                       [y for _, y in before], 0)
    np.testing.assert_allclose(estimates, [t for t, _ in oracle], rtol=1e-12, atol=1e-12)
    theta, p = oracle[-1]
    held = estimates[-1]
    # the plant output goes silent until stale: safe_control, the estimate held
    while loop.controller.state != 'stale':
        out, _ = loop.step_estimate(reference=1.0, model_output=0.0)
    assert out['control'] == 0.25
    # then Example 3.7's plant in the loop (a re-fill of 41 ticks on the held estimate's
    # RST law: samples made up by hand would let that law diverge meanwhile)
    plant_y, plant_u = [0.0, 0.0], [0.25, 0.25]
    after, controls, estimates = [], [], []
    for k in range(60):
        y = 1.6065 * plant_y[-1] - 0.6065 * plant_y[-2] + 0.1065 * plant_u[-1] + \
            0.0902 * plant_u[-2]
        after.append((1.0 if k % 20 < 10 else -1.0, y))
        control, estimate = fed(loop, after[-1:])
        controls += control
        estimates += list(estimate)
        plant_y.append(y)
        plant_u.append(control[0])
    estimates = np.array(estimates)
    ys = [y for _, y in after]
    # the history re-filled from rest until the filter's memory of its start is below 1e-6
    # (41 ticks: the estimate held; the first keeps the held control), then the RLS on the
    # filtered samples of after the hold
    refill = refill_oracle(DirectStrConfig(**EXAMPLE))
    assert controls[0] == 0.25 and refill == 41
    np.testing.assert_array_equal(estimates[:refill], [held] * refill)
    resumed = plain_rls(theta, p, controls, ys, refill)
    # (the first steps of an RLS with P = 100 I on 41 ticks of filtered history amplify the
    # rounding of scipy's filter against the node's recursion to 1e-8)
    np.testing.assert_allclose(estimates, [t for t, _ in resumed], rtol=1e-6, atol=1e-9)
    for k in range(1, len(after)):
        assert controls[k] == pytest.approx(rst(estimates[k], ys[k], ys[k - 1],
                                                controls[k - 1], after[k][0]),
                                            rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(loop.controller.law.covariance, resumed[-1][1], rtol=1e-6)


def covariance_status(loop, words):
    return loop.wait_status(lambda s: s.level == DiagnosticStatus.WARN and words in s.message,
                            f'a WARN {words!r}')


def test_a_covariance_at_its_bound_is_reported(ros):
    # nothing excites the loop (y = r = 0): P grows as P/lambda until the bound scales it
    loop = TunerLoop(ros, forgetting=0.5, covariance_initial=1.0, covariance_max=1.0)
    for _ in range(3):
        loop.step_estimate(reference=0.0, plant_output=0.0, model_output=0.0)
    covariance = loop.controller.law.covariance
    assert np.trace(covariance) == pytest.approx(2.0, rel=1e-15)  # covariance_max*2*str_order
    status = covariance_status(loop, 'covariance at its bound')
    assert float(values_of(status)['covariance_trace']) == pytest.approx(2.0)
    assert loop.controller.faults()[0]['covariance'][0] == DiagnosticStatus.WARN


def test_a_covariance_no_longer_positive_definite_is_reported(ros):
    # two huge samples: the update's cancellation leaves P with a negative eigenvalue
    loop = TunerLoop(ros, magnitude_limit=1e12)
    for _ in range(2):
        loop.step_estimate(reference=1.0, plant_output=1e8, model_output=0.0)
    smallest = np.linalg.eigvalsh(loop.controller.law.covariance)[0]
    assert smallest <= 0.0
    status = covariance_status(loop, 'covariance not positive definite')
    assert float(values_of(status)['covariance_min_eigenvalue']) <= 0.0
    # ~/reset restores P and the report clears
    client = loop.driver.create_client(Trigger, '/controller/reset')
    spin_until(loop.executor, client.service_is_ready, what='the reset service')
    future = client.call_async(Trigger.Request())
    spin_until(loop.executor, future.done, what='the reset response')
    mark = len(loop.diagnostics)
    status = loop.wait_status(lambda s: 'covariance' not in s.message, 'a report without it',
                              since=mark)
    assert float(values_of(status)['covariance_trace']) == 200.0


@pytest.mark.parametrize('sign_b', [1, -1])
def test_r0_is_held_at_its_floor_on_the_side_of_sign_b(ros, sign_b):
    loop = TunerLoop(ros, sign_b=sign_b, leading_coefficient_min=0.5,
                     initial_parameters=[float(sign_b), 0.0])
    # y stays 0 whatever the control: the least squares drive r0 to 0 at the second step
    # (theta += P phi (y - phi^T theta)/(1 + phi^T P phi), phi = [u_f, 0]), the floor holds it
    (u0, _), (u1, estimate) = [loop.step_estimate(reference=1.0, plant_output=0.0,
                                                  model_output=0.0) for _ in range(2)]
    u0 = u0['control']
    assert u0 == 0.5 / sign_b  # t0 u_c / r0 = 0.5/r0
    plain_r0 = sign_b - 100.0 * u0 / (1.0 + 100.0 * u0 * u0) * u0 * sign_b
    assert sign_b * plain_r0 < 0.5  # where the plain least squares would go
    assert estimate.data[0] == sign_b * 0.5
    assert u1['control'] == 0.5 / (sign_b * 0.5)  # the law divides by the floor, finite


def test_saturation_the_controller_state_is_the_limited_control(ros):
    from test_str_store import plain_rls, rst
    loop = TunerLoop(ros, control_min=-0.5, control_max=0.5, **EXAMPLE)
    samples = [(1.0, 0.0), (1.0, 0.05), (1.0, 0.15), (-1.0, 0.3), (-1.0, 0.2), (1.0, 0.1)]
    controls, estimates = fed(loop, samples)
    ys = [y for _, y in samples]
    assert max(map(abs, controls)) == 0.5 and controls.count(0.5) >= 1
    # the estimator regressed on the limited controls, the law fed back the limited ones
    oracle = plain_rls(np.array([1.0, 0.0, 0.0, 0.0]), 100.0 * np.eye(4), controls, ys, 0)
    np.testing.assert_allclose(estimates, [t for t, _ in oracle], rtol=1e-12, atol=1e-12)
    for k in range(1, len(samples)):
        wanted = rst(estimates[k], ys[k], ys[k - 1], controls[k - 1], samples[k][0])
        assert controls[k] == pytest.approx(min(max(wanted, -0.5), 0.5), rel=1e-12, abs=1e-12)
    status = loop.wait_status(lambda s: 'saturated' in s.message, 'the saturation WARN',
                              feed=lambda: loop.feed(reference=1.0, plant_output=0.0,
                                                     model_output=0.0))
    assert status.level == DiagnosticStatus.WARN
    # asking does not reset the report period's counts: the same answer twice
    for _ in range(3):
        loop.step_estimate(reference=1.0, plant_output=0.0, model_output=0.0)
    first = loop.controller.faults()
    assert 'saturated' in first[0] or loop.controller.since_report('law_ticks') == 0
    assert loop.controller.faults() == first


@pytest.mark.parametrize('law, given, expected', [
    ('direct_str', ('gamma_r:=3.0', 'initial_gain_y:=0.5', 'gamma_y:=1.5'),
     'law direct_str does not use gamma_r = 3.0, initial_gain_y = 0.5: parameters of law '
     'mrac, no effect here'),
    ('mrac', ('str_order:=3', 'forgetting:=0.98'),
     'law mrac does not use str_order = 3, forgetting = 0.98: parameters of law direct_str, '
     'no effect here'),
])
def test_a_parameter_of_the_other_law_is_named_as_having_no_effect(processes, law, given,
                                                                   expected):
    # gamma_y = 1.5 is its default: a shared parameters file may set it, nothing to say
    from direct_str_ros.tools.processes import read_until, start_node
    process = start_node('controller', '-p', f'law:={law}',
                         *(item for value in given for item in ('-p', value)))
    processes.append(process)
    lines = read_until(process.stdout, lambda line: 'active: ticking' in line, timeout=60.0)
    assert [line for line in lines if 'does not use' in line][0].endswith(expected), lines


def test_setting_a_parameter_of_the_other_law_says_it_has_no_effect(ros, capfd):
    node = ros.node(ControllerNode(context=ros.context, parameter_overrides=sim_params(
        law='direct_str')))
    capfd.readouterr()
    assert node.set_parameters([Parameter('gamma_r', value=1.5)])[0].successful
    assert 'law direct_str does not use gamma_r = 1.5: a parameter of law mrac, no effect ' \
        'here' in capfd.readouterr().err  # named when set, default or not
    assert node.set_parameters([Parameter('forgetting', value=0.99)])[0].successful
    assert 'does not use' not in capfd.readouterr().err  # the self-tuner's own


@pytest.mark.parametrize('values, warned', [
    ({'law': 'direct_str', 'rate_hz': 500.0}, True),  # Example 3.7's A_m at 500 Hz
    ({'law': 'direct_str', 'rate_hz': 2.0, 'input_timeout': 2.0}, False),  # its design rate
    ({'law': 'direct_str', 'rate_hz': 500.0, 'model_denominator_q': [-1.9, 0.905]}, False),
    ({'law': 'mrac', 'rate_hz': 500.0}, False),  # the MRAC has no A_m
])
def test_the_default_desired_response_away_from_its_design_rate_is_named(
        ros, capfd, values, warned):
    capfd.readouterr()
    ros.node(ControllerNode(context=ros.context, parameter_overrides=sim_params(**values)))
    err = capfd.readouterr().err
    # what the polynomial asks at the rate, solved here: the slowest root z of A_m is the
    # sampled image of s = ln(z) * rate
    roots = np.roots([1.0, -1.3205, 0.4966]).astype(complex)
    asked = min(abs(np.log(roots))) * values['rate_hz']
    expected = (f"model_denominator_q = [-1.3205, 0.4966] is its default, Example 3.7's "
                f'desired response for rate_hz 2 (omega_n = 1 rad/s, zeta = 0.7); at rate_hz '
                f'{values["rate_hz"]:g} it asks for omega_n = {asked:.3g} rad/s')
    assert (expected in err) == warned, err


def test_a_failed_tick_is_recorded_by_the_law_as_the_safe_control_it_published(ros):
    # the failed tick published safe_control, but the self-tuner's last control (its rate
    # limit's reference) and its history still held the control before: the plant got
    # another than the law knew
    loop = TunerLoop(ros)
    for _ in range(3):
        loop.step_estimate(reference=1.0, plant_output=0.5, model_output=0.4)
    law, failing = loop.controller.law, [True]
    tuner, tick = law.tuner, law.tick
    assert tuner.last_control != 0.25

    def fail_once(*args):
        if failing:
            failing.pop()
            raise RuntimeError('injected')
        return tick(*args)
    law.tick = fail_once
    out, _ = loop.step_estimate(reference=1.0, plant_output=0.5, model_output=0.4)
    assert out['control'] == 0.25  # safe_control, published
    assert tuner.last_control == 0.25 and tuner.refilling > 0  # held: the history restarted
