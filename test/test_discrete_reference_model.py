"""
The discrete reference model: the direct self-tuner's desired response ``q^-d0 A_m(1)/A_m*``.

Oracles that know nothing of the package: scipy's ``lfilter`` of the same transfer function
on the command samples, a plain recursion written here, and the self-tuner's ideal
parameters solved here from the sampled motor by the Diophantine equation. The acceptance
test: with those parameters and adaptation off, ``tracking_error`` of Example 3.7 is zero to
rounding, offline, compiled and on the nodes in lockstep, with the controller's ``trigger``
either way (with the timer the self-tuner sees one more sample of delay and is designed for
``d0 = 2``, and so is the model).
"""

from dataclasses import replace
import math
from pathlib import Path

from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.core.control_law import ControlLawConfig
from direct_str_ros.core.direct_str import DirectStrConfig
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.core.reference_model import (
    discrete_coefficients, initial_state, model_step, model_steps, ReferenceModel,
    ReferenceModelConfig)
from direct_str_ros.core.tracking_metrics import rms_after
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.reference_model_node import ReferenceModelNode
from direct_str_ros.offline import compiled_loop
from direct_str_ros.offline.sampled_loop import scenario_from_parameters, simulate
from direct_str_ros.tools.scenario import ideal_gain_table, run_nodes
from helpers import advance_clock, Driver, sim_params, spin_until
import numpy as np
import pytest
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
import scipy.signal
from test_direct_str import model_poles, motor
from test_str_loops import example_3_7
import yaml

REPO = Path(__file__).resolve().parents[1]
#: Stable discrete denominators [a_1, ..., a_n] of orders 1 to 3 (complex, real, near 1).
DENOMINATORS = [(-0.6,), (-1.3205, 0.4966), (-1.2, 0.52, -0.08), (-1.9, 0.9025)]
#: Ticks after which the acceptance test's error must be zero to rounding.
TRANSIENT = 20


def commands(count, seed=1):
    return np.random.default_rng(seed).normal(size=count)


def expected_response(denominator, delay, received):
    """
    Return lfilter's ``A_m(1) q^-(d0 - 1) / A_m*`` of the samples the model received.

    The model takes at tick k the command of tick k - 1 (the edge's sample of delay), so
    this is ``A_m(1) q^-d0 / A_m*`` of the commands.
    """
    a = np.concatenate([[1.0], denominator])
    b = np.zeros(delay)
    b[delay - 1] = np.sum(a)
    return scipy.signal.lfilter(b, a, received)


# ---- the core --------------------------------------------------------------------------


@pytest.mark.parametrize('denominator', DENOMINATORS)
@pytest.mark.parametrize('delay', [1, 2, 4])
def test_the_model_is_lfilter_of_the_same_transfer_function(denominator, delay):
    config = ReferenceModelConfig(discrete_denominator=denominator, discrete_delay=delay)
    model = ReferenceModel(config)
    w = commands(3000)
    # one step per tick: the step length does not enter
    got = np.array([model.advance(value, 0.5 if k % 3 else 0.01) for k, value in enumerate(w)])
    assert np.max(np.abs(got - expected_response(denominator, delay, w))) <= 1e-12
    assert model.output == got[-1]


def test_static_gain_is_one_and_the_initial_output_decays_as_the_recursion_says():
    denominator, delay = (-1.3205, 0.4966), 2
    config = ReferenceModelConfig(discrete_denominator=denominator, discrete_delay=delay,
                                  initial_output=0.8)
    assert initial_state(config).tolist() == [0.8, 0.0, 0.0]
    model = ReferenceModel(config)
    assert model.output == 0.8
    gain = 1.0 + sum(denominator)
    past, pending = [0.8, 0.0], [0.0]  # y_m(k-1), y_m(k-2); the command still delayed
    for k in range(200):
        value = 2.0  # a plain recursion written here: the oracle
        y = gain * pending.pop(0) - denominator[0] * past[0] - denominator[1] * past[1]
        pending.append(value)
        past = [y, past[0]]
        assert model.advance(value, 0.5) == pytest.approx(y, abs=1e-12), k
    assert model.output == pytest.approx(2.0, abs=1e-12)


