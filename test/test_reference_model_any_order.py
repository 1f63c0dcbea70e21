"""
The reference model of any order: exact against scipy, its rules at start and at runtime.

The oracle is scipy's zero-order-hold discretization (``scipy.signal.cont2discrete``) run as
a plain recursion written here: the difference equation of the discretized transfer function
from rest, and the state recursion of an observer canonical form built here by hand for a
model that starts away from rest.
"""

import math
import re
import warnings

from direct_str_ros.core.discretization import zoh_step
from direct_str_ros.core.exact_steps import empty_table, KEPT_STEPS
from direct_str_ros.core.reference_model import (
    initial_state, model_step, model_steps, ReferenceModel, ReferenceModelConfig)
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.reference_model_node import ReferenceModelNode
from helpers import advance_clock, Driver, observer_form, sim_params, spin_until
import numpy as np
import pytest
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
import scipy.signal

#: (numerator, denominator) of stable models of order 2 and 3, relative degrees 1 to 3.
MODELS = [
    ((0.0, 4.0), (2.8, 4.0)),                 # 4 / (s^2 + 2.8 s + 4), unit DC gain
    ((1.0, 4.0), (1.2, 9.0)),                 # lightly damped, a zero
    ((0.5, 2.0, 6.0), (4.0, 6.0, 6.0)),       # relative degree 1
    ((0.0, 0.0, 6.0), (6.0, 11.0, 6.0)),      # 6 / ((s + 1)(s + 2)(s + 3))
]


def config_of(numerator, denominator, initial_output=0.0):
    return ReferenceModelConfig(order=len(denominator), numerator=numerator,
                                denominator=denominator, initial_output=initial_output)


def difference_equation(numerator, denominator, h, commands):
    """Return y_k of the ZOH discretization from rest, ``commands[j]`` held over step j+1."""
    with warnings.catch_warnings():
        # the discretized numerator's leading coefficient is zero, to rounding
        warnings.simplefilter('ignore', scipy.signal.BadCoefficients)
        num, den, _ = scipy.signal.cont2discrete(((0.0,) + tuple(numerator),
                                                  (1.0,) + tuple(denominator)), h, method='zoh')
    num, n = np.ravel(num), len(denominator)
    y = [0.0] * (len(commands) + 1)
    for k in range(1, len(commands) + 1):
        value = 0.0
        for i in range(1, n + 1):
            if k - i >= 0:
                value -= den[i] * y[k - i]
        for i in range(n + 1):
            if 0 <= k - i < len(commands):
                value += num[i] * commands[k - i]
        y[k] = value
    return y[1:]


class StateRecursion:
    """The oracle from any initial state: x+ = Phi x + Gamma r with scipy's Phi, Gamma."""

    def __init__(self, numerator, denominator, initial_output):
        self.system = observer_form(numerator, denominator)
        self.x = np.zeros(len(denominator))
        self.x[0] = initial_output
        self.steps = {}

    def advance(self, r, h):
        if h not in self.steps:
            phi, gamma, *_ = scipy.signal.cont2discrete(self.system, h, method='zoh')
            self.steps[h] = phi, np.ravel(gamma)
        phi, gamma = self.steps[h]
        self.x = phi @ self.x + gamma * r
        return float(self.x[0])


def commands(count, seed=1):
    return np.random.default_rng(seed).normal(size=count).tolist()


@pytest.mark.parametrize('numerator, denominator', MODELS)
def test_model_from_rest_equals_the_zoh_difference_equation(numerator, denominator):
    r = commands(2000)
    expected = difference_equation(numerator, denominator, 0.05, r)
    model = ReferenceModel(config_of(numerator, denominator))
    got = [model.advance(value, 0.05) for value in r]
    assert np.max(np.abs(np.array(got) - expected)) <= 1e-12


