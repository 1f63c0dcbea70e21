"""
``run_scenario``: a whole scenario on the real nodes, in one process, on simulated time.

The four nodes and the lockstep clock share one executor; the clock records every sample of
the data topics and of the controller's gains as it gates time on them, so nothing recorded
can be lost. The run is deterministic and as fast as the machine allows. Results: a CSV with
the lesson's columns, the lesson's four-panel figure, a JSON summary, and on stdout the RMS
tracking error and the final gains beside the ideal gains of each plant interval (computed
here from the plant's configuration, for interpretation only).

Exit codes: 0 (a diverged run included), 1 if the run failed (it stalled, or another node
published on its topics or on ``/clock``: the rows computed so far are kept as
``results.csv.partial`` and the error line says so), 2 for a bad configuration (refused
before the run), 3 if a result could not be written (a full disk: the error line names the
file, a partial CSV is removed), 130 if interrupted.
"""

import argparse
import contextlib
from dataclasses import dataclass, fields
import functools
import json
import math
import os
from pathlib import Path
import shutil
import sys
import time
from typing import Any, Callable, Collection, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from direct_str_ros.core.matching import ideal_gains
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.core.reference_model import ReferenceModelConfig
from direct_str_ros.core.sample_period import (
    MAX_DURATION, MAX_RATE_HZ, MIN_RATE_HZ, period_ns, seconds)
from direct_str_ros.core.validation import ParameterError, require_positive
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.nodes.estimate_message import estimate_message
from direct_str_ros.nodes.executors import (
    close_all, create_executor, DEFAULT_EXECUTOR, EXECUTORS, handle_interrupts, quiet_interrupts,
    spin)
from direct_str_ros.nodes.in_process import deliver_in_process, local_publishers
from direct_str_ros.nodes.lockstep_clock_node import DEFAULT_SYNC_TOPICS, last_tick, LockstepClock
from direct_str_ros.nodes.parameters import ros_arguments
from direct_str_ros.nodes.plant_node import PlantNode
from direct_str_ros.nodes.reference_generator_node import ReferenceGeneratorNode
from direct_str_ros.nodes.reference_model_node import ReferenceModelNode
from direct_str_ros.offline.results_file import (
    law_columns, PARAMETERS_TOPIC, ResultsStream, row_topics, RowAssembler)
from direct_str_ros.offline.sampled_loop import (
    NODE_CONFIGS, offline_parameters, scenario_columns, scenario_from_parameters)
from direct_str_ros.tools.bag import BagError, BagRecorder, BagWriteError, check_bag_directory
from direct_str_ros.tools.command_line import real, whole
from direct_str_ros.tools.domain import NoFreeDomain, take_free_domain
from direct_str_ros.tools.output_files import directory_problem, output_taken, write_atomically
from direct_str_ros.tools.params_file import (
    check_parameter_file, node_parameters, ParametersFileError, WILDCARD)
from direct_str_ros.tools.results import plot
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

#: The scenario's nodes by name, in the order they are created.
NODES = {
    'reference_generator': ReferenceGeneratorNode,
    'reference_model': ReferenceModelNode,
    'plant': PlantNode,
    'controller': ControllerNode,
}
CLOCK = 'lockstep_clock'

#: A long run reports its progress at least this often, wall seconds.
PROGRESS_SECONDS = 10.0
#: Besides the rows' topics, what a bag of the run holds (made sync topics, so none is lost).
RECORDED_TOPICS = ('controller/tracking_error', 'controller/excitation', 'controller/saturation')
#: And with the self-tuner (its estimate is a row topic already).
STR_RECORDED_TOPICS = ('controller/prediction_error',)

DEFAULT_RATE_HZ = 500.0
#: The figure's title, by the controller's law.
TITLES = {'mrac': ('Direct adaptive control', 'no estimates of a or b'),
          'direct_str': ('Direct self-tuning regulator', 'R, S, T estimated, no plant model')}
DEFAULT_DURATION = 40.0
DEFAULT_RMS_FROM = 25.0


class ScenarioError(RuntimeError):
    """The scenario cannot run as configured."""


class ScenarioStalled(ScenarioError):
    """The run started, then failed: it stalled, or another node published on its topics."""


#: The exit code when the run failed (stalled, an intruder); its rows are kept as partial.
FAILED = 1
#: The exit code when a result could not be written (a full disk).
WRITE_FAILED = 3


@dataclass
class ScenarioRun:
    """A finished run."""

    #: one array per name in :data:`~direct_str_ros.offline.sampled_loop.COLUMNS` (None if
    #: the rows went to a sink)
    columns: Optional[dict[str, np.ndarray]]
    #: every node's parameter values as the run used them
    parameters: dict[str, dict[str, Any]]
    #: wall-clock seconds the lockstep loop took
    wall_seconds: float


