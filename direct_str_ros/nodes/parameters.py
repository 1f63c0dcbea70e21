"""
Parameters of the sampled-data nodes: descriptors, the shell's own settings and their rules.

Every node declares its parameters from its schema (:mod:`.parameter_schema`: each parameter
once, with its descriptor, what ``ros2 param describe`` shows) and validates them in one
place: the node's ``build_config`` builds the core's configuration objects from the proposed
values and raises
:class:`~direct_str_ros.core.validation.ParameterError` naming the broken rule. At start the
node stops with that message; at runtime the change is refused with it as the reason and the
node keeps its old values (:func:`watch_parameters`).

:func:`describe` (re-exported from :mod:`.parameter_schema`) builds a descriptor by hand, for
the nodes not yet declared from a schema.
"""

from dataclasses import dataclass
import math
import os
from pathlib import Path
from typing import Any, Callable, Sequence

from direct_str_ros.core.sample_period import (
    DEFAULT_INPUT_TIMEOUT, MAX_INPUT_TIMEOUT, MAX_RATE_HZ, MIN_RATE_HZ, period_ns,
    require_input_timeout, seconds)
from direct_str_ros.core.validation import (
    MAX_TIMER_PERIOD, ParameterError, require_between, require_finite)
from direct_str_ros.nodes.parameter_schema import describe, load_schema  # noqa: F401
from direct_str_ros.nodes.realtime import MAX_PRIORITY
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
import yaml


#: The shortest report period: a hundred /diagnostics messages a second is already a flood
#: (a period of 1e-12 s made a timer of 0 ns: 12,000 reports a second).
MIN_DIAGNOSTICS_PERIOD = 0.01

#: The shell's parameters (``nodes/schema/sampling.yaml``): section ``sampling`` for every
#: node, ``inputs`` for a node with inputs.
SAMPLING_SCHEMA = load_schema('sampling', {
    'MAX_RATE_HZ': MAX_RATE_HZ, 'MIN_RATE_HZ': MIN_RATE_HZ, 'MAX_PRIORITY': MAX_PRIORITY,
    'MAX_INPUT_TIMEOUT': MAX_INPUT_TIMEOUT, 'DEFAULT_INPUT_TIMEOUT': DEFAULT_INPUT_TIMEOUT,
    'MIN_DIAGNOSTICS_PERIOD': MIN_DIAGNOSTICS_PERIOD,
    'MAX_TIMER_PERIOD': MAX_TIMER_PERIOD})


def declare_sampling_parameters(node: Node, has_inputs: bool) -> None:
    """
    Declare the parameters every sampled-data node has (rate, lockstep, reports, timing).

    :param node: the node
    :param has_inputs: True if the node subscribes to inputs (then it has ``input_timeout``)
    """
    SAMPLING_SCHEMA.declare(node, ('sampling', 'inputs') if has_inputs else ('sampling',))


#: Parameters rclpy itself declares on every node.
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')
#: The prefix of rclpy's QoS override parameters (declared with each overridable endpoint).
QOS_OVERRIDE_PREFIX = 'qos_overrides.'


def declares(schema_names: Sequence[str], has_inputs: bool, name: str) -> bool:
    """
    Tell whether a sampled-data node with this schema declares a parameter, without a node.

    :param schema_names: the names of the node's own schema
    :param has_inputs: True if the node subscribes to inputs
    :param name: the parameter's name
    :return: True for its own, the sampling ones, rclpy's and QoS overrides
    """
    return name in schema_names or name in RCLPY_PARAMETERS or \
        name.startswith(QOS_OVERRIDE_PREFIX) or \
        name in SAMPLING_SCHEMA.names(('sampling', 'inputs') if has_inputs else ('sampling',))