def test_model_step_takes_the_same_coefficients_as_the_class():
    config = ReferenceModelConfig(discrete_denominator=(-1.2, 0.52, -0.08), discrete_delay=3)
    coefficients = discrete_coefficients(config)
    assert coefficients[0] == pytest.approx(0.24, abs=1e-15)  # A_m(1)
    assert coefficients[1:].tolist() == [-1.2, 0.52, -0.08]
    assert discrete_coefficients(ReferenceModelConfig()).shape == (0,)
    assert model_steps(config) is None
    state, model = initial_state(config), ReferenceModel(config)
    table = np.zeros((1, 2))
    for value in commands(100, seed=5):
        assert model_step(0.0, 0.0, table, coefficients, state, value, 0.5) == \
            model.advance(value, 0.5)
    assert state.tolist() == model.state.tolist()


@pytest.mark.parametrize('values, name, rule', [
    ({'discrete_denominator': (-2.0, 1.0)}, 'discrete_denominator',
     'strictly inside the unit circle (roots 1, 1'),            # a double root on the circle
    ({'discrete_denominator': (0.0, 1.0)}, 'discrete_denominator', 'must be stable'),  # +-j
    ({'discrete_denominator': (-1.0,)}, 'discrete_denominator', 'must be stable'),  # q - 1
    ({'discrete_denominator': (-0.5, -0.6)}, 'discrete_denominator', 'magnitudes'),
    ({'discrete_denominator': (math.nan,)}, 'discrete_denominator', 'must be finite'),
    ({'discrete_denominator': 'abc'}, 'discrete_denominator', 'must be an array'),
    ({'discrete_denominator': (0.1,) * 21}, 'discrete_denominator', '1 to 20 coefficients'),
    ({'discrete_denominator': (-0.5,), 'discrete_delay': 0}, 'discrete_delay',
     '1 <= discrete_delay <= 10'),
    ({'discrete_denominator': (-0.5,), 'discrete_delay': 11}, 'discrete_delay', '<= 10'),
    ({'discrete_denominator': (-0.5,), 'discrete_delay': True}, 'discrete_delay', 'whole'),
    ({'discrete_delay': 2}, 'discrete_delay', 'while discrete_denominator is not given'),
    ({'discrete_denominator': (-0.5,), 'a_m': -2.0}, 'a_m', 'give the model one way'),
    ({'discrete_denominator': (-0.5,), 'b_m': 2.0}, 'b_m', 'must keep its default 1.5'),
    ({'discrete_denominator': (-0.5,), 'numerator': (2.0,), 'denominator': (2.0,)},
     'numerator', 'the continuous one is not used'),
    ({'discrete_denominator': (-0.5,), 'order': 2, 'numerator': (0.0, 4.0),
      'denominator': (2.8, 4.0)}, 'order', 'must keep its default 1'),
])
def test_a_bad_discrete_model_is_refused_naming_the_rule(values, name, rule):
    with pytest.raises(ParameterError) as caught:
        ReferenceModelConfig(**values)
    assert caught.value.name == name
    assert rule in caught.value.rule, caught.value.rule


def test_the_state_layout_is_fixed_at_start_and_a_stable_change_keeps_the_state():
    model = ReferenceModel(ReferenceModelConfig(discrete_denominator=(-1.3205, 0.4966),
                                                discrete_delay=2))
    for value in commands(10):
        model.advance(value, 0.5)
    before = model.state
    for config, name in [
            (ReferenceModelConfig(), 'discrete_denominator'),
            (ReferenceModelConfig(discrete_denominator=(-0.5,), discrete_delay=2),
             'discrete_denominator'),
            (ReferenceModelConfig(discrete_denominator=(-1.0, 0.3)), 'discrete_delay')]:
        with pytest.raises(ParameterError) as caught:
            model.reconfigure(config)
        assert caught.value.name == name
    assert model.state.tolist() == before.tolist()
    model.reconfigure(ReferenceModelConfig(discrete_denominator=(-1.0, 0.3), discrete_delay=2))
    assert model.state.tolist() == before.tolist()
    # the new coefficients from now on, on the kept past
    y = 0.3 * before[2] + 1.0 * before[0] - 0.3 * before[1]  # A_m(1) = 1 - 1.0 + 0.3
    assert model.advance(3.0, 0.5) == pytest.approx(y, abs=1e-15)


def test_the_continuous_model_is_untouched_and_has_no_ideal_gains_when_discrete():
    assert not ReferenceModelConfig().discrete
    assert ReferenceModelConfig().state_size() == 1
    config = ReferenceModelConfig(discrete_denominator=(-0.5,))
    with pytest.raises(ValueError, match='no continuous first-order coefficients'):
        config.first_order()
    lesson = PlantConfig()
    assert ideal_gain_table(lesson, ReferenceModelConfig())  # the lesson's matching gains
    assert ideal_gain_table(lesson, config) == []