def scenario_rate(table: dict[str, dict[str, Any]], rate_hz: Optional[float]) -> float:
    """
    Return the one sample rate of a lockstep run: explicit, else the nodes', else 500 Hz.

    :param table: the parameters each node is given (see :func:`read_loops`)
    :param rate_hz: the rate given on the command line, or None
    :return: the rate, Hz
    :raises ScenarioError: if the nodes are given different rates, or a rate is not a number
    """
    if rate_hz is not None:
        return float(rate_hz)
    rates = {}
    for name in (*NODES, CLOCK):
        if 'rate_hz' in table.get(name, {}):
            try:
                rates[name] = require_positive('rate_hz', table[name]['rate_hz'])
                period_ns(rates[name])  # its bounds
            except ParameterError as error:
                raise ScenarioError(f"node '{name}': {error}") from None
    if len(set(rates.values())) > 1:
        raise ScenarioError(
            f'rate_hz differs between nodes ({rates}): a lockstep run needs one rate; '
            'set it once under /** or pass --rate')
    return next(iter(rates.values())) if rates else DEFAULT_RATE_HZ


#: What :func:`read_loops` returns: each loop's parameters, the clock's, the /** names.
Loops = tuple[dict[str, dict[str, dict[str, Any]]], dict[str, Any], set[str]]


def read_loops(paths: Sequence[Path]) -> Loops:
    """
    Read the loops parameter files describe: one per namespace of their node sections.

    Sections like ``/loop_1/controller:`` put a loop in ``/loop_1``; ``/**`` and
    ``/**/controller`` apply to every loop; without namespaced sections there is one loop
    in the root namespace. What each node gets is what rcl gives it, as for ``ros2 run``.

    :param paths: the parameter files; a later one overrides an earlier one
    :return: ``(parameters by node name, by loop namespace; the clock's parameters; the names
        set under /**)``
    :raises ParametersFileError: if a file is not a ROS 2 parameter file
    :raises ScenarioError: naming a section that is for no node of the loops
    """
    shared: set[str] = set()
    namespaces: set[str] = set()
    root_sections: list[str] = []
    for path in paths:
        sections = check_parameter_file(path)
        for key in sections:
            *namespace, name = key.rstrip('/').split('/')
            parts = [part for part in namespace if part]
            if name == '**' and not parts:
                continue
            if name == CLOCK and not parts:
                continue
            if name in NODES and all(part in ('*', '**') for part in parts):
                if not parts:
                    root_sections.append(key)
                continue
            if name in NODES and not any(part in ('*', '**') for part in parts):
                namespaces.add('/' + '/'.join(parts))
                continue
            raise ScenarioError(
                f"{path}: section '{key}' is for no node of the scenario; its nodes are "
                f'{sorted(NODES)} (a loop per namespace, e.g. /loop_1/plant), {CLOCK} and '
                f'{WILDCARD} for all of them')
        shared |= set(sections.get(WILDCARD, {}))
    if namespaces and root_sections:
        raise ScenarioError(
            f'sections {root_sections} are for nodes in the root namespace, but the loops run '
            f'in {sorted(namespaces)}: write /**/<node> for all loops')
    loops = {namespace: node_parameters(list(paths), sorted(NODES), namespace)
             for namespace in sorted(namespaces or {'/'})}
    clock = node_parameters(list(paths), [CLOCK])[CLOCK]
    return loops, clock, shared


def run_nodes(table: dict[str, dict[str, Any]], duration: float, rate_hz: float,
              progress: Optional[Callable[[float, float, float], None]] = None,
              stall_timeout: float = 30.0,
              node_order: Sequence[str] = tuple(NODES),
              executor: str = DEFAULT_EXECUTOR, handle_signals: bool = False,
              shared: Collection[str] = (), sink: Optional[Callable[[tuple], None]] = None,
              domain_id: Optional[int] = None,
              recorder: Optional[BagRecorder] = None) -> ScenarioRun:
    """
    Run the four nodes and the lockstep clock in one executor and record the run.

    :param table: parameters per node name, the clock's included (see
        :func:`read_loops`; may be empty)
    :param duration: simulated seconds to run
    :param rate_hz: the sample rate of every node and of the clock
    :param progress: called with ``(simulated time, duration, wall seconds)`` every 2% of the
        run or 10 wall seconds, whichever comes first
    :param stall_timeout: wall seconds without a completed tick before the run is given up
    :param node_order: the order in which the nodes are created and added to the executor
        (the result does not depend on it)
    :param executor: the rclpy executor, one of
        :data:`~direct_str_ros.nodes.executors.EXECUTORS` (the result does not depend on it)
    :param handle_signals: install rclpy's SIGINT/SIGTERM handlers (for a process's main)
    :param shared: parameters given to every node (under ``/**``): a node that does not have
        one ignores it, but one that no node has is an error
    :param sink: called with each row (in the run's column order) as the run makes it; None
        keeps the rows and returns them as columns
    :param domain_id: the ROS domain to run in (None: ``ROS_DOMAIN_ID``)
    :param recorder: also write every data topic, ``/clock`` and ``/diagnostics`` to a bag
    :return: the recorded run (``columns`` is None with a ``sink``)
    :raises ScenarioError: on a bad configuration
    :raises ScenarioStalled: if the run stalls, another node publishes on its topics or on
        /clock, or a ``sink`` raises OSError (it cannot write)
    :raises KeyboardInterrupt: if interrupted (with ``handle_signals``)
    """
    clock_table = {CLOCK: table[CLOCK]} if CLOCK in table else {}
    loop = {name: values for name, values in table.items() if name != CLOCK}
    return run_loops({'/': loop}, duration, rate_hz, progress, stall_timeout, node_order,
                     executor, handle_signals, shared,
                     None if sink is None else {'/': sink}, domain_id, recorder,
                     clock_table.get(CLOCK, {}))['/']