@dataclass(frozen=True)
class SamplingSettings:
    """The validated values of the parameters :func:`declare_sampling_parameters` declares."""

    period_ns: int
    lockstep: bool
    diagnostics_period: float
    offset_ns: int
    timing_log: str
    #: seconds, infinite for a node without inputs
    input_timeout: float
    #: the instant the node counts from, node clock nanoseconds (0: its own start)
    start_ns: int = 0
    #: SCHED_FIFO priority (0: none), the CPU to pin to (-1: none), mlockall
    realtime_priority: int = 0
    cpu: int = -1
    lock_memory: bool = False

    @property
    def period(self) -> float:
        """Return the sample period, seconds."""
        return seconds(self.period_ns)


def sampling_settings(values: dict[str, Any], changed: dict[str, Any],
                      running_lockstep: bool = False) -> SamplingSettings:
    """
    Check the sampling parameters and return them; raise ParameterError naming a broken rule.

    :param values: every parameter's value as proposed (old values, then the changes)
    :param changed: the parameters being set now (at start: all of them)
    :param running_lockstep: True if the node already runs in lockstep (runtime changes)
    :return: the settings
    """
    step_ns = period_ns(values['rate_hz'])
    period = seconds(step_ns)
    diagnostics = require_between('diagnostics_period', values['diagnostics_period'],
                                  MIN_DIAGNOSTICS_PERIOD, MAX_TIMER_PERIOD,
                                  'a wall-clock timer: from a flood of reports to a day')
    offset = require_finite('tick_offset', values['tick_offset'])
    if not 0.0 <= offset < period:
        raise ParameterError('tick_offset', offset, f'must be in [0, {period:g}) s, one '
                             f"period at rate_hz = {values['rate_hz']:g}")
    if offset and values['lockstep']:
        raise ParameterError('tick_offset', offset, 'must be 0 in lockstep mode')
    log = values['timing_log']
    # (read-only, so checked when set: a directory gone since then does not refuse another
    # parameter's change)
    if log and 'timing_log' in changed and not Path(log).parent.is_dir():
        raise ParameterError('timing_log', log, 'its directory must exist')
    if values['lockstep'] and not values['use_sim_time']:
        raise ParameterError(
            'lockstep', True, 'requires use_sim_time:=true (the lockstep_clock drives time)')
    if running_lockstep and 'rate_hz' in changed:
        raise ParameterError(
            'rate_hz', changed['rate_hz'],
            'cannot change in lockstep mode (the lockstep_clock fixes the period)')
    if running_lockstep and 'use_sim_time' in changed:
        raise ParameterError(
            'use_sim_time', changed['use_sim_time'], 'cannot change in lockstep mode')
    start = require_finite('start_time', values['start_time'])
    if start < 0.0:
        raise ParameterError('start_time', start, 'must be >= 0 (0: the start of the node)')
    if start and values['lockstep']:
        raise ParameterError('start_time', start, 'must be 0 in lockstep mode (the lockstep '
                             'clock starts every node at t = 0)')
    priority = values['realtime_priority']
    if not 0 <= priority <= MAX_PRIORITY:
        raise ParameterError('realtime_priority', priority, f'must be in 0..{MAX_PRIORITY}')
    cpu = values['cpu']
    if cpu != -1 and 'cpu' in changed and cpu not in os.sched_getaffinity(0):
        raise ParameterError('cpu', cpu, 'must be -1 or one of the CPUs this process may use '
                             f'{sorted(os.sched_getaffinity(0))}')
    timeout = math.inf
    if 'input_timeout' in values:  # (the rule names the parameter being changed)
        timeout = require_input_timeout(
            values['input_timeout'], values['rate_hz'],
            rate_changed='rate_hz' in changed and 'input_timeout' not in changed)
    return SamplingSettings(step_ns, bool(values['lockstep']), diagnostics,
                            round(offset * 1e9), log, timeout, round(start * 1e9), priority,
                            cpu, bool(values['lock_memory']))


def parameter_values(node: Node) -> dict[str, Any]:
    """
    Return every declared parameter's current value, by name.

    :param node: the node
    :return: the values
    """
    return {name: parameter.value for name, parameter in node.get_parameters_by_prefix('').items()}


