"""
Parameters: declared with descriptors, refused at start and at runtime with the rule.

Runtime changes go through the node's set_parameters service with rclpy's parameter
client, exactly the path ``ros2 param set`` takes.
"""

from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.nodes.plant_node import PlantNode
from direct_str_ros.nodes.reference_generator_node import ReferenceGeneratorNode
from direct_str_ros.nodes.reference_model_node import ReferenceModelNode
from helpers import advance_clock, Driver, sim_params, spin_until
import pytest
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

BAD_AT_START = [
    (ControllerNode, {'sign_b': -1, 'gain_store': '/nonexistent/dir/g.json'},
     "'gain_store' = '/nonexistent/dir/g.json' is invalid: its directory must exist"),
    (ControllerNode, {'control_max': float('nan')}, "'control_max' = nan is invalid"),
    (PlantNode, {'schedule_times': [0.0, 1.0, 2.0]}, 'must have as many entries'),
    (ReferenceModelNode, {'a_m': 0.0}, "'a_m' = 0.0 is invalid: must be < 0"),
    (ReferenceModelNode, {'a_m': 2.0}, "'a_m' = 2.0 is invalid: must be < 0"),
    (ControllerNode, {'gamma_y': 0.0}, "'gamma_y' = 0.0 is invalid: must be > 0"),
    (ControllerNode, {'gamma_r': -1.5}, "'gamma_r' = -1.5 is invalid: must be > 0"),
    (ControllerNode, {'sign_b': 0}, 'sign_b'),
    (ControllerNode, {'sign_b': 3}, 'sign_b'),
    (ControllerNode, {'input_timeout': 0.01}, "'input_timeout' = 0.01 is invalid"),
    (PlantNode, {'schedule_b': [1.2, 0.0]}, "'schedule_b' = [1.2, 0.0] is invalid"),
    (PlantNode, {'schedule_a': [-0.6]}, "'schedule_a' = [-0.6] is invalid: must have as many"),
    (PlantNode, {'schedule_times': [0.0, 30.0, 20.0], 'schedule_a': [1.0, 1.0, 1.0],
                 'schedule_b': [1.0, 1.0, 1.0]}, 'must be strictly increasing'),
    (PlantNode, {'rate_hz': -5.0}, 'rate_hz'),
    (PlantNode, {'rate_hz': 0.0}, 'rate_hz out of range Min: 1e-06, Max: 100000.0, value: 0.0'),
    (ReferenceGeneratorNode, {'waveform': 'triangle'}, "'waveform' = 'triangle' is invalid"),
    (ReferenceGeneratorNode, {'lockstep': True}, "'lockstep' = True is invalid: requires"),
    # timers rclpy refuses (1e10 s: a TypeError) or that flood (1e-12 s: a timer of 0 ns),
    # refused by the descriptor's range (rclpy's words)
    (PlantNode, {'diagnostics_period': 1e10},
     'diagnostics_period out of range Min: 0.01, Max: 86400.0, value: 10000000000.0'),
    (PlantNode, {'diagnostics_period': 1e-12}, 'diagnostics_period out of range Min: 0.01'),
    (ControllerNode, {'gain_store': '/tmp/g.json', 'gain_store_period': 1e-12},
     'gain_store_period out of range Min: 0.01, Max: 86400.0, value: 1e-12'),
    (ControllerNode, {'gain_store': '/tmp/g.json', 'gain_store_period': 1e10},
     'gain_store_period out of range Min: 0.01, Max: 86400.0'),
]


@pytest.mark.parametrize('node_class, values, message', BAD_AT_START)
def test_invalid_value_at_start_stops_the_node_with_the_rule(ros, node_class, values, message):
    overrides = [Parameter(name, value=value) for name, value in values.items()]
    with pytest.raises((ParameterError, ParameterException)) as caught:
        ros.node(node_class(context=ros.context, parameter_overrides=overrides))
    assert message in str(caught.value)


@pytest.mark.parametrize('node_class, values, message', BAD_AT_START + [
    (ControllerNode, {'gamma_y': 'fast'}, 'gamma_y')])  # a wrong type, refused by rclpy
def test_a_node_refused_at_start_is_destroyed_at_once(ros, node_class, values, message):
    # not left to the garbage collector, which may finalize it after its context is shut
    # down (a hang inside DDS seen in CI): the half-built node in the traceback is gone,
    # whether its __init__ failed in the shell (a rule) or at rclpy's declaration of a
    # parameter (a descriptor's range, before the shell had built what its destroy_node
    # tears down; those were left alive, each with its DDS participant, until 2026-12-17)
    import traceback

    from rclpy.exceptions import InvalidHandle
    from rclpy.node import Node
    overrides = [Parameter(name, value=value) for name, value in values.items()]
    with pytest.raises((ParameterError, ParameterException)) as caught:
        node_class(context=ros.context, parameter_overrides=overrides)
    (node,) = {id(frame.f_locals['self']): frame.f_locals['self'] for frame, _ in
               traceback.walk_tb(caught.tb) if isinstance(frame.f_locals.get('self'), Node)
               }.values()
    with pytest.raises(InvalidHandle):
        node.get_name()


def test_wrong_type_at_start_is_refused(ros):
    with pytest.raises(ParameterException, match='gamma_y'):
        ros.node(ControllerNode(context=ros.context,
                                parameter_overrides=[Parameter('gamma_y', value='fast')]))