@pytest.mark.parametrize('numerator, denominator', MODELS)
def test_model_away_from_rest_with_varying_steps_equals_the_state_recursion(
        numerator, denominator):
    # More distinct step lengths than the model keeps: its table starts anew on the way.
    lengths = [0.01 + 1e-4 * (k % (2 * KEPT_STEPS + 3)) for k in range(3000)]
    r = commands(len(lengths), seed=2)
    oracle = StateRecursion(numerator, denominator, 0.7)
    model = ReferenceModel(config_of(numerator, denominator, initial_output=0.7))
    assert model.output == 0.7
    for value, h in zip(r, lengths):
        expected = oracle.advance(value, h)
        assert model.advance(value, h) == pytest.approx(expected, abs=1e-12)
    assert model.state == pytest.approx(oracle.x, abs=1e-12)


@pytest.mark.parametrize('numerator, denominator', [MODELS[0], MODELS[3]])
def test_unit_gain_models_settle_to_the_command(numerator, denominator):
    model = ReferenceModel(config_of(numerator, denominator))
    assert model.config.transfer_function().dc_gain() == 1.0
    for _ in range(3000):
        y_m = model.advance(1.0, 0.01)
    assert y_m == pytest.approx(1.0, abs=1e-12)


def test_first_order_transfer_function_form_is_bit_identical_to_a_m_b_m():
    shorthand = ReferenceModelConfig(a_m=-3.0, b_m=2.0, initial_output=0.4)
    transfer = ReferenceModelConfig(numerator=(2.0,), denominator=(3.0,), initial_output=0.4)
    assert transfer.first_order() == shorthand.first_order() == (-3.0, 2.0)
    assert model_steps(transfer) is None and model_steps(shorthand) is None
    first, second = ReferenceModel(shorthand), ReferenceModel(transfer)
    y_m, state, table = 0.4, initial_state(transfer), empty_table(0)
    for k, (value, h) in enumerate(zip(commands(500, seed=3), [0.01, 0.0173, 0.002] * 200)):
        y_m = zoh_step(-3.0, 2.0, y_m, value, h)  # the first-order model as it always was
        a_m, b_m = transfer.first_order()
        assert model_step(a_m, b_m, table, np.zeros(0), state, value, h) == y_m, k
        assert first.advance(value, h) == y_m, k
        assert second.advance(value, h) == y_m, k


@pytest.mark.parametrize('denominator, shown', [
    ((-1.0, 4.0), r'poles 0\.5\+1\.93649j, 0\.5-1\.93649j are not'),
    ((0.0, 4.0), r'poles -?0\+2j, -?0-2j are not'),   # on the imaginary axis: not stable
    ((1.0, -2.0), r'poles 1 are not'),
])
def test_unstable_denominator_is_refused_with_its_poles(denominator, shown):
    with pytest.raises(ParameterError) as caught:
        ReferenceModelConfig(order=2, numerator=(0.0, 4.0), denominator=denominator)
    assert caught.value.name == 'denominator'
    assert caught.value.rule.startswith('must be stable: ')
    assert re.search(shown, caught.value.rule)


def test_stability_is_the_poles_not_the_signs_of_the_coefficients():
    # s^3 + s^2 + s + 6: every coefficient positive, two poles in the right half plane
    with pytest.raises(ParameterError, match='must be stable'):
        ReferenceModelConfig(order=3, numerator=(0.0, 0.0, 6.0), denominator=(1.0, 1.0, 6.0))


def test_both_forms_given_is_refused_with_the_reason():
    with pytest.raises(ParameterError) as caught:
        ReferenceModelConfig(a_m=-2.0, numerator=(3.0,), denominator=(3.0,))
    assert caught.value.name == 'a_m' and 'both forms were given' in caught.value.rule
    with pytest.raises(ParameterError) as caught:
        ReferenceModelConfig(b_m=2.0, order=2, numerator=(0.0, 4.0), denominator=(2.8, 4.0))
    assert caught.value.name == 'b_m' and 'both forms were given' in caught.value.rule


# ---- the node --------------------------------------------------------------------------

ORDER_2 = {'order': 2, 'numerator': [0.0, 4.0], 'denominator': [2.8, 4.0]}


def model_node(ros, **values):
    return ros.node(ReferenceModelNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, **values)))