def watch_parameters(node: Node, check: Callable[[dict[str, Any], dict[str, Any]], None],
                     apply: Callable[[list[Parameter]], None]) -> None:
    """
    Refuse runtime changes that ``check`` rejects (with its reason); ``apply`` the others.

    :param node: the node
    :param check: called with ``(values as proposed, changes)``; raises ParameterError
    :param apply: called with the parameters after they were set
    """
    def validate(parameters: list[Parameter]) -> SetParametersResult:
        changed = {parameter.name: parameter.value for parameter in parameters}
        values = parameter_values(node)
        values.update(changed)
        try:
            check(values, changed)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    node.add_post_set_parameters_callback(apply)


def ros_arguments(words: Sequence[str]) -> list[str]:
    """
    Return the ROS arguments of a command line (after ``--ros-args``, up to ``--``).

    :param words: the command line's words
    :return: the ROS arguments, without the ``--ros-args`` and ``--`` markers
    """
    found, ros = [], False
    for word in words:
        if word in ('--ros-args', '--'):
            ros = word == '--ros-args'
        elif ros:
            found.append(word)
    return found


def command_line_parameters(words: Sequence[str], node: str) -> dict[str, tuple[str, bool]]:
    """
    Return the ``-p name:=value`` (``--param``) values of a command line's ROS arguments.

    :param words: the command line's words
    :param node: the node's name: ``-p other_node:name:=value`` is for another node
    :return: by parameter name, the value as given (text) and whether the ``-p`` named the
        node (``-p node:name:=value``); a later one replaces an earlier
    """
    values: dict[str, tuple[str, bool]] = {}
    arguments = iter(ros_arguments(words))
    for word in arguments:
        if word in ('-p', '--param'):
            target, _, value = next(arguments, '').partition(':=')
            prefix, _, name = target.rpartition(':')
            if name and (not prefix or prefix == node):
                values[name] = (value, bool(prefix))
    return values


def warn_overridden(node: Node, given: dict[str, tuple[str, bool]]) -> None:
    """
    Warn about each ``-p name:=value`` of the command line that is not in force.

    A ``--params-file`` given after ``-p`` overrides it (with a section for this node or
    ``/**``), silently; so does a file's section for this node when a ``/**`` section comes
    before it: rclpy applies the overrides by node name, in the order the names first
    appeared, and a plain ``-p`` joins the ``/**`` ones. A ``-p node:name:=`` given after the
    file is in force in every case for a node in the root namespace; rcl takes that node
    name as a base name only (it refuses ``-p /ns/node:...``) and matches it against the fully
    qualified name, so no ``-p`` can name a node in a namespace: there the advice is the
    file's own section for the node, or a later file.

    :param node: the node, its parameters declared
    :param given: what :func:`command_line_parameters` returns
    """
    root = node.get_namespace() == '/'
    where = node.get_fully_qualified_name()
    for name, (text, named) in given.items():
        if not text or not node.has_parameter(name):
            continue
        try:
            wanted = yaml.safe_load(text)
        except yaml.YAMLError:
            continue
        value = node.get_parameter(name).value
        if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
            value = list(value)
        if value == wanted:
            continue
        in_a_file = (f'{name} = {value!r} is in force, from a --params-file (one after the '
                     "-p, or one with this node's section after a /** section, which outranks "
                     'a plain -p)')
        in_the_file = (f"set {name} in a --params-file's section for {where} (one given "
                       'after the others)')
        if named and not root:
            said = (f'-p {node.get_name()}:{name}:={text} is not in force: rcl gives a -p that '
                    f'names its node to that node in the root namespace only, and this one is '
                    f'{where}; {name} = {value!r} is in force; {in_the_file}')
        elif root:
            said = (f'-p {name}:={text} is not in force: {in_a_file}; give '
                    f'-p {node.get_name()}:{name}:={text} after --params-file')
        else:
            said = (f'-p {name}:={text} is not in force: {in_a_file}; no -p can name a node '
                    f'in a namespace: {in_the_file}')
        node.get_logger().warning(said)