# ---- the self-tuner's ideal parameters, solved here ------------------------------------


def ideal_parameters(delay, observer=()):
    """
    Return the direct self-tuner's ideal theta for the sampled motor and the pole excess.

    The motor ``y = q^-d0 B*/A* u`` (d0 = 1 for the book's loop; 2 when the timer adds its
    sample of delay). The Diophantine equation ``A_o* A_m* = A* F* + q^-d0 G*`` (deg F* =
    d0 - 1, deg G* = 1) gives the predictor ``A_o* A_m* y(t) = F* B* u(t - d0) + G* y(t - d0)``,
    whose coefficients the self-tuner estimates: ``R* = F* B*``, ``S* = G*`` (padded with
    zeros to the tuner's order). Returns ``(str_order, model_denominator_q, theta)``.
    """
    b, a = motor()
    a_m = model_poles()
    order = 2 + delay - 1  # R* = F* B* of degree d0
    desired = np.convolve(np.concatenate([[1.0], observer]), a_m)
    desired = np.concatenate([desired, np.zeros(order + delay - len(desired) + 1)])
    # unknowns f_1 .. f_(d0-1), g_0, g_1: coefficients of q^-1 .. q^-(d0+1)
    unknowns = delay + 1
    matrix = np.zeros((unknowns, unknowns))
    rhs = np.zeros(unknowns)
    for row in range(unknowns):
        power = row + 1
        rhs[row] = desired[power] - (a[power] if power < len(a) else 0.0)
        for j in range(1, delay):  # f_j q^-j times A*
            if 0 <= power - j < len(a):
                matrix[row, j - 1] = a[power - j]
        for i in range(2):  # g_i q^-(d0 + i)
            if power == delay + i:
                matrix[row, delay - 1 + i] = 1.0
    solution = np.linalg.solve(matrix, rhs)
    f = np.concatenate([[1.0], solution[:delay - 1]])
    r = np.convolve(f, b)
    s = np.concatenate([solution[delay - 1:], np.zeros(order - 2)])
    model_q = np.concatenate([a_m[1:], np.zeros(order - 2)])
    return order, tuple(model_q), tuple(np.concatenate([r, s]))


def test_the_ideal_parameters_of_d0_1_are_the_indirect_design_of_test_direct_str():
    from test_direct_str import indirect_design
    _, _, theta = ideal_parameters(1)
    r0, r1, s0, s1 = theta
    b, a = motor()
    assert (r1 / r0, s0 / r0, s1 / r0, np.sum(model_poles()) / r0) == pytest.approx(
        indirect_design(b, a, model_poles()), abs=1e-12)


def ideal_example(trigger='input', model=True, duration=100.0, model_delay=None):
    """Return Example 3.7 with the ideal parameters held; the discrete model if ``model``."""
    delay = 1 if trigger == 'input' else 2
    observer = () if delay == 1 else (-0.3,)
    order, model_q, theta = ideal_parameters(delay, observer)
    a_m = model_poles()
    scenario = example_3_7(duration=duration, trigger=trigger)
    scenario = replace(
        scenario, law=AdaptiveLawConfig(adapt=False),
        tuner=DirectStrConfig(str_order=order, str_delay=delay, model_denominator_q=model_q,
                              observer_q=observer, initial_parameters=theta),
        control_law=ControlLawConfig(law='direct_str', trigger=trigger))
    if model:
        scenario = replace(scenario, model=ReferenceModelConfig(
            discrete_denominator=tuple(a_m[1:]),
            discrete_delay=delay if model_delay is None else model_delay))
    return scenario


@pytest.mark.parametrize('trigger', ['input', 'timer'])
def test_with_the_ideal_parameters_the_tracking_error_is_zero_offline(trigger):
    scenario = ideal_example(trigger)
    run = simulate(scenario)
    assert run['time'].size == 200 and np.ptp(run['reference']) == 2.0  # the square wave
    assert np.max(np.abs(run['tracking_error'][TRANSIENT:])) < 1e-9
    assert np.max(np.abs(run['plant_output'] - run['model_output'] -
                         run['tracking_error'])) == 0.0
    # the model is lfilter's q^-d0 A_m(1)/A_m* of the command column, to 1e-12
    received = np.concatenate([[0.0], run['reference'][:-1]])
    expected = expected_response(scenario.model.discrete_denominator,
                                 scenario.model.discrete_delay, received)
    assert np.max(np.abs(run['model_output'] - expected)) <= 1e-12
    # the estimate was held: the ideal one throughout
    assert run['r0'][-1] == scenario.tuner.initial_parameters[0]


