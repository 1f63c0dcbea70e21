"""
``run_scenario``: a whole scenario on the real nodes, in one process, on simulated time.

The four nodes and the lockstep clock share one executor; the clock records every sample of
the data topics and of the controller's gains as it gates time on them, so nothing recorded
can be lost. The run is deterministic and as fast as the machine allows. Results: a CSV with
the lesson's columns, the lesson's four-panel figure, a JSON summary, and on stdout the RMS
tracking error and the final gains beside the ideal gains of each plant interval (computed
here from the plant's configuration, for interpretation only).
"""

import argparse
from dataclasses import dataclass
import json
import math
import os
from pathlib import Path
import sys
import time
from typing import Any, Callable, Collection, Optional, Sequence

from direct_str_ros.core.matching import ideal_gains
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.core.reference_model import ReferenceModelConfig
from direct_str_ros.core.sample_period import MAX_RATE_HZ, period_ns, seconds
from direct_str_ros.core.validation import ParameterError, require_finite, require_positive
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.nodes.executors import (
    create_executor, DEFAULT_EXECUTOR, EXECUTORS, quiet_interrupts, spin)
from direct_str_ros.nodes.lockstep_clock_node import DEFAULT_SYNC_TOPICS, LockstepClock
from direct_str_ros.nodes.plant_node import PlantNode
from direct_str_ros.nodes.reference_generator_node import ReferenceGeneratorNode
from direct_str_ros.nodes.reference_model_node import ReferenceModelNode
from direct_str_ros.offline.sampled_loop import COLUMNS, rms_after
from direct_str_ros.tools.command_line import real
from direct_str_ros.tools.params_file import (
    check_parameter_file, node_parameters, ParametersFileError, WILDCARD)
from direct_str_ros.tools.results import plot, write_csv
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

#: The scenario's nodes by name, in the order they are created.
NODES = {
    'reference_generator': ReferenceGeneratorNode,
    'reference_model': ReferenceModelNode,
    'plant': PlantNode,
    'controller': ControllerNode,
}
CLOCK = 'lockstep_clock'

#: What the clock records: topic -> results column.
RECORDED = {
    'reference': 'reference',
    'plant_output': 'plant_output',
    'model_output': 'model_output',
    'control': 'control',
    'controller/gain_y': 'gain_y',
    'controller/gain_r': 'gain_r',
}

DEFAULT_RATE_HZ = 500.0
DEFAULT_DURATION = 40.0
DEFAULT_RMS_FROM = 25.0


class ScenarioError(RuntimeError):
    """The scenario cannot run as configured."""


class ScenarioStalled(ScenarioError):
    """The run started, then no tick completed for the stall timeout."""


@dataclass
class ScenarioRun:
    """A finished run."""

    #: one array per name in :data:`~direct_str_ros.sampled_loop.COLUMNS`
    columns: dict[str, np.ndarray]
    #: every node's parameter values as the run used them
    parameters: dict[str, dict[str, Any]]
    #: wall-clock seconds the lockstep loop took
    wall_seconds: float