def run_loops(loops: dict[str, dict[str, dict[str, Any]]], duration: float, rate_hz: float,
              progress: Optional[Callable[[float, float, float], None]] = None,
              stall_timeout: float = 30.0,
              node_order: Sequence[str] = tuple(NODES),
              executor: str = DEFAULT_EXECUTOR, handle_signals: bool = False,
              shared: Collection[str] = (),
              sinks: Optional[dict[str, Callable[[tuple], None]]] = None,
              domain_id: Optional[int] = None, recorder: Optional[BagRecorder] = None,
              clock_parameters: Optional[dict[str, Any]] = None) -> dict[str, ScenarioRun]:
    """
    Run several complete loops, each in its namespace, with one lockstep clock.

    Every loop's four nodes and the clock share one executor; the loops do not see each
    other's topics (they are relative), and one loop's results are those it would have run
    alone, bit for bit (tested).

    :param loops: the parameters of each loop's nodes by namespace (``'/'``, ``'/loop_1'``)
    :param clock_parameters: the lockstep clock's parameters (see :func:`run_nodes` for the
        others, which apply per loop)
    :return: each loop's run, by namespace
    """
    if sorted(node_order) != sorted(NODES):
        raise ValueError(f'node_order must order exactly the nodes {list(NODES)}')
    for namespace, table in loops.items():
        unknown_nodes = sorted(set(table) - set(NODES))
        if unknown_nodes:
            raise ScenarioError(f'parameters for unknown nodes {unknown_nodes}; '
                                f'known: {sorted({*NODES, CLOCK})}')
    step_ns = period_ns(rate_hz)
    prefixes = {namespace: namespace.strip('/') + '/' if namespace != '/' else ''
                for namespace in loops}
    rows: dict[str, list[tuple]] = {namespace: [] for namespace in loops}
    columns_of = {namespace: table_columns(table, duration, rate_hz)
                  for namespace, table in loops.items()}
    assemblers = {namespace: RowAssembler(step_ns, rows[namespace].append if sinks is None
                                          else sinks[namespace], columns_of[namespace])
                  for namespace in loops}
    row_topics_of = {namespace: frozenset(row_topics(columns))
                     for namespace, columns in columns_of.items()}

    bag_failures: list[BagWriteError] = []

    # each sync topic's rows: (a loop's assembler's offer, the topic in the loop), found once
    routes: dict[str, list[tuple[Callable[[str, int, Any], None], str]]] = {}

    def route(topic: str) -> list[tuple[Callable[[str, int, Any], None], str]]:
        found = routes[topic] = [
            (assemblers[namespace].offer, topic[len(prefix):])
            for namespace, prefix in prefixes.items()
            if topic.startswith(prefix) and topic[len(prefix):] in row_topics_of[namespace]]
        return found

    def on_sample(topic: str, index: int, value: float) -> None:
        targets = routes.get(topic)
        for offer, name in route(topic) if targets is None else targets:
            try:
                offer(name, index, value)
            except OSError as error:  # the sink cannot write its rows (a full disk)
                clock.abort(f'cannot write the results: {error}')
                return
        if recorder is not None and not bag_failures:
            stamp_ns = (index + 1) * step_ns  # sample i is published at tick i + 1
            try:
                recorder.write(f'/{topic}', _bag_message(topic, value), stamp_ns)
                if topic == sync[0]:  # one per tick: the time the clock published
                    clock_message = Clock()
                    clock_message.clock.sec, clock_message.clock.nanosec = divmod(
                        stamp_ns, 10**9)
                    recorder.write('/clock', clock_message, stamp_ns)
            except BagWriteError as error:  # the bag is closed with what it holds
                bag_failures.append(error)
                clock.abort(str(error))

    estimates = {prefixes[namespace] + PARAMETERS_TOPIC: law_columns(columns)
                 for namespace, columns in columns_of.items()
                 if PARAMETERS_TOPIC in row_topics_of[namespace]}

    def _bag_message(topic: str, value: Any) -> Any:
        if topic in estimates:
            message = estimate_message(estimates[topic])
            message.data = list(value)
            return message
        return Float64(data=value)

    def recorded(namespace: str) -> set[str]:
        if recorder is None:
            return set()
        law = STR_RECORDED_TOPICS if PARAMETERS_TOPIC in row_topics_of[namespace] else ()
        return {*RECORDED_TOPICS, *law}

    sync = [prefixes[namespace] + topic for namespace in sorted(loops)
            for topic in sorted({*DEFAULT_SYNC_TOPICS, *row_topics_of[namespace],
                                 *recorded(namespace)})]
    context = Context()
    # (with handle_signals, rclpy's handlers go in once the executor holds the nodes)
    rclpy.init(context=context, args=[], domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    nodes, loop_nodes = [], {namespace: [] for namespace in loops}
    try:
        shared_used = set()
        forced = {'use_sim_time': True, 'lockstep': True, 'rate_hz': float(rate_hz)}
        for namespace in sorted(loops):
            for name in node_order:
                node = _create(name, functools.partial(NODES[name], namespace=namespace),
                               context, loops[namespace].get(name, {}), forced, shared)
                nodes.append(node)
                loop_nodes[namespace].append(node)
                shared_used.update(k for k in shared if node.has_parameter(k))
        clock_forced = {'rate_hz': float(rate_hz), 'duration': float(duration),
                        'stall_timeout': float(stall_timeout), 'sync_topics': sync}
        given = clock_parameters or {}
        for name in ('sync_topics', 'results_file'):
            if name in given:
                raise ScenarioError(f"node '{CLOCK}': parameter '{name}' is set by "
                                    'run_scenario (it records every topic it needs)')
        publishers = local_publishers(nodes)
        clock = _create(CLOCK, functools.partial(LockstepClock, on_sample=on_sample,
                                                 local_topics=publishers),
                        context, given, clock_forced, shared)
        deliver_locally(clock, nodes, publishers)
        feed_clock(clock, nodes, publishers)
        nodes.append(clock)
        if recorder is not None:
            # /diagnostics (wall-clock timed) stamped with the simulated time of its arrival
            listener = Node('bag_recorder', context=context)

            def record_diagnostics(message: DiagnosticArray) -> None:
                if bag_failures:
                    return
                try:
                    recorder.write('/diagnostics', message, clock.tick * step_ns)
                except BagWriteError as error:  # the disk filled on this one: as for a sample
                    bag_failures.append(error)
                    clock.abort(str(error))

            listener.create_subscription(DiagnosticArray, '/diagnostics', record_diagnostics,
                                         100)
            nodes.append(listener)
        shared_used.update(k for k in shared if clock.has_parameter(k))
        unused = sorted(set(shared) - shared_used - {'use_sim_time'})
        if unused:
            raise ScenarioError(f'no node has the {WILDCARD} parameters {unused}')
        parameters = {namespace: {node.get_name(): {
            n: p.value for n, p in node.get_parameters_by_prefix('').items()}
            for node in members} for namespace, members in loop_nodes.items()}
        try:
            wall = spin_lockstep(context, nodes, clock, progress, executor_name=executor,
                                 handle_signals=handle_signals)
        except ScenarioStalled:
            if bag_failures:  # the run was stopped because its bag could not be written
                raise bag_failures[0] from None
            raise
    finally:
        close_all(context, nodes=nodes)
    runs = {}
    for namespace in loops:
        columns = None
        if sinks is None:
            names = columns_of[namespace]
            data = np.array(rows[namespace], dtype=float).reshape(
                -1, len(names))[:clock.last_tick]
            columns = {name: data[:, index] for index, name in enumerate(names)}
        runs[namespace] = ScenarioRun(columns, parameters[namespace], wall)
    return runs


def deliver_locally(clock: LockstepClock, nodes: Sequence[Any],
                    publishers: dict[str, Any]) -> None:
    """
    Have the nodes in one process exchange their samples and the time by calls, not DDS.

    Each input of a started node whose topic a started node of ``nodes`` publishes is fed
    by that publisher (:func:`~direct_str_ros.nodes.in_process.deliver_in_process`; what
    the reader raises stops the run, naming it) and each started node is given the clock's
    time by the clock
    (:meth:`~direct_str_ros.nodes.lockstep_clock_node.LockstepClock.deliver_time`); their
    subscriptions are destroyed. What is left on DDS is what another process (or a node not
    started yet, a controller configured later) reads: a topic that then nothing reads is
    serialized only while an observer subscribes (:func:`feed_clock`), ``/clock`` too. The
    gates, holds and faults are those of a subscription's samples, so a run is the same
    sample for sample (tested against the offline loop).

    :param clock: the lockstep clock
    :param nodes: the nodes, the publishers of ``publishers`` among them
    :param publishers: :func:`~direct_str_ros.nodes.in_process.local_publishers` of the
        nodes (started ones publish)
    """
    deliver_in_process(nodes, publishers,
                       lambda receive, what, reader: clock.stopping_on_error(receive, what))
    for node in nodes:
        if node.started:
            clock.deliver_time(node.get_fully_qualified_name(), node.clock_locally())


def feed_clock(clock: LockstepClock, nodes: Sequence[Any], publishers: dict[str, Any]) -> None:
    """
    Have the nodes feed the clock, made with ``local_topics=publishers``, its fed topics.

    The clock then counts their samples as they are published, without a subscription of its
    own (the nodes' gates still wait for their deliveries). A topic that then nothing in the
    process reads, now or once its node starts (a controller configured later), is
    serialized only while an observer subscribes: the gains and the controller's readouts.

    :param clock: the lockstep clock
    :param nodes: the nodes, the publishers of ``publishers`` among them
    :param publishers: :func:`~direct_str_ros.nodes.in_process.local_publishers` of the
        nodes
    """
    for topic in clock.fed_topics:
        name = clock.resolve_topic_name(topic)
        publishers[name].feed_output(name, clock.feed(topic))
    read = {topic for node in nodes for topic in node.read_topics()}
    read.update(subscription.topic_name for subscription in clock.subscriptions)
    for name, node in publishers.items():
        if name not in read:
            node.publish_when_read(name)


def table_columns(table: dict[str, dict[str, Any]], duration: float,
                  rate_hz: float) -> tuple[str, ...]:
    """
    Return the columns of a loop's rows: the common ones, then its law's parameters.

    :param table: the loop's parameters by node name
    :param duration: the run's length, seconds
    :param rate_hz: the sample rate
    :return: the columns (see :func:`~direct_str_ros.offline.sampled_loop.scenario_columns`)
    :raises ScenarioError: if the controller's law is configured wrong
    """
    known = {node: {name: value for name, value in values.items()
                    if name in offline_parameters(node)}
             for node, values in table.items() if node in NODE_CONFIGS}
    try:
        scenario, _ = scenario_from_parameters({'controller': known.get('controller', {})},
                                               duration, rate_hz)
    except ParameterError as error:
        raise ScenarioError(f"node 'controller': {error}") from None
    return scenario_columns(scenario)


def _create(name: str, node_class: Callable[..., Any], context: Context,
            given: dict[str, Any], forced: dict[str, Any], shared: Collection[str]) -> Any:
    """Create one node with its parameters from the table; refuse what it does not have."""
    overrides = [Parameter(k, value=v) for k, v in given.items() if k not in forced]
    overrides += [Parameter(k, value=v) for k, v in forced.items()]
    try:
        node = node_class(context=context, parameter_overrides=overrides)
    except (ParameterError, ParameterException) as error:
        raise ScenarioError(f"node '{name}': {error}") from None
    unknown = sorted(k for k in given if not node.has_parameter(k) and k not in shared)
    if unknown:
        node.destroy_node()
        raise ScenarioError(f"node '{name}' has no parameters {unknown}")
    return node


def spin_lockstep(context: Context, nodes: list, clock: LockstepClock,
                  progress: Optional[Callable[[float, float, float], None]] = None,
                  executor_name: str = DEFAULT_EXECUTOR, handle_signals: bool = False) -> float:
    """
    Spin ``nodes`` (the clock among them) until the clock's run is over.

    :param context: the nodes' context
    :param nodes: the nodes to spin in one executor
    :param clock: the lockstep clock, with a duration (its ``stall_timeout`` applies)
    :param progress: called with ``(simulated time, duration, wall seconds)`` every 2% of
        the run or 10 wall seconds, whichever comes first
    :param executor_name: one of :data:`~direct_str_ros.nodes.executors.EXECUTORS`
    :param handle_signals: install rclpy's SIGINT/SIGTERM handlers once the executor holds
        the nodes (:func:`~direct_str_ros.nodes.executors.handle_interrupts`)
    :return: the wall seconds the run took
    :raises ScenarioStalled: if the clock gave up (stalled, an intruder, or aborted)
    :raises KeyboardInterrupt: if the context was shut down (Ctrl-C)
    """
    if clock.last_tick is None:
        raise ValueError('spin_lockstep needs a lockstep clock with a duration')
    duration = seconds(clock.last_tick * period_ns(clock.get_parameter('rate_hz').value))
    executor = create_executor(executor_name, context)
    for node in nodes:
        executor.add_node(node)
    if handle_signals:
        handle_interrupts(executor, context)
    start = time.monotonic()
    reported = {'time': 0.0, 'wall': start}
    # EventsExecutor returns only at the checkpoint: every 2% of the run, and at least every
    # 1000 ticks so that a long run still reports its progress.
    stride = max(1, min(clock.last_tick // 50, 1000))

    def report_progress() -> None:
        # The loop runs inside the executor and comes back every 5% of the run (or after
        # 0.5 s idle); a long run reports at least every 10 s.
        now = time.monotonic()
        if progress is not None and clock.time > reported['time'] and (
                clock.time - reported['time'] >= 0.05 * duration or
                now - reported['wall'] >= PROGRESS_SECONDS):
            reported['time'], reported['wall'] = clock.time, now
            progress(clock.time, duration, now - start)

    try:
        finished = spin(executor, context,
                        lambda: clock.checkpoint(clock.tick + stride),
                        until=lambda: clock.done, between=report_progress)
    finally:
        executor.shutdown()
    if clock.failure is not None:
        raise ScenarioStalled(clock.failure)
    if not finished:
        raise KeyboardInterrupt  # the context was shut down: Ctrl-C
    return time.monotonic() - start


def ideal_gain_table(plant: PlantConfig, model: ReferenceModelConfig) -> list[dict[str, float]]:
    """
    Return the ideal gains of each plant interval (for interpretation only).

    The lesson's matching gains exist for a first-order plant and continuous model only.

    :param plant: the plant's schedule
    :param model: the reference model
    :return: one ``{'from', 'to', 'gain_y', 'gain_r'}`` per interval (``to`` is None last);
        none above first order
    """
    if plant.order != 1 or model.order != 1 or model.discrete:
        return []
    times = list(plant.schedule_times) + [None]
    table = []
    a_m, b_m = model.first_order()
    for index, (a, b) in enumerate(zip(*plant.first_order_schedule())):
        gain_y, gain_r = ideal_gains(a, b, a_m, b_m)
        table.append({'from': times[index], 'to': times[index + 1],
                      'gain_y': gain_y, 'gain_r': gain_r})
    return table


def summarize(results: dict[str, Any], parameters: dict[str, dict[str, Any]],
              wall_seconds: float) -> dict[str, Any]:
    """
    Return the run's summary: RMS error, final gains, divergence, ideal gains, timing.

    :param results: what the run's :class:`~direct_str_ros.tools.results.ResultsStream` sums up
    :param parameters: every node's parameters as the run used them
    :param wall_seconds: the wall time of the run
    :return: a JSON-ready summary (finite numbers or None)
    """
    plant = parameters['plant']
    model = parameters['reference_model']
    ideal = [] if parameters['controller'].get('law', 'mrac') != 'mrac' else ideal_gain_table(
        PlantConfig(**{field.name: plant[field.name] for field in fields(PlantConfig)
                       if field.name in plant}),
        ReferenceModelConfig(**{field.name: model[field.name]
                                for field in fields(ReferenceModelConfig)
                                if model.get(field.name) is not None}))  # None: not set
    simulated = results['duration']
    summary = dict(results)
    summary.update({
        'ideal_gains': ideal,
        'rate_hz': parameters['controller']['rate_hz'],
        'wall_seconds': wall_seconds,
        'real_time_factor': simulated / wall_seconds if simulated and wall_seconds > 0 else None,
    })
    return summary


def report(summary: dict[str, Any]) -> str:
    """
    Format the summary the way the lesson prints it, with the ideal gains beside.

    :param summary: the result of :func:`summarize`
    :return: the text to print
    """
    def number(value: Optional[float], form: str) -> str:
        return 'not finite' if value is None else format(value, form)

    rms = summary['rms_tracking_error']
    rms_text = ('not finite (the run diverged)' if summary['diverged'] else
                'n/a (the run ends before then)') if rms is None else f'{rms:.6e}'
    lines = []
    if summary['diverged']:
        lines.append(f"DIVERGED at t = {summary['diverged_at']:g} s: "
                     f"{summary['divergence']} (beyond {summary['divergence_limit']:g})")
    lines.append(f"RMS tracking error for t >= {summary['rms_from']:g} s: {rms_text}")
    if 'final_parameters' in summary:  # the self-tuner
        lines.append('Final estimates: ' + ', '.join(
            f'{name}={number(value, ".6f")}'
            for name, value in summary['final_parameters'].items()))
    else:
        lines.append(f"Final direct gains: gain_y={number(summary['final_gain_y'], '.6f')}, "
                     f"gain_r={number(summary['final_gain_r'], '.6f')}")
    if summary['ideal_gains']:
        lines.append('Ideal gains of each plant interval (interpretation only; the controller '
                     'never computes them):')
    for row in summary['ideal_gains']:
        span = (f"t >= {row['from']:g} s" if row['to'] is None
                else f"{row['from']:g} <= t < {row['to']:g} s")
        lines.append(f"  {span:<20} k_y* = {row['gain_y']:.6f}, k_r* = {row['gain_r']:.6f}")
    factor = summary['real_time_factor']
    lines.append(
        f"{summary['samples']} samples at {summary['rate_hz']:g} Hz in "
        f"{summary['wall_seconds']:.1f} s wall"
        + ('' if factor is None else f' ({factor:.2f}x real time)'))
    return '\n'.join(lines)


def build_parser() -> argparse.ArgumentParser:
    """
    Return the command-line parser of ``run_scenario``.

    :return: the parser
    """
    parser = argparse.ArgumentParser(
        prog='run_scenario',
        description='Run the direct self-tuning regulator scenario on the real nodes in '
                    'lockstep on simulated time; write results.csv, results.png and '
                    "summary.json. Without options: the lesson's study (40 s at 500 Hz, "
                    'plant change at t = 20 s).')
    parser.add_argument('--params-file', type=Path, metavar='FILE', action='append',
                        help='ROS 2 parameter file (sections per node name with '
                             'ros__parameters), e.g. config/lesson_study.yaml; may be given '
                             'more than once, later files override earlier ones')
    parser.add_argument('--duration', type=real(above=0.0, at_most=MAX_DURATION),
                        metavar='SECONDS',
                        help='simulated seconds (default: lockstep_clock duration in the '
                             f'file, else {DEFAULT_DURATION:g})')
    parser.add_argument('--rate', type=real(above=0.0, at_least=MIN_RATE_HZ, at_most=MAX_RATE_HZ),
                        metavar='HZ',
                        help=f'sample rate of every node (default: rate_hz in the file, else '
                             f'{DEFAULT_RATE_HZ:g})')
    parser.add_argument('--output-dir', type=Path, default=Path('.'), metavar='DIR',
                        help='where to write the results (default: the current directory)')
    parser.add_argument('--rms-from', type=real(at_least=0.0), default=DEFAULT_RMS_FROM,
                        metavar='SECONDS',
                        help=f'RMS error over t >= this (default {DEFAULT_RMS_FROM:g})')
    parser.add_argument('--executor', choices=EXECUTORS, default=DEFAULT_EXECUTOR,
                        help=f'rclpy executor (default: {DEFAULT_EXECUTOR}; the result does '
                             'not depend on it)')
    parser.add_argument('--no-plot', action='store_true',
                        help='skip results.png (an old one in the output directory is removed)')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    parser.add_argument('--domain-id', type=whole(0, at_most=232), metavar='ID',
                        help='ROS domain to run in (default: one no other run holds, so that '
                             'nothing else in ROS_DOMAIN_ID can talk to the run)')
    parser.add_argument('--bag', type=Path, metavar='DIR',
                        help='also record the run as a rosbag2 (MCAP) into this new directory: '
                             'every data topic, /clock and /diagnostics')
    parser.add_argument('--stall-timeout', type=real(above=0.0), default=30.0,
                        metavar='SECONDS', help='wall seconds without a tick before the run '
                        'is given up (default 30)')
    return parser


def _print_progress(simulated: float, duration: float, wall: float) -> None:
    remaining = wall * (duration - simulated) / simulated if simulated > 0 else math.inf
    print(f'[run_scenario] t = {simulated:7.2f} / {duration:g} s '
          f'({100.0 * simulated / duration:3.0f}%), {wall:6.1f} s wall, '
          f'about {remaining:.0f} s to go', file=sys.stderr, flush=True)


def prepare_outputs(directory: Path, plot_wanted: bool) -> dict[str, Path]:
    """
    Check, before the run, that every result can be written; remove a stale figure.

    :param directory: the output directory (created if missing)
    :param plot_wanted: False with ``--no-plot``: an old results.png there is removed, so
        that no figure of an earlier run sits beside this run's CSV
    :return: the paths of results.csv, results.png and summary.json
    :raises ScenarioError: naming the path and the problem
    """
    problem = directory_problem(directory)
    if problem is not None:
        raise ScenarioError(problem)
    paths = {name: directory / name for name in ('results.csv', 'results.png', 'summary.json')}
    for path in paths.values():
        if path.is_dir():
            raise ScenarioError(f'{path} is a directory: cannot write the result there')
        if path.exists() and not os.access(path, os.W_OK):
            raise ScenarioError(f'{path} exists and is not writable')
    if not plot_wanted and paths['results.png'].exists():
        paths['results.png'].unlink()
        print(f'[run_scenario] removed {paths["results.png"]} of an earlier run (--no-plot)',
              file=sys.stderr)
    return paths


def _write_results(streams: dict[str, ResultsStream], runs: dict[str, ScenarioRun],
                   paths: dict[str, dict[str, Path]], options: argparse.Namespace,
                   rate: float, written: list[Path]) -> None:
    """Write each loop's CSV, summary and figure (in that order), print its report."""
    for namespace in sorted(streams):
        stream, files = streams[namespace], paths[namespace]
        stream.finish()
        written.append(files['results.csv'])
        run = runs[namespace]
        summary = summarize(stream.summary(), run.parameters, run.wall_seconds)
        write_atomically(files['summary.json'], lambda path: path.write_text(
            json.dumps(summary, indent=2, allow_nan=False) + '\n', encoding='utf-8'))
        written.append(files['summary.json'])
        if namespace != '/':
            print(f'== loop {namespace}')
        print(report(summary), flush=True)
        if not options.no_plot:
            where = '' if namespace == '/' else f', loop {namespace}'
            law = run.parameters['controller'].get('law', 'mrac')
            name, what = TITLES.get(law, (f'Adaptive control ({law})', 'no plant model'))
            write_atomically(files['results.png'], functools.partial(
                plot, columns=stream.plot_columns(),
                title=f'{name} on ROS 2 nodes (lockstep, {rate:g} Hz{where}): {what}',
                diverged_at=summary['diverged_at']))
            written.append(files['results.png'])


def main(args: Optional[list[str]] = None) -> int:
    """
    Run a scenario from the command line.

    :param args: command-line arguments (``sys.argv[1:]`` when None)
    :return: the exit code: 0 (a diverged run included), 1 if the run failed (stalled, an
        intruder; the rows so far are kept as partial), 2 for a bad configuration, 3 if a
        result could not be written, 130 if interrupted
    """
    argv = sys.argv if args is None else ['run_scenario', *args]
    options = build_parser().parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    ignored = ros_arguments(argv[1:])
    if ignored:
        print(f'run_scenario: warning: ignored ROS arguments {ignored}: they set no node '
              "parameter of the run; use --duration, --rate and --params-file (a node's "
              'section or /**)', file=sys.stderr)
    # One process talks only to itself: keep its DDS traffic on the loopback by default.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        loops, clock_table, shared = read_loops(options.params_file) \
            if options.params_file else ({'/': {}}, {}, set())
        rate = options.rate
        for namespace, table in loops.items():
            loop_rate = scenario_rate({**table, CLOCK: clock_table}, options.rate)
            if rate is not None and loop_rate != rate:
                raise ScenarioError(f'rate_hz differs between loops ({rate:g} Hz and '
                                    f'{loop_rate:g} Hz in {namespace}): a lockstep run needs '
                                    'one rate; set it once under /** or pass --rate')
            rate = loop_rate
        duration = options.duration
        clock_table = dict(clock_table)
        try:  # the clock's rules for its duration and rate (a bad one is not replaced)
            given = clock_table.get('duration', 0.0) if duration is None else duration
            last_tick(given, rate)
        except ParameterError as error:
            raise ScenarioError(f"node '{CLOCK}': {error}") from None
        if duration is None:
            duration = given if given > 0.0 else DEFAULT_DURATION
        clock_table.pop('duration', None)
        clock_table.pop('rate_hz', None)
        # one loop: results in the output directory; several: a directory per loop
        directories = {namespace: options.output_dir if namespace == '/' else
                       options.output_dir / namespace.strip('/') for namespace in loops}
        paths = {namespace: prepare_outputs(directory, not options.no_plot)
                 for namespace, directory in directories.items()}
        if options.bag is not None:
            taken = output_taken(options.bag, (
                path for files in paths.values() for path in files.values()))
            if taken is not None:
                raise ScenarioError(f'--bag {options.bag}: is where the run writes {taken}; '
                                    'give the bag a directory of its own')
            try:
                check_bag_directory(options.bag)
            except BagError as error:
                raise ScenarioError(str(error)) from None
        domain = options.domain_id if options.domain_id is not None else take_free_domain()
        streams = {namespace: ResultsStream(
            paths[namespace]['results.csv'], options.rms_from,
            table_columns(loops[namespace], duration, rate))
            for namespace in loops}
    except (ParametersFileError, ScenarioError, NoFreeDomain, OSError) as error:
        print(f'run_scenario: error: {error}', file=sys.stderr)
        return 2
    if not options.quiet:
        names = '' if set(loops) == {'/'} else f", loops {', '.join(sorted(loops))}"
        print(f'[run_scenario] {duration:g} s at {rate:g} Hz in lockstep on simulated time, '
              f'ROS_DOMAIN_ID {domain}{names}', file=sys.stderr, flush=True)
    quiet_interrupts()
    try:
        recorder = BagRecorder(options.bag) if options.bag is not None else None
    except BagError as error:
        for stream in streams.values():
            stream.discard()
        print(f'run_scenario: error: {error}', file=sys.stderr)
        return 2
    try:
        runs = run_loops(loops, duration, rate, None if options.quiet else _print_progress,
                         stall_timeout=options.stall_timeout, executor=options.executor,
                         handle_signals=True, shared=shared,
                         sinks={namespace: stream.add for namespace, stream in streams.items()},
                         domain_id=domain, recorder=recorder, clock_parameters=clock_table)
    except BagWriteError as error:  # the bag is closed with what was written before
        for stream in streams.values():
            stream.discard()
        print(f'run_scenario: error: {error}; no results written', file=sys.stderr)
        return WRITE_FAILED
    except (KeyboardInterrupt, ScenarioError) as error:
        if recorder is not None:
            with contextlib.suppress(BagWriteError):
                recorder.close()
            shutil.rmtree(options.bag, ignore_errors=True)
        return _failed(error, streams)
    if recorder is not None:
        try:
            recorder.close()
        except BagWriteError as error:
            for stream in streams.values():
                stream.discard()
            print(f'run_scenario: error: {error}; no results written', file=sys.stderr)
            return WRITE_FAILED
    written: list[Path] = []
    try:
        _write_results(streams, runs, paths, options, rate, written)
    except OSError as error:
        for stream in streams.values():
            stream.discard()  # (a no-op for a CSV already in place)
        done = f"; wrote {', '.join(str(path) for path in written)}" if written else ''
        print(f'run_scenario: error: cannot write {error.filename}: [Errno {error.errno}] '
              f'{error.strerror}{done}', file=sys.stderr)
        return WRITE_FAILED
    if recorder is not None:
        written.append(options.bag)
    print('Wrote ' + ', '.join(str(path) for path in written))
    return 0


def _failed(error: BaseException, streams: dict[str, ResultsStream]) -> int:
    """
    Report a run that did not complete, keep or remove its rows, return the exit code.

    :param error: KeyboardInterrupt, or the ScenarioError that ended the run
    :param streams: the loops' results streams
    :return: 130 (interrupted), 1 (failed: the rows kept as partial), 2 (a configuration
        error), 3 (the results could not be written)
    """
    unwritable = [stream.error for stream in streams.values() if stream.error is not None]
    if unwritable or not isinstance(error, ScenarioStalled):
        for stream in streams.values():
            stream.discard()
    if isinstance(error, KeyboardInterrupt):
        print('run_scenario: interrupted; no results written', file=sys.stderr)
        return 130
    if unwritable:
        print(f'run_scenario: error: cannot write the results: {unwritable[0]}; removed it, '
              'no results written', file=sys.stderr)
        return WRITE_FAILED
    if not isinstance(error, ScenarioStalled):
        print(f'run_scenario: error: {error}; no results written', file=sys.stderr)
        return 2
    try:
        kept = [stream.keep_partial() for stream in streams.values()]
    except OSError as write_error:
        for stream in streams.values():
            stream.discard()
        print(f'run_scenario: error: {error}; and cannot write the rows computed so far: '
              f'{write_error}; removed them', file=sys.stderr)
        return WRITE_FAILED
    print(f'run_scenario: error: {error}; kept the rows computed so far in '
          f"{', '.join(str(path) for path in kept)} (a partial run, not a result)",
          file=sys.stderr)
    return FAILED


if __name__ == '__main__':
    sys.exit(main())