@pytest.mark.parametrize('trigger, changes', [
    ('input', {'model': False}),             # the continuous model: not the desired response
    ('input', {'model_delay': 2}),           # one tick late
    ('timer', {'model_delay': 1}),           # the timer's sample of delay left out
    ('timer', {'model_delay': 3}),
])
def test_the_model_anywhere_else_leaves_a_tracking_error(trigger, changes):
    run = simulate(ideal_example(trigger, **changes))
    assert np.max(np.abs(run['tracking_error'][TRANSIENT:])) > 1e-2


def test_the_compiled_loop_runs_the_discrete_model_bit_identical():
    if not compiled_loop.available():
        pytest.skip('numba is not installed')
    adaptive = replace(example_3_7(duration=60.0, forgetting=0.98), model=ideal_example().model)
    for scenario in (ideal_example('timer', duration=60.0), adaptive):
        plain, fast = simulate(scenario), compiled_loop.simulate_compiled(scenario)
        for name in plain:
            assert np.array_equal(plain[name], fast[name]), name


# ---- the nodes -------------------------------------------------------------------------


def node_table(scenario):
    """Return the nodes' parameters of an ideal example (the scenario the test checks)."""
    timeout = {'input_timeout': 2.0}
    tuner = scenario.tuner
    controller = {'law': 'direct_str', 'trigger': scenario.control_law.trigger,
                  'adapt': False, 'str_order': tuner.str_order, 'str_delay': tuner.str_delay,
                  'model_denominator_q': list(tuner.model_denominator_q),
                  'initial_parameters': list(tuner.initial_parameters), **timeout}
    if tuner.observer_q:
        controller['observer_q'] = list(tuner.observer_q)
    return {
        'plant': {'order': 2, 'schedule_times': [0.0], 'schedule_numerators': [0.0, 1.0],
                  'schedule_denominators': [1.0, 0.0], **timeout},
        'reference_generator': {'waveform': 'square', 'offset': 0.0, 'amplitude': 1.0,
                                'angular_frequency': 2.0 * math.pi / 50.0},
        'reference_model': {'discrete_denominator': list(scenario.model.discrete_denominator),
                            'discrete_delay': scenario.model.discrete_delay, **timeout},
        'controller': controller,
    }


@pytest.mark.parametrize('trigger', ['input', 'timer'])
def test_on_the_nodes_in_lockstep_the_error_is_zero_and_bit_identical_offline(trigger):
    scenario = ideal_example(trigger, duration=60.0)
    table = node_table(scenario)
    offline, _ = scenario_from_parameters(table, 60.0, 2.0)
    assert offline == scenario  # the table is the scenario the test checks
    run = run_nodes(table, duration=60.0, rate_hz=2.0)
    columns = run.columns
    assert np.max(np.abs(columns['tracking_error'][TRANSIENT:])) < 1e-9
    received = np.concatenate([[0.0], columns['reference'][:-1]])
    expected = expected_response(scenario.model.discrete_denominator,
                                 scenario.model.discrete_delay, received)
    assert np.max(np.abs(columns['model_output'] - expected)) <= 1e-12
    reference = simulate(scenario)
    for name, values in columns.items():
        assert np.array_equal(values, reference[name]), name


def test_the_shipped_example_uses_the_controllers_desired_response():
    text = (REPO / 'config' / 'astrom_wittenmark_3_7.yaml').read_text()
    nodes = yaml.safe_load(text)
    model = nodes['reference_model']['ros__parameters']
    controller = nodes['controller']['ros__parameters']
    assert model['discrete_denominator'] == controller['model_denominator_q']
    assert model['discrete_delay'] == controller['str_delay']
    table = {name: values['ros__parameters'] for name, values in nodes.items()
             if name in ('reference_model', 'controller', 'plant', 'reference_generator')}
    duration = nodes['lockstep_clock']['ros__parameters']['duration']
    scenario, _ = scenario_from_parameters(table, duration, 2.0)
    assert scenario.model.discrete
    run = simulate(scenario)  # what the nodes compute, bit for bit (tested above)
    # the adaptive run tracks the desired response once the estimate has converged
    assert np.max(np.abs(run['tracking_error'][-100:])) < 1e-3
    # the RMS the README and docs/direct_str.md print is this run's
    rms = f"{rms_after(run['time'], run['tracking_error'], 25.0):.4e}".replace('e-0', 'e-')
    readme = (REPO / 'README.md').read_text()
    section = readme[readme.index('## A second law'):readme.index('## Build and run')]
    assert f'RMS {rms} from t = 25 s' in section
    assert f'from t = 25 s is {rms}' in (REPO / 'docs' / 'direct_str.md').read_text()