def scenario_rate(table: dict[str, dict[str, Any]], rate_hz: Optional[float]) -> float:
    """
    Return the one sample rate of a lockstep run: explicit, else the nodes', else 500 Hz.

    :param table: the parameters each node is given (see :func:`read_scenario_file`)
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
            except ParameterError as error:
                raise ScenarioError(f"node '{name}': {error}") from None
    if len(set(rates.values())) > 1:
        raise ScenarioError(
            f'rate_hz differs between nodes ({rates}): a lockstep run needs one rate; '
            'set it once under /** or pass --rate')
    return next(iter(rates.values())) if rates else DEFAULT_RATE_HZ


def read_scenario_file(path: Path) -> tuple[dict[str, dict[str, Any]], set[str]]:
    """
    Read what a parameter file gives each node of the scenario, as ``ros2 run`` would.

    :param path: the parameter file
    :return: ``(parameters by node name, the names set under /** for every node)``
    :raises ParametersFileError: if the file is not a ROS 2 parameter file
    :raises ScenarioError: if it has a section for a node the scenario does not have
    """
    sections = check_parameter_file(path)
    known = {*NODES, CLOCK}
    for key in sections:
        *namespace, name = key.rstrip('/').split('/')
        root = all(part in ('', '*', '**') for part in namespace)
        if root and (name in known or name == '**'):
            continue
        raise ScenarioError(
            f"{path}: section '{key}' is for no node of the scenario; its nodes are "
            f'{sorted(known)} (in the root namespace), and {WILDCARD} is for all of them')
    return node_parameters(path, sorted(known)), set(sections.get(WILDCARD, {}))


def run_nodes(table: dict[str, dict[str, Any]], duration: float, rate_hz: float,
              progress: Optional[Callable[[float, float, float], None]] = None,
              stall_timeout: float = 30.0,
              node_order: Sequence[str] = tuple(NODES),
              executor: str = DEFAULT_EXECUTOR, handle_signals: bool = False,
              shared: Collection[str] = ()) -> ScenarioRun:
    """
    Run the four nodes and the lockstep clock in one executor and record the run.

    :param table: parameters per node name (see :func:`read_scenario_file`; may be empty)
    :param duration: simulated seconds to run
    :param rate_hz: the sample rate of every node and of the clock
    :param progress: called with ``(simulated time, duration, wall seconds)`` every 5% of the run
    :param stall_timeout: wall seconds without a completed tick before the run is abandoned
    :param node_order: the order in which the nodes are created and added to the executor
        (the result does not depend on it)
    :param executor: the rclpy executor, one of
        :data:`~direct_str_ros.executors.EXECUTORS` (the result does not depend on it)
    :param handle_signals: install rclpy's SIGINT/SIGTERM handlers (for a process's main)
    :param shared: parameters given to every node (under ``/**``): a node that does not have
        one ignores it, but one that no node has is an error
    :return: the recorded run
    :raises ScenarioError: on a bad configuration
    :raises ScenarioStalled: if the run stalls
    :raises KeyboardInterrupt: if interrupted (with ``handle_signals``)
    """
    if sorted(node_order) != sorted(NODES):
        raise ValueError(f'node_order must order exactly the nodes {list(NODES)}')
    unknown_nodes = sorted(set(table) - {*NODES, CLOCK})
    if unknown_nodes:
        raise ScenarioError(f'parameters for unknown nodes {unknown_nodes}; '
                            f'known: {sorted({*NODES, CLOCK})}')
    recorded: dict[str, list[float]] = {topic: [] for topic in RECORDED}

    def record(topic: str, index: int, value: float) -> None:
        recorded[topic].append(value)

    context = Context()
    rclpy.init(context=context, args=[], signal_handler_options=(
        SignalHandlerOptions.ALL if handle_signals else SignalHandlerOptions.NO))
    nodes = []
    try:
        forced = [Parameter('use_sim_time', value=True), Parameter('lockstep', value=True),
                  Parameter('rate_hz', value=float(rate_hz))]
        shared_used = set()
        for name in node_order:
            node_class = NODES[name]
            given = table.get(name, {})
            overrides = [Parameter(k, value=v) for k, v in given.items()
                         if k not in ('use_sim_time', 'lockstep', 'rate_hz')]
            try:
                node = node_class(context=context, parameter_overrides=overrides + forced)
            except (ParameterError, ParameterException) as error:
                raise ScenarioError(f"node '{name}': {error}") from None
            nodes.append(node)
            unknown = sorted(k for k in given if not node.has_parameter(k) and k not in shared)
            if unknown:
                raise ScenarioError(f"node '{name}' has no parameters {unknown}")
            shared_used.update(k for k in shared if node.has_parameter(k))
        unused = sorted(set(shared) - shared_used - {'rate_hz', 'use_sim_time'})
        if unused:
            raise ScenarioError(f'no node has the {WILDCARD} parameters {unused}')
        try:
            clock = LockstepClock(on_sample=record, context=context, parameter_overrides=[
                Parameter('rate_hz', value=float(rate_hz)),
                Parameter('duration', value=float(duration)),
                Parameter('sync_topics', value=sorted({*DEFAULT_SYNC_TOPICS, *RECORDED})),
            ])
        except (ParameterError, ParameterException) as error:
            raise ScenarioError(f"node '{CLOCK}': {error}") from None
        nodes.append(clock)
        parameters = {node.get_name(): {n: p.value for n, p in
                                        node.get_parameters_by_prefix('').items()}
                      for node in nodes}
        wall = spin_lockstep(context, nodes, clock, progress, stall_timeout, executor)
    finally:
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()
    ticks, step_ns = clock.last_tick, period_ns(rate_hz)
    columns = {'time': np.array([seconds(k * step_ns) for k in range(1, ticks + 1)])}
    for topic, column in RECORDED.items():
        columns[column] = np.array(recorded[topic][:ticks])
    columns['tracking_error'] = columns['plant_output'] - columns['model_output']
    return ScenarioRun({name: columns[name] for name in COLUMNS}, parameters, wall)


def spin_lockstep(context: Context, nodes: list, clock: LockstepClock,
                  progress: Optional[Callable[[float, float, float], None]] = None,
                  stall_timeout: float = 30.0, executor_name: str = DEFAULT_EXECUTOR) -> float:
    """
    Spin ``nodes`` (the clock among them) until the clock's run is over.

    :param context: the nodes' context
    :param nodes: the nodes to spin in one executor
    :param clock: the lockstep clock, with a duration
    :param progress: called with ``(simulated time, duration, wall seconds)`` every 5%
    :param stall_timeout: wall seconds without a completed tick before giving up
    :param executor_name: one of :data:`~direct_str_ros.executors.EXECUTORS`
    :return: the wall seconds the run took
    :raises ScenarioStalled: if the run stalls
    :raises KeyboardInterrupt: if the context was shut down (Ctrl-C)
    """
    if clock.last_tick is None:
        raise ValueError('spin_lockstep needs a lockstep clock with a duration')
    duration = seconds(clock.last_tick * period_ns(clock.get_parameter('rate_hz').value))
    executor = create_executor(executor_name, context)
    for node in nodes:
        executor.add_node(node)
    start = time.monotonic()
    watch = {'tick': clock.tick, 'changed': start, 'reported': 0.0}
    stride = max(1, clock.last_tick // 50)

    def check() -> None:
        # The loop runs inside the executor; it comes back every 2% of the run (or after
        # 0.5 s without progress) for the stall check and the progress report.
        now = time.monotonic()
        if clock.tick != watch['tick']:
            watch['tick'], watch['changed'] = clock.tick, now
        elif now - watch['changed'] > stall_timeout:
            raise ScenarioStalled(
                f'lockstep run stalled at t = {clock.time:g} s: no tick completed for '
                f'{stall_timeout:g} s, waiting for {clock.waiting_for()}')
        if progress is not None and clock.time - watch['reported'] >= 0.05 * duration:
            watch['reported'] = clock.time
            progress(clock.time, duration, now - start)

    try:
        finished = spin(executor, context, lambda: clock.checkpoint(clock.tick + stride),
                        until=lambda: clock.finished, between=check)
    finally:
        executor.shutdown()
    if not finished:
        raise KeyboardInterrupt  # the context was shut down: Ctrl-C
    return time.monotonic() - start


def ideal_gain_table(plant: PlantConfig, model: ReferenceModelConfig) -> list[dict[str, float]]:
    """
    Return the ideal gains of each plant interval (for interpretation only).

    :param plant: the plant's schedule
    :param model: the reference model
    :return: one ``{'from', 'to', 'gain_y', 'gain_r'}`` per interval (``to`` is None last)
    """
    times = list(plant.schedule_times) + [None]
    table = []
    for index, (a, b) in enumerate(zip(plant.schedule_a, plant.schedule_b)):
        gain_y, gain_r = ideal_gains(a, b, model.a_m, model.b_m)
        table.append({'from': times[index], 'to': times[index + 1],
                      'gain_y': gain_y, 'gain_r': gain_r})
    return table


def summarize(run: ScenarioRun, rms_from: float) -> dict[str, Any]:
    """
    Return the run's summary: RMS error, final gains, ideal gains, timing.

    :param run: the finished run
    :param rms_from: the RMS covers samples with ``time >= rms_from``
    :return: a JSON-ready summary
    """
    columns = run.columns
    plant = run.parameters['plant']
    model = run.parameters['reference_model']
    ideal = ideal_gain_table(
        PlantConfig(schedule_times=plant['schedule_times'], schedule_a=plant['schedule_a'],
                    schedule_b=plant['schedule_b']),
        ReferenceModelConfig(a_m=model['a_m'], b_m=model['b_m']))
    simulated = float(columns['time'][-1])
    rms = rms_after(columns['time'], columns['tracking_error'], rms_from)
    return {
        'rms_from': rms_from,
        'rms_tracking_error': None if math.isnan(rms) else rms,
        'final_gain_y': float(columns['gain_y'][-1]),
        'final_gain_r': float(columns['gain_r'][-1]),
        'ideal_gains': ideal,
        'rate_hz': run.parameters['controller']['rate_hz'],
        'duration': simulated,
        'samples': int(columns['time'].size),
        'wall_seconds': run.wall_seconds,
        'real_time_factor': simulated / run.wall_seconds if run.wall_seconds > 0 else None,
    }


def report(summary: dict[str, Any]) -> str:
    """
    Format the summary the way the lesson prints it, with the ideal gains beside.

    :param summary: the result of :func:`summarize`
    :return: the text to print
    """
    rms = summary['rms_tracking_error']
    rms_text = 'n/a (the run ends before then)' if rms is None else f'{rms:.6e}'
    lines = [
        f"RMS tracking error for t >= {summary['rms_from']:g} s: {rms_text}",
        f"Final direct gains: gain_y={summary['final_gain_y']:.6f}, "
        f"gain_r={summary['final_gain_r']:.6f}",
        'Ideal gains of each plant interval (interpretation only; the controller never '
        'computes them):',
    ]
    for row in summary['ideal_gains']:
        span = (f"t >= {row['from']:g} s" if row['to'] is None
                else f"{row['from']:g} <= t < {row['to']:g} s")
        lines.append(f"  {span:<20} k_y* = {row['gain_y']:.6f}, k_r* = {row['gain_r']:.6f}")
    lines.append(
        f"{summary['samples']} samples at {summary['rate_hz']:g} Hz in "
        f"{summary['wall_seconds']:.1f} s wall "
        f"({summary['duration'] / max(summary['wall_seconds'], 1e-9):.2f}x real time)")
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
    parser.add_argument('--params-file', type=Path, metavar='FILE',
                        help='ROS 2 parameter file (sections per node name with '
                             'ros__parameters), e.g. config/lesson_study.yaml')
    parser.add_argument('--duration', type=real(above=0.0), metavar='SECONDS',
                        help='simulated seconds (default: lockstep_clock duration in the '
                             f'file, else {DEFAULT_DURATION:g})')
    parser.add_argument('--rate', type=real(above=0.0, at_most=MAX_RATE_HZ), metavar='HZ',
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
    parser.add_argument('--no-plot', action='store_true', help='skip results.png')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    return parser


def _print_progress(simulated: float, duration: float, wall: float) -> None:
    remaining = wall * (duration - simulated) / simulated if simulated > 0 else math.inf
    print(f'[run_scenario] t = {simulated:7.2f} / {duration:g} s '
          f'({100.0 * simulated / duration:3.0f}%), {wall:6.1f} s wall, '
          f'about {remaining:.0f} s to go', file=sys.stderr, flush=True)


def main(args: Optional[list[str]] = None) -> int:
    """
    Run a scenario from the command line.

    :param args: command-line arguments (``sys.argv[1:]`` when None)
    :return: the exit code: 0, 1 if the run failed, 2 for a bad configuration
    """
    options = build_parser().parse_args(rclpy.utilities.remove_ros_args(
        sys.argv if args is None else ['run_scenario', *args])[1:])
    # One process talks only to itself: keep its DDS traffic on the loopback by default.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        table, shared = read_scenario_file(options.params_file) if options.params_file \
            else ({}, set())
        rate = scenario_rate(table, options.rate)
        duration = options.duration
        if duration is None:
            try:
                duration = require_finite('duration', table.get(CLOCK, {}).get('duration', 0.0))
            except ParameterError as error:
                raise ScenarioError(f"node '{CLOCK}': {error}") from None
            duration = duration if duration > 0.0 else DEFAULT_DURATION
        options.output_dir.mkdir(parents=True, exist_ok=True)
    except (ParametersFileError, ScenarioError, OSError) as error:
        print(f'run_scenario: error: {error}', file=sys.stderr)
        return 2
    if not options.quiet:
        print(f'[run_scenario] {duration:g} s at {rate:g} Hz in lockstep on simulated time',
              file=sys.stderr, flush=True)
    quiet_interrupts()
    try:
        run = run_nodes(table, duration, rate, None if options.quiet else _print_progress,
                        executor=options.executor, handle_signals=True, shared=shared)
    except KeyboardInterrupt:
        print('run_scenario: interrupted; no results written', file=sys.stderr)
        return 130
    except ScenarioStalled as error:
        print(f'run_scenario: error: {error}', file=sys.stderr)
        return 1
    except ScenarioError as error:
        print(f'run_scenario: error: {error}', file=sys.stderr)
        return 2
    summary = summarize(run, options.rms_from)
    csv_path = options.output_dir / 'results.csv'
    write_csv(csv_path, run.columns)
    written = [csv_path]
    if not options.no_plot:
        png_path = options.output_dir / 'results.png'
        plot(png_path, run.columns, 'Direct adaptive control on ROS 2 nodes (lockstep, '
             f'{rate:g} Hz): no estimates of a or b')
        written.append(png_path)
    json_path = options.output_dir / 'summary.json'
    json_path.write_text(json.dumps(summary, indent=2, allow_nan=False) + '\n', encoding='utf-8')
    written.append(json_path)
    print(report(summary))
    print('Wrote ' + ', '.join(str(path) for path in written))
    return 0


if __name__ == '__main__':
    sys.exit(main())