def set_remote(executor, client, **values):
    future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    spin_until(executor, future.done, what='set_parameters response')
    return future.result().results[0]


def get_remote(executor, client, name):
    future = client.get_parameters([name])
    spin_until(executor, future.done, what='get_parameters response')
    value = parameter_value_to_python(future.result().values[0])
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') \
        else value


RUNTIME = [
    (ReferenceModelNode, 'reference_model', {'a_m': 0.5}, 'a_m', -1.5, 'must be < 0'),
    (ControllerNode, 'controller', {'gamma_y': -1.0}, 'gamma_y', 1.5, 'must be > 0'),
    (ControllerNode, 'controller', {'sign_b': -1}, 'sign_b', 1, 'read-only'),
    (ControllerNode, 'controller', {'input_timeout': 1.0e12}, 'input_timeout', 0.5,
     'must be <= 10 s'),
    (ControllerNode, 'controller', {'rate_hz': 1.0e-6}, 'rate_hz', 100.0,
     "'rate_hz' = 1e-06 is invalid: input_timeout must be longer than two sample periods"),
    (ControllerNode, 'controller', {'control_max': -float('inf')}, 'control_max',
     float('inf'), "'control_max' = -inf is invalid: must be > -inf"),
    (ControllerNode, 'controller', {'control_min': 0.5}, 'control_min', -float('inf'),
     "'safe_control' = 0.0 is invalid: must lie within"),
    (ControllerNode, 'controller', {'leakage': 'strong'}, 'leakage', 'none', 'must be one of'),
    (ControllerNode, 'controller', {'gain_y_min': 1.0}, 'gain_y_min', -float('inf'),
     "'initial_gain_y' = 0.0 is invalid: must lie within"),
    (ControllerNode, 'controller', {'excitation_window': 0.0}, 'excitation_window', 5.0,
     'must be > 0'),
    (ControllerNode, 'controller', {'magnitude_limit': float('nan')}, 'magnitude_limit', 1e6,
     'must be finite'),
    (ControllerNode, 'controller', {'magnitude_limit': 1e300}, 'magnitude_limit', 1e6,
     'must be <= 1e+12'),
    (ControllerNode, 'controller', {'gain_store': '/tmp/x.json'}, 'gain_store', '',
     'read-only'),
    (PlantNode, 'plant', {'schedule_b': [1.2, 0.0]}, 'schedule_b', [1.2, 0.8], 'nonzero'),
    (PlantNode, 'plant', {'input_timeout': 0.01}, 'input_timeout', 0.5,
     'must be longer than two sample periods'),
    (ReferenceGeneratorNode, 'reference_generator', {'waveform': 'saw'}, 'waveform', 'sine',
     'must be one of'),
    (ReferenceModelNode, 'reference_model', {'rate_hz': -1.0}, 'rate_hz', 100.0, 'rate_hz'),
    (PlantNode, 'plant', {'initial_output': 3.0}, 'initial_output', 0.0, 'read-only'),
]


def remote(ros, node_class, name):
    """Return a running node, an executor, a driver and a parameter client for the node."""
    node = ros.node(node_class(context=ros.context,
                               parameter_overrides=sim_params(rate_hz=100.0)))
    driver = ros.node(Driver(ros.context))
    executor = ros.executor(node, driver)
    client = AsyncParameterClient(driver, name)
    spin_until(executor, lambda: client.services_are_ready(), what='parameter services')
    return node, executor, driver, client


@pytest.mark.parametrize('node_class, name, change, check, kept, reason', RUNTIME)
def test_invalid_value_at_runtime_is_refused_and_the_node_keeps_running(
        ros, node_class, name, change, check, kept, reason):
    node, executor, driver, client = remote(ros, node_class, name)
    result = set_remote(executor, client, **change)
    assert not result.successful
    assert reason in result.reason
    assert get_remote(executor, client, check) == kept
    for tick in range(1, 4):
        advance_clock(executor, driver, node, tick * 10_000_000)
    assert node.ticks == 3


def test_valid_runtime_change_takes_effect(ros):
    node, executor, driver, client = remote(ros, ControllerNode, 'controller')
    assert set_remote(executor, client, gamma_y=3.0, leakage='sigma',
                      leakage_gain=0.01).successful
    assert node.law_config.gamma_y == 3.0
    assert (node.law_config.leakage, node.law_config.leakage_gain) == ('sigma', 0.01)
    assert set_remote(executor, client, rate_hz=200.0).successful
    assert node.period == 0.005


def test_rate_cannot_change_in_lockstep(ros):
    node = ros.node(PlantNode(context=ros.context,
                              parameter_overrides=sim_params(rate_hz=100.0, lockstep=True)))
    result = node.set_parameters([Parameter('rate_hz', value=200.0)])[0]
    assert not result.successful
    assert 'cannot change in lockstep mode' in result.reason


def test_every_parameter_has_a_description(ros):
    for node_class in (PlantNode, ReferenceGeneratorNode, ReferenceModelNode, ControllerNode):
        node = ros.node(node_class(context=ros.context))
        for name in node.get_parameters_by_prefix(''):
            if name in ('use_sim_time', 'start_type_description_service'):
                continue
            assert node.describe_parameter(name).description, (node.get_name(), name)