def model_node(ros, **values):
    return ros.node(ReferenceModelNode(context=ros.context, parameter_overrides=sim_params(
        **{'rate_hz': 2.0, 'input_timeout': 5.0, **values})))


def test_the_node_steps_the_discrete_model_once_per_tick(ros):
    denominator = [-1.3205, 0.4966]
    node = model_node(ros, discrete_denominator=denominator, discrete_delay=2)
    driver = ros.node(Driver(ros.context, publish_to=('reference',),
                             listen_to=('model_output',)))
    executor = ros.executor(node, driver)
    spin_until(executor, lambda: driver.pubs['reference'].get_subscription_count() > 0 and
               driver.count_publishers('model_output') > 0, what='topics to match')
    received = []
    for tick, value in enumerate(commands(12, seed=7), start=1):
        driver.publish('reference', float(value))
        spin_until(executor, lambda v=float(value): node.inputs[0].value == v,
                   what='the reference')
        received.append(float(value))
        advance_clock(executor, driver, node, tick * 500_000_000)
    spin_until(executor, lambda: len(driver.received['model_output']) >= 12, what='outputs')
    expected = expected_response(denominator, 2, received)
    assert np.max(np.abs(np.array(driver.received['model_output']) - expected)) <= 1e-12


@pytest.mark.parametrize('values, message', [
    ({'discrete_denominator': [-2.0, 1.0]},
     "'discrete_denominator' = [-2.0, 1.0] is invalid: must be stable"),
    ({'discrete_denominator': [-0.5], 'a_m': -2.0}, "'a_m' = -2.0 is invalid: must keep"),
    ({'discrete_delay': 3}, "'discrete_delay' = 3 is invalid: must keep its default 1"),
    ({'discrete_denominator': [-0.5], 'discrete_delay': 0}, 'discrete_delay'),
])
def test_a_bad_discrete_model_at_start_stops_the_node_with_the_rule(ros, values, message):
    with pytest.raises((ParameterError, ParameterException)) as caught:
        model_node(ros, **values)
    assert message in str(caught.value)


def test_changes_at_runtime_are_checked_and_the_state_kept(ros):
    node = model_node(ros, discrete_denominator=[-1.3205, 0.4966])
    descriptor = node.describe_parameter('discrete_denominator')
    assert 'strictly inside the unit circle' in descriptor.additional_constraints
    assert 'sample period' in descriptor.description and not descriptor.read_only
    assert node.describe_parameter('discrete_delay').read_only
    driver = ros.node(Driver(ros.context))
    executor = ros.executor(node, driver)
    for tick in range(1, 4):
        advance_clock(executor, driver, node, tick * 500_000_000)
    before = node.model.state
    for value, words in [([-2.0, 1.0], 'must be stable'), ([-0.5], 'must keep its length 2'),
                         ([-0.5, 0.1, 0.0], 'must keep its length 2')]:
        result = node.set_parameters([Parameter('discrete_denominator', value=value)])[0]
        assert not result.successful and words in result.reason, result.reason
    result = node.set_parameters([Parameter('a_m', value=-2.0)])[0]
    assert not result.successful and 'give the model one way' in result.reason
    result = node.set_parameters([Parameter('discrete_delay', value=2)])[0]
    assert not result.successful and 'read-only' in result.reason
    assert node.model.config.discrete_denominator == (-1.3205, 0.4966)
    assert node.set_parameters([Parameter('discrete_denominator',
                                          value=[-1.0, 0.3])])[0].successful
    assert node.model.config.discrete_denominator == (-1.0, 0.3)
    assert node.model.state.tolist() == before.tolist()


def test_a_continuous_model_does_not_become_the_discrete_one_at_runtime(ros):
    node = model_node(ros)
    result = node.set_parameters([Parameter('discrete_denominator', value=[-0.5])])[0]
    assert not result.successful and 'must keep its length 0' in result.reason, result.reason
    assert not node.model.config.discrete