def test_node_steps_an_order_2_model_exactly(ros):
    node = model_node(ros, input_timeout=5.0, initial_output=0.3, **ORDER_2)
    driver = ros.node(Driver(ros.context, publish_to=('reference',),
                             listen_to=('model_output',)))
    executor = ros.executor(node, driver)
    spin_until(executor, lambda: driver.pubs['reference'].get_subscription_count() > 0 and
               driver.count_publishers('model_output') > 0, what='topics to match')
    periods = []
    update = node.update
    node.update = lambda time, period, inputs: (periods.append(period),
                                                update(time, period, inputs))[1]
    driver.publish('reference', 1.0)
    spin_until(executor, lambda: node.inputs[0].value == 1.0, what='the reference')
    for tick in range(1, 31):
        advance_clock(executor, driver, node, tick * 10_000_000)
    spin_until(executor, lambda: len(driver.received['model_output']) >= 30, what='outputs')
    oracle = StateRecursion(ORDER_2['numerator'], ORDER_2['denominator'], 0.3)
    expected = [oracle.advance(1.0, h) for h in periods]
    assert len(periods) == 30 and sum(periods) > 0.2
    assert driver.received['model_output'] == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize('values, message', [
    ({'order': 2, 'numerator': [0.0, 4.0], 'denominator': [-1.0, 4.0]},
     "'denominator' = [-1.0, 4.0] is invalid: must be stable: poles"),
    ({'numerator': [2.0], 'a_m': -2.0}, "'a_m' = -2.0 is invalid: must keep its default"),
    ({'order': 2}, "'order' = 2 is invalid: needs the transfer-function form"),
    ({'order': 3, 'numerator': [0.0, 4.0], 'denominator': [2.8, 4.0]},
     "'numerator' = [0.0, 4.0] is invalid: must have order = 3 coefficients"),
    ({'order': 0}, 'order'),
])
def test_invalid_model_at_start_stops_the_node_with_the_rule(ros, values, message):
    with pytest.raises((ParameterError, ParameterException)) as caught:
        model_node(ros, **values)
    assert message in str(caught.value)


def test_unstable_change_at_runtime_is_refused_and_the_model_goes_on(ros):
    node = model_node(ros, **ORDER_2)
    driver = ros.node(Driver(ros.context))
    executor = ros.executor(node, driver)
    client = AsyncParameterClient(driver, 'reference_model')
    spin_until(executor, client.services_are_ready, what='parameter services')
    for tick in range(1, 4):
        advance_clock(executor, driver, node, tick * 10_000_000)
    before = node.model.state
    for denominator in ([-1.0, 4.0], [0.0, 4.0]):
        future = client.set_parameters([Parameter('denominator', value=denominator)])
        spin_until(executor, future.done, what='set_parameters response')
        result = future.result().results[0]
        assert not result.successful
        assert f"'denominator' = {denominator} is invalid: must be stable" in result.reason
    assert list(node.get_parameter('denominator').value) == [2.8, 4.0]
    assert node.model.config.denominator == (2.8, 4.0)
    assert node.model.state.tolist() == before.tolist()
    # order is fixed at start; a stable change is taken with the state kept
    result = node.set_parameters([Parameter('order', value=3)])[0]
    assert not result.successful and 'read-only' in result.reason
    assert node.set_parameters([Parameter('denominator', value=[3.0, 4.0])])[0].successful
    assert node.model.config.denominator == (3.0, 4.0)
    assert node.model.state.tolist() == before.tolist()
    for tick in range(4, 7):
        advance_clock(executor, driver, node, tick * 10_000_000)
    assert node.ticks == 6 and math.isfinite(node.model.output)


def test_both_forms_at_runtime_are_refused_with_the_reason(ros):
    node = model_node(ros, a_m=-2.0, b_m=2.0)
    result = node.set_parameters([Parameter('numerator', value=[3.0])])[0]
    assert not result.successful
    assert "'a_m' = -2.0 is invalid" in result.reason and 'both forms' in result.reason
    assert node.model.config.first_order() == (-2.0, 2.0)
