"""
``benchmark``: the measured speed of the control loop, on the real nodes.

Sections (each can be chosen with ``--sections``):

- ``core``: one controller tick of the pure core, the offline 40 s loop (pure Python and
  compiled), and a reference program timed in the same run: the lesson's method (RK4 with
  NumPy, :mod:`~direct_str_ros.offline.continuous_study`), or whatever program the caller of
  :func:`main` passes (the repository's ``benchmarks/`` passes the lesson's own program);
- ``lockstep``: the lesson's 40 s study at 500 Hz in lockstep on simulated time, all nodes in
  one process (each executor) and one process per node;
- ``budget``: where one lockstep tick of that study goes, as ``run_scenario`` runs it (one
  process, EventsExecutor): per node and for the clock, the microseconds of each part of a
  tick (:data:`~direct_str_ros.nodes.tick_log.PARTS`) from the nodes' own timing logs, the
  publications and deliveries per tick, and what is left outside the callbacks (executor,
  DDS, rclpy);
- ``wall``: the loop on wall-clock time at several rates, all nodes in one process and one
  process per node (as ``ros2 run`` starts them), the controller on its timer and on each
  plant sample (``trigger``): achieved rate of ``control``, tick-period error, missed ticks,
  sensor-to-actuation latency and CPU time per node, from the nodes' own timing logs
  (``timing_log``);
- ``fleet``: N complete loops, each in its namespace (``/loop_1`` ...), on wall-clock time at
  one rate (``--fleet-rate``, 500 Hz), all in one process (each executor) and one process per
  loop, for each N of ``--fleet-sizes``: missed ticks, p99 period error and
  sensor-to-actuation latency, each loop from its own timing logs, and the largest N under
  :data:`FLEET_MISSED_LIMIT_PCT` % missed ticks;
- ``profile``: where the time of a lockstep run goes (cProfile, top functions);
- ``sweep``: the ``sweep`` command as a user starts it, 10,000 runs of the study;
- ``soak`` (only when asked for: ten minutes): the four nodes as processes at 500 Hz,
  resident memory of each every 10 s and the worst 10 s window of missed ticks.

It prints Markdown tables, writes everything as JSON (``--output``), and optionally the
Markdown report to a file (``--markdown``). Every DDS participant it starts stays on the
loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless set).

Repeated measurements keep every run (``run_values``), and the report compares the run with a
stored previous result (``--compare``, by default docs/benchmark.json when it exists),
figure by figure, with the minimum, median and maximum of each side's runs: a figure is worse
when every new run is worse than every stored run (see :func:`verdict`); the exit code is
then :data:`WORSE`.
"""

import argparse
import cProfile
from datetime import datetime, timezone
import importlib.metadata
import io
import json
import math
import os
from pathlib import Path
import platform
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from typing import Any, Callable, Optional

from direct_str_ros.tools.command_line import real, whole
from direct_str_ros.tools.processes import start_node, stop
import numpy as np

#: The wall-clock rates measured by default, Hz.
DEFAULT_RATES = (100.0, 250.0, 500.0, 1000.0)
#: Exit code when a figure got worse than the compared result beyond the run-to-run spread.
WORSE = 1
#: The result compared with unless ``--compare`` names another (when it exists).
DEFAULT_COMPARE = Path('docs') / 'benchmark.json'
#: In a ``--markdown`` file that has this line, the report replaces what follows it only.
REPORT_MARKER = '<!-- the report: written by benchmark --markdown, everything below -->'
#: The controller ticks this fraction of a period after the plant: late enough that the
#: plant's sample has arrived despite timer jitter (measured: p99 of several percent of the
#: period, hundreds of microseconds), so it is used in the same period.
CONTROLLER_LAG = 0.25


def log(message: str) -> None:
    """
    Report progress on stderr.

    :param message: the text
    """
    print(f'[benchmark] {message}', file=sys.stderr, flush=True)


def machine() -> dict[str, Any]:
    """
    Describe the machine and the software the numbers were measured with.

    :return: a JSON-ready description
    """
    model = platform.processor() or platform.machine()
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass

    def version(distribution: str) -> str:
        try:
            return importlib.metadata.version(distribution)
        except importlib.metadata.PackageNotFoundError:
            return 'not a pip distribution'

    return {
        'date': datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC'),
        'cpu': model,
        'cores': os.cpu_count(),
        'system': f'{platform.system()} {platform.release()}',
        'python': platform.python_version(),
        'rclpy': version('ros-jazzy-rclpy'),
        'rmw': os.environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp (default)'),
        'numpy': np.__version__,
    }


# -- core ------------------------------------------------------------------------------------

#: A program to compare the offline loop with: ``(name, function running it once)``.
ReferenceProgram = tuple[str, Callable[[], Any]]


def lesson_method() -> ReferenceProgram:
    """
    Return the lesson's numerical method (RK4, NumPy per step) on the lesson's study.

    :return: the reference program
    """
    from direct_str_ros.offline.continuous_study import simulate_continuous
    from direct_str_ros.offline.sampled_loop import Scenario
    return ("the lesson's method (RK4, NumPy per step)",
            lambda: simulate_continuous(Scenario()))


def run_times(function: Callable[[], Any], repeats: int) -> list[float]:
    """
    Return the wall time of each of ``repeats`` calls.

    :param function: what to time
    :param repeats: how many calls
    :return: seconds, one per call
    """
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return times


def median_time(function: Callable[[], Any], repeats: int) -> float:
    """
    Return the median wall time of ``repeats`` calls.

    :param function: what to time
    :param repeats: how many calls
    :return: seconds
    """
    return statistics.median(run_times(function, repeats))


def bench_core(repeats: int, reference: ReferenceProgram) -> dict[str, Any]:
    """
    Time the pure core: one controller tick, the offline loop, and a reference program.

    :param repeats: runs of each measurement (the median is reported)
    :param reference: the program the offline loop is compared with
    :return: the measurements
    """
    from direct_str_ros.core.controller import AdaptiveController, ControllerConfig
    from direct_str_ros.offline import compiled_loop
    from direct_str_ros.offline.sampled_loop import Scenario, simulate

    # The tick the controller node runs, with the study's settings (500 Hz, the defaults):
    # control, limits, excitation window, adaptation.
    controller = AdaptiveController(ControllerConfig(), 1.0 / Scenario.rate_hz)
    calls = 200000
    ticks = [seconds / calls for seconds in timeit.repeat(
        lambda: controller.update(0.9, 1.1, 0.85, 0.002, True), number=calls,
        repeat=max(repeats, 3))]
    tick = min(ticks)
    log('core: offline 40 s loop')
    offline_runs = run_times(lambda: simulate(Scenario()), repeats)
    offline = statistics.median(offline_runs)
    reference_name, program = reference
    log(f'core: {reference_name}')
    lesson_runs = run_times(program, repeats)  # every run kept: the machine's speed
    lesson_seconds = statistics.median(lesson_runs)
    compiled, compiled_runs = None, []
    if compiled_loop.available():
        log('core: compiled offline loop')
        compiled_loop.simulate_compiled(Scenario())  # compile (or load the cache) first
        compiled_runs = run_times(lambda: compiled_loop.simulate_compiled(Scenario()),
                                  max(repeats, 5))
        compiled = statistics.median(compiled_runs)
    return {
        'controller_tick_us': tick * 1e6,
        'offline_run_s': offline,
        'offline_ticks': 20000,
        'lesson_reference': reference_name,
        'lesson_run_s': lesson_seconds,
        'speedup': lesson_seconds / offline,
        'compiled_run_s': compiled,
        'compiled_speedup': None if compiled is None else lesson_seconds / compiled,
        'run_values': {'controller_tick_us': [value * 1e6 for value in ticks],
                       'offline_run_s': offline_runs, 'lesson_run_s': lesson_runs,
                       **({'compiled_run_s': compiled_runs} if compiled_runs else {})},
    }


# -- lockstep --------------------------------------------------------------------------------

def bench_lockstep_one_process(executor: str, duration: float, rate: float) -> float:
    """
    Run the study on the nodes in one process; return wall seconds from tick 1 to the end.

    :param executor: the executor name
    :param duration: simulated seconds
    :param rate: sample rate, Hz
    :return: wall seconds
    """
    from direct_str_ros.tools.scenario import run_nodes
    return run_nodes({}, duration, rate, executor=executor).wall_seconds


def bench_lockstep_processes(executor: str, duration: float, rate: float) -> float:
    """
    Run the study with one process per node and the clock here; return wall s of the run.

    The time counts from the first tick every node completed to the end, so process start-up
    and discovery are left out; it is scaled to the whole run.

    :param executor: the executor every process spins with
    :param duration: simulated seconds
    :param rate: sample rate, Hz
    :return: wall seconds
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from direct_str_ros.nodes.executors import close_all
    from direct_str_ros.nodes.lockstep_clock_node import LockstepClock
    from direct_str_ros.tools.scenario import NODES, spin_lockstep

    lockstep = ('-p', 'use_sim_time:=true', '-p', 'lockstep:=true', '-p', f'rate_hz:={rate}')
    processes = [start_node(name, *lockstep, executor=executor, capture=False)
                 for name in NODES]
    context = Context()
    rclpy.init(context=context, args=[])
    clock = None
    try:
        clock = LockstepClock(context=context, parameter_overrides=[
            Parameter('rate_hz', value=rate), Parameter('duration', value=duration),
            Parameter('retry_period', value=0.05), Parameter('stall_timeout', value=60.0)])
        spin_lockstep(context, [clock], clock, executor_name=executor)
        ticks = clock.last_tick
        wall = (clock.finished_at - clock.first_tick_done) * ticks / (ticks - 1)
    finally:
        close_all(context, nodes=[clock] if clock is not None else [])
        stop(processes)
    return wall


# -- budget ----------------------------------------------------------------------------------

def spread(values: list[float]) -> dict[str, Any]:
    """
    Return the minimum, median and maximum of repeated runs, and the runs.

    :param values: one value per run
    :return: ``{'min', 'median', 'max', 'runs'}``
    """
    return {'min': min(values), 'median': statistics.median(values), 'max': max(values),
            'runs': list(values)}


def tick_budget(logs: dict[str, dict[str, np.ndarray]], clock: str = 'lockstep_clock'
                ) -> dict[str, Any]:
    """
    Compute one lockstep run's budget per tick from the timing logs of its nodes and clock.

    Every log counts from its steady window (after its first tick; the clock's after every
    node had published tick 1) to its last region, so start-up and discovery are left out.
    The run's measured tick is the wall time from the earliest window start to the latest end
    over the steady ticks; in one process the callbacks run one at a time, so the parts of
    every node, which never count a nested region twice, add up to at most that; the rest
    (``outside_us``) is the executor, DDS and rclpy between and around the callbacks.

    :param logs: each node's log by name (see :func:`~direct_str_ros.nodes.tick_log.load`)
    :param clock: the name of the clock's log, whose steady ticks divide every total
    :return: ``ticks``, ``tick_us``, per node ``parts_us`` (each of
        :data:`~direct_str_ros.nodes.tick_log.PARTS`), ``total_us``, ``publications`` and
        ``deliveries`` per tick and ``repeated_deliveries`` (a re-published time), the sum
        over nodes ``accounted_us``, ``outside_us``, and each node's ``topology``
    """
    from direct_str_ros.nodes.tick_log import COUNTS, PARTS
    for name, data in logs.items():
        if not bool(data['windowed']):
            raise ValueError(f'the timing log of {name} has no steady window (fewer than '
                             'two ticks?)')
    steady = {name: data['counts'] - data['window_counts'] for name, data in logs.items()}
    ticks = int(steady[clock][COUNTS.index('ticks')])
    if ticks < 1:
        raise ValueError(f'the run has no steady tick (the clock counted {ticks})')
    start = min(int(data['window_ns'][0]) for data in logs.values())
    end = max(int(data['window_ns'][1]) for data in logs.values())
    nodes, topology = {}, {}
    for name, data in logs.items():
        parts = (data['part_ns'] - data['window_part_ns']) / ticks / 1e3
        counts = dict(zip(COUNTS, (int(count) for count in steady[name])))
        nodes[name] = {
            'parts_us': {part: float(parts[index]) for index, part in enumerate(PARTS)},
            'total_us': float(parts.sum()), 'ticks': counts['ticks'],
            'publications': counts['publications'] / ticks,
            'deliveries': counts['deliveries'] / ticks,
            'repeated_deliveries': counts['repeated_deliveries']}
        topology[name] = {'publishes': [list(pair) for pair in data['publishers']],
                          'subscribes': [list(pair) for pair in data['subscriptions']]}
    tick_us = (end - start) / ticks / 1e3
    accounted = sum(node['total_us'] for node in nodes.values())
    return {'ticks': ticks, 'tick_us': tick_us, 'nodes': nodes, 'accounted_us': accounted,
            'outside_us': tick_us - accounted, 'topology': topology}


def bench_budget(duration: float, rate: float, directory: Path,
                 executor: str = 'events') -> dict[str, Any]:
    """
    Run the study as ``run_scenario`` runs it, every node and the clock keeping a timing log.

    :param duration: simulated seconds
    :param rate: sample rate, Hz
    :param directory: where the timing logs go
    :param executor: the executor (``run_scenario``'s default: events)
    :return: the run's :func:`tick_budget`
    """
    from direct_str_ros.nodes.tick_log import load
    from direct_str_ros.tools.scenario import CLOCK, NODES, run_nodes
    paths = {name: directory / f'{name}.npz' for name in (*NODES, CLOCK)}
    for path in paths.values():
        path.unlink(missing_ok=True)
    run_nodes({name: {'timing_log': str(path)} for name, path in paths.items()}, duration,
              rate, executor=executor)
    return tick_budget({name: load(path) for name, path in paths.items()}, CLOCK)


def budget_spread(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """
    Return the budget of repeated runs: every figure's minimum, median and maximum.

    :param runs: the runs' :func:`tick_budget`
    :return: the same structure with :func:`spread` in place of each number (``topology``
        and the ticks from the first run)
    """
    first = runs[0]
    nodes = {}
    for name, node in first['nodes'].items():
        nodes[name] = {
            'parts_us': {part: spread([run['nodes'][name]['parts_us'][part] for run in runs])
                         for part in node['parts_us']},
            **{key: spread([run['nodes'][name][key] for run in runs])
               for key in ('total_us', 'publications', 'deliveries', 'repeated_deliveries')}}
    return {'ticks': first['ticks'], 'runs': len(runs), 'nodes': nodes,
            **{key: spread([run[key] for run in runs])
               for key in ('tick_us', 'accounted_us', 'outside_us')},
            'topology': first['topology']}


# -- wall clock ------------------------------------------------------------------------------

def offsets(rate: float, trigger: str = 'timer') -> dict[str, float]:
    """
    Return the tick phase of each node: the controller just after the plant.

    :param rate: sample rate, Hz
    :param trigger: the controller's ``trigger``; with ``input`` it ticks on the plant's
        samples and needs no phase
    :return: ``tick_offset`` by node name
    """
    lag = CONTROLLER_LAG / rate if trigger == 'timer' else 0.0
    return {'reference_generator': 0.0, 'reference_model': 0.0, 'plant': 0.0,
            'controller': lag}


def process_cpu_seconds(pid: int) -> float:
    """
    Return the CPU time (user + system) a process has used.

    :param pid: the process id
    :return: seconds
    """
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def loop_metrics(logs: dict[str, dict[str, np.ndarray]], window: tuple[int, int],
                 rate: float) -> dict[str, float]:
    """
    Compute the loop's timing from the nodes' timing logs over a window.

    :param logs: each node's log (see :mod:`~direct_str_ros.tick_log`)
    :param window: ``(start, end)`` monotonic nanoseconds
    :param rate: the nominal rate, Hz
    :return: achieved rate, period error percentiles, missed ticks (percent, and the count
        ``missed_ticks`` beside the controller's ``ticks`` in the window), latency percentiles
    """
    period_ns = 1e9 / rate
    start, end = window

    def ticks_of(name: str) -> np.ndarray:
        started = logs[name]['started_ns']
        return started[(started >= start) & (started <= end)]

    controller = ticks_of('controller')
    gaps = np.diff(controller).astype(float)
    error = np.abs(gaps - period_ns)
    missed = np.clip(np.rint(gaps / period_ns) - 1, 0, None).sum()
    result = {
        'achieved_rate_hz': (controller.size - 1) / ((controller[-1] - controller[0]) / 1e9),
        'period_error_p50_pct': 100 * float(np.percentile(error, 50)) / period_ns,
        'period_error_p99_pct': 100 * float(np.percentile(error, 99)) / period_ns,
        'period_error_max_pct': 100 * float(error.max()) / period_ns,
        'missed_ticks_pct': 100 * float(missed) / (controller.size + missed),
        'worst_node_missed_ticks_pct': 0.0,
        'ticks': int(controller.size), 'missed_ticks': float(missed),
    }
    for name in logs:
        node_gaps = np.diff(ticks_of(name)).astype(float)
        node_missed = np.clip(np.rint(node_gaps / period_ns) - 1, 0, None).sum()
        result['worst_node_missed_ticks_pct'] = max(
            result['worst_node_missed_ticks_pct'],
            100 * float(node_missed) / (node_gaps.size + 1 + node_missed))
    # Sensor-to-actuation: from the plant having published y to the controller having
    # published the control computed from that y (matched by value).
    plant, ctrl = logs['plant'], logs['controller']
    published: dict[float, list[int]] = {}
    for value, at in zip(plant['output'], plant['published_ns']):
        published.setdefault(float(value), []).append(int(at))
    column = list(ctrl['inputs']).index('plant_output')
    latencies = []
    for used, started, done in zip(ctrl['used'][:, column], ctrl['started_ns'],
                                   ctrl['published_ns']):
        if not start <= started <= end or math.isnan(used):
            continue
        times = [t for t in published.get(float(used), ()) if t <= done]
        if times:
            latencies.append(done - max(times))
    lat = np.array(latencies, dtype=float) / 1e3
    result['latency_p50_us'] = float(np.percentile(lat, 50)) if lat.size else math.nan
    result['latency_p99_us'] = float(np.percentile(lat, 99)) if lat.size else math.nan
    result['latency_samples'] = int(lat.size)
    return result


def median_of(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """
    Return the median of each measurement over several runs (per key, also inside dicts).

    :param runs: the runs' results, with the same keys
    :return: the medians
    """
    first = runs[0]
    return {key: median_of([run[key] for run in runs]) if isinstance(first[key], dict)
            else statistics.median(float(run[key]) for run in runs) for key in first}


def values_of(runs: list[dict[str, Any]]) -> dict[str, list[float]]:
    """
    Return every run's value of each plain measurement (those not inside dicts).

    :param runs: the runs' results, with the same keys
    :return: the values by key, one per run
    """
    return {key: [float(run[key]) for run in runs] for key in runs[0]
            if not isinstance(runs[0][key], dict)}


def timing_path(directory: Path, namespace: str, name: str) -> Path:
    """
    Return the timing log file of one node of a loop.

    :param directory: where the logs go
    :param namespace: the loop's namespace (``'/'`` for the root)
    :param name: the node's name
    :return: ``NAME.npz`` in the root namespace, ``LOOP.NAME.npz`` in a loop's
    """
    prefix = namespace.strip('/').replace('/', '.')
    return directory / (f'{prefix}.{name}.npz' if prefix else f'{name}.npz')


def create_loop(context: Any, namespace: str, rate: float, directory: Path,
                trigger: str = 'timer', realtime: int = 0,
                nodes: Optional[dict[str, Any]] = None) -> dict[str, Any]:
    """
    Create one loop's four nodes in a namespace, phased, each keeping a timing log.

    :param context: the rclpy context the nodes run in
    :param namespace: the loop's namespace (``'/'`` for the root)
    :param rate: sample rate, Hz
    :param directory: where the timing logs go (see :func:`timing_path`)
    :param trigger: the controller's ``trigger`` (timer or input)
    :param realtime: the nodes' ``realtime_priority`` (with ``lock_memory``); 0: none
    :param nodes: filled with the nodes as they are created (so that a caller can close those
        created before one failed); None: a new dict
    :return: the nodes by name
    """
    from rclpy.parameter import Parameter
    from direct_str_ros.tools.scenario import NODES

    phase = offsets(rate, trigger)
    nodes = {} if nodes is None else nodes
    for name, node_class in NODES.items():
        extra = [Parameter('trigger', value=trigger)] if name == 'controller' else []
        if realtime:
            extra += [Parameter('realtime_priority', value=realtime),
                      Parameter('lock_memory', value=True)]
        nodes[name] = node_class(context=context, namespace=namespace, parameter_overrides=[
            Parameter('rate_hz', value=rate), Parameter('tick_offset', value=phase[name]),
            Parameter('timing_log', value=str(timing_path(directory, namespace, name))),
            *extra])
    return nodes


def run_loops_one_process(rate: float, duration: float, executor: str, directory: Path,
                          namespaces: tuple[str, ...] = ('/',), trigger: str = 'timer',
                          realtime: int = 0) -> dict[str, Any]:
    """
    Run complete loops, one per namespace, in this process's one executor on wall-clock time.

    :param rate: sample rate, Hz
    :param duration: measured seconds (after one second of warm-up)
    :param executor: the executor name
    :param directory: where the timing logs go (see :func:`timing_path`)
    :param namespaces: one loop in each
    :param trigger: the controller's ``trigger`` (timer or input)
    :param realtime: the nodes' ``realtime_priority`` (with ``lock_memory``); 0: none
    :return: ``logs`` (by namespace, by node), ``window`` (monotonic ns),
        ``cpu_process_s_per_s``, ``cpu_callbacks_s_per_s`` (by namespace, by node)
    """
    import rclpy
    from rclpy.context import Context
    from direct_str_ros.nodes.executors import close_all, create_executor, spin
    from direct_str_ros.nodes.realtime import normal_scheduling
    from direct_str_ros.nodes.tick_log import load

    context = Context()
    rclpy.init(context=context, args=[])
    loops: dict[str, dict[str, Any]] = {}
    executor_ = None
    try:
        for namespace in namespaces:
            loops[namespace] = {}
            create_loop(context, namespace, rate, directory, trigger, realtime,
                        loops[namespace])
        executor_ = create_executor(executor, context)
        for nodes in loops.values():
            for node in nodes.values():
                executor_.add_node(node)
        progress = loops[namespaces[0]]['controller'].progress_future

        def spin_for(duration: float) -> None:
            # As run_node spins: until a controller's progress future, checking between.
            end = time.monotonic() + duration
            spin(executor_, context, progress, until=lambda: time.monotonic() >= end)

        def callbacks_cpu() -> dict[str, dict[str, int]]:
            return {namespace: {name: node.tick_log.callback_cpu_ns
                                for name, node in nodes.items()}
                    for namespace, nodes in loops.items()}

        spin_for(1.0)
        cpu0, callbacks0, window0 = time.process_time(), callbacks_cpu(), time.monotonic_ns()
        spin_for(duration)
        cpu1, callbacks1, window1 = time.process_time(), callbacks_cpu(), time.monotonic_ns()
    finally:
        close_all(context, executor_, [node for nodes in loops.values()
                                       for node in nodes.values()])
        if realtime:  # the nodes made every thread of this process real-time: back to normal
            normal_scheduling()
    span = (window1 - window0) / 1e9
    return {
        'logs': {namespace: {name: load(timing_path(directory, namespace, name))
                             for name in nodes} for namespace, nodes in loops.items()},
        'window': (window0, window1), 'cpu_process_s_per_s': (cpu1 - cpu0) / span,
        # Per node: the thread time of its own callbacks; the executor and DDS are the rest
        # of the process's time.
        'cpu_callbacks_s_per_s': {
            namespace: {name: (callbacks1[namespace][name] - callbacks0[namespace][name])
                        / 1e9 / span for name in nodes}
            for namespace, nodes in loops.items()}}


def bench_wall_one_process(rate: float, duration: float, executor: str,
                           directory: Path, trigger: str = 'timer',
                           realtime: int = 0) -> dict[str, Any]:
    """
    Run the four nodes in one process on wall-clock time and measure the loop.

    :param rate: sample rate, Hz
    :param duration: measured seconds (after one second of warm-up)
    :param executor: the executor name
    :param directory: where the timing logs go
    :param trigger: the controller's ``trigger`` (timer or input)
    :param realtime: the nodes' ``realtime_priority`` (with ``lock_memory``); 0: none
    :return: the loop's metrics, CPU per node, offsets used
    """
    run = run_loops_one_process(rate, duration, executor, directory, ('/',), trigger,
                                realtime)
    result = loop_metrics(run['logs']['/'], run['window'], rate)
    result['cpu_process_s_per_s'] = run['cpu_process_s_per_s']
    result['cpu_callbacks_s_per_s'] = run['cpu_callbacks_s_per_s']['/']
    result['controller_offset_us'] = offsets(rate, trigger)['controller'] * 1e6
    return result


def measure_processes(processes: dict[str, Any], topics: tuple[str, ...],
                      duration: float) -> tuple[tuple[int, int], dict[str, float]]:
    """
    Measure running node processes over a window, then stop them (their timing logs written).

    :param processes: the processes by name
    :param topics: data topics that must have a sample before the warm-up starts
    :param duration: measured seconds (after the samples flow and one second of warm-up)
    :return: the window (monotonic ns) and each process's CPU seconds per second in it
    :raises RuntimeError: if a process exited, or no sample came in time
    """
    try:
        # start-up (imports, discovery), then one second of warm-up; not measured
        wait_for_samples(topics, processes, 120.0)
        time.sleep(1.0)
        for name, process in processes.items():
            if process.poll() is not None:
                raise RuntimeError(f'{name} exited: {process.stdout.read()}')
        cpu0 = {name: process_cpu_seconds(p.pid) for name, p in processes.items()}
        window0 = time.monotonic_ns()
        time.sleep(duration)
        window1 = time.monotonic_ns()
        cpu1 = {name: process_cpu_seconds(p.pid) for name, p in processes.items()}
    finally:
        stop(list(processes.values()))
    span = (window1 - window0) / 1e9
    return (window0, window1), {name: (cpu1[name] - cpu0[name]) / span for name in processes}


def bench_wall_processes(rate: float, duration: float, executor: str,
                         directory: Path, trigger: str = 'timer',
                         realtime: int = 0) -> dict[str, Any]:
    """
    Run one process per node on wall-clock time and measure the loop.

    :param rate: sample rate, Hz
    :param duration: measured seconds (after the nodes run and one second of warm-up)
    :param executor: the executor every process spins with
    :param directory: where the timing logs go
    :param trigger: the controller's ``trigger`` (timer or input)
    :param realtime: the nodes' ``realtime_priority`` (with ``lock_memory``); 0: none
    :return: the loop's metrics, CPU per process, offsets used
    """
    from direct_str_ros.nodes.tick_log import load

    from direct_str_ros.tools.scenario import NODES

    phase = offsets(rate, trigger)
    processes = {name: start_node(
        name, '-p', f'rate_hz:={rate}', '-p', f'tick_offset:={phase[name]}',
        '-p', f'timing_log:={directory / (name + ".npz")}',
        *(('-p', f'trigger:={trigger}') if name == 'controller' else ()),
        *(('-p', f'realtime_priority:={realtime}', '-p', 'lock_memory:=true') if realtime
          else ()), executor=executor)
        for name in NODES}
    window, cpu = measure_processes(processes, ('plant_output', 'control'), duration)
    logs = {name: load(directory / f'{name}.npz') for name in processes}
    result = loop_metrics(logs, window, rate)
    result['cpu_process_s_per_s'] = cpu
    result['controller_offset_us'] = phase['controller'] * 1e6
    return result


def wait_for_samples(topics: tuple[str, ...], processes: dict[str, Any],
                     timeout: float) -> None:
    """
    Wait until a listener of its own has received a sample on every topic (nodes started).

    :param topics: the data topics
    :param processes: the node processes, by name (one that exits ends the wait)
    :param timeout: wall seconds at most
    :raises RuntimeError: if a process exited, or a topic had no sample in time
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64
    from direct_str_ros.nodes.executors import close_all
    from direct_str_ros.nodes.qos import data_qos

    context = Context()
    rclpy.init(context=context, args=[])
    node = executor = None
    seen: set[str] = set()
    try:
        node = Node('benchmark_start_watch', context=context)
        for topic in topics:
            node.create_subscription(Float64, topic, lambda _, topic=topic: seen.add(topic),
                                     data_qos(False, publisher=False))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + timeout
        while len(seen) < len(topics) and time.monotonic() < deadline:
            for name, process in processes.items():
                if process.poll() is not None:
                    raise RuntimeError(f'{name} exited: {process.stdout.read()}')
            executor.spin_once(timeout_sec=0.1)
    finally:
        close_all(context, executor, [node] if node is not None else [])
    if len(seen) < len(topics):
        missing = sorted(set(topics) - seen)
        raise RuntimeError(f'no sample on {missing} within {timeout:g} s of the start')


# -- fleets ----------------------------------------------------------------------------------

#: The loop counts the fleet section measures unless ``--fleet-sizes`` names others.
DEFAULT_FLEET_SIZES = (1, 2, 4, 8, 12, 16)
#: The most loops ``--fleet-sizes`` takes (four nodes each; one process each in one mode).
FLEET_MAX_LOOPS = 64
#: A fleet holds its rate while fewer than this percentage of its controllers' ticks are
#: missed (issue 16's figure).
FLEET_MISSED_LIMIT_PCT = 0.1
#: The program a process of one loop runs: :func:`serve_loop` with its arguments.
LOOP_PROGRAM = ('import sys; from direct_str_ros.tools.benchmark import serve_loop; '
                'sys.exit(serve_loop(*sys.argv[1:]))')


def fleet_namespaces(loops: int) -> tuple[str, ...]:
    """
    Return the namespaces of a fleet's loops, as ``run_scenario``'s loops are named.

    :param loops: how many
    :return: ``('/loop_1', ..., '/loop_N')``
    """
    return tuple(f'/loop_{index}' for index in range(1, loops + 1))


def starved_loop(ticks: int, window: tuple[int, int], rate: float) -> dict[str, Any]:
    """
    Return the metrics of a loop whose controller ticked fewer than twice in the window.

    :func:`loop_metrics` needs two ticks for a period; such a loop missed every tick of the
    window but those it ran, and has no period error or latency.

    :param ticks: the controller's ticks in the window (0 or 1)
    :param window: ``(start, end)`` monotonic nanoseconds
    :param rate: the nominal rate, Hz
    :return: the keys of :func:`loop_metrics`
    """
    expected = max(ticks, round((window[1] - window[0]) / 1e9 * rate))
    missed = expected - ticks
    pct = 100.0 * missed / expected if expected else 0.0
    return {'achieved_rate_hz': 0.0, 'period_error_p50_pct': math.nan,
            'period_error_p99_pct': math.nan, 'period_error_max_pct': math.nan,
            'missed_ticks_pct': pct, 'worst_node_missed_ticks_pct': pct, 'ticks': ticks,
            'missed_ticks': float(missed), 'latency_p50_us': math.nan,
            'latency_p99_us': math.nan, 'latency_samples': 0}


def fleet_metrics(logs: dict[str, dict[str, dict[str, np.ndarray]]], window: tuple[int, int],
                  rate: float) -> dict[str, Any]:
    """
    Compute a fleet's timing, each loop from its own nodes' timing logs.

    Each loop's :func:`loop_metrics` (``per_loop``), and over the fleet: the missed ticks of
    all loops' controllers together (``missed_ticks_pct``), the worst loop's missed ticks,
    the worst node's, the worst loop's p99 period error and p99 latency, the median of the
    loops' p50 latencies, and how many loops' controllers ticked in the window.

    :param logs: by loop namespace, each node's log (see :mod:`~direct_str_ros.tick_log`)
    :param window: ``(start, end)`` monotonic nanoseconds
    :param rate: the nominal rate, Hz
    :return: the fleet's figures and ``per_loop``
    """
    per_loop = {}
    for namespace, loop_logs in logs.items():
        started = loop_logs['controller']['started_ns']
        ticks = int(((started >= window[0]) & (started <= window[1])).sum())
        per_loop[namespace] = (loop_metrics(loop_logs, window, rate) if ticks >= 2
                               else starved_loop(ticks, window, rate))
    loops = list(per_loop.values())

    def finite(key: str) -> list[float]:
        return [loop[key] for loop in loops if math.isfinite(loop[key])]

    def worst(key: str) -> float:
        return max(finite(key), default=math.nan)

    missed = sum(loop['missed_ticks'] for loop in loops)
    expected = missed + sum(loop['ticks'] for loop in loops)
    p50 = finite('latency_p50_us')
    return {'loops': len(loops), 'loops_ticked': sum(loop['ticks'] > 0 for loop in loops),
            'ticks': sum(loop['ticks'] for loop in loops), 'missed_ticks': missed,
            'missed_ticks_pct': 100.0 * missed / expected if expected else math.nan,
            'worst_loop_missed_ticks_pct': worst('missed_ticks_pct'),
            'worst_node_missed_ticks_pct': worst('worst_node_missed_ticks_pct'),
            'period_error_p99_pct': worst('period_error_p99_pct'),
            'latency_p50_us': statistics.median(p50) if p50 else math.nan,
            'latency_p99_us': worst('latency_p99_us'), 'per_loop': per_loop}


def largest_fleet(missed_pct: dict[int, float],
                  limit: float = FLEET_MISSED_LIMIT_PCT) -> int:
    """
    Return the largest fleet that holds its rate: every size up to it under ``limit``.

    The sizes are taken in increasing order and the first one at or above the limit (or not
    measured: NaN) ends the search, so a size that passes by chance after a failing one does
    not count.

    :param missed_pct: the missed ticks (percent) by number of loops
    :param limit: the percentage a fleet must stay under
    :return: the number of loops, 0 if even the smallest fleet missed too many
    """
    largest = 0
    for loops in sorted(missed_pct):
        if not missed_pct[loops] < limit:
            break
        largest = loops
    return largest


def _clear_logs(directory: Path, namespaces: tuple[str, ...]) -> None:
    """Remove the timing logs of an earlier run, so that a log not written is not read."""
    from direct_str_ros.tools.scenario import NODES
    for namespace in namespaces:
        for name in NODES:
            timing_path(directory, namespace, name).unlink(missing_ok=True)


def bench_fleet_one_process(loops: int, rate: float, duration: float, executor: str,
                            directory: Path, trigger: str = 'timer',
                            realtime: int = 0) -> dict[str, Any]:
    """
    Run a fleet of complete loops, each in its namespace, in one process and one executor.

    :param loops: the number of loops (namespaces ``/loop_1`` ...)
    :param rate: sample rate, Hz
    :param duration: measured seconds (after one second of warm-up)
    :param executor: the executor name
    :param directory: where the timing logs go (see :func:`timing_path`)
    :param trigger: the controllers' ``trigger``
    :param realtime: the nodes' ``realtime_priority`` (with ``lock_memory``); 0: none
    :return: :func:`fleet_metrics`, the process's ``cpu_s_per_s`` and the ``window_ns``
    """
    namespaces = fleet_namespaces(loops)
    _clear_logs(directory, namespaces)
    run = run_loops_one_process(rate, duration, executor, directory, namespaces, trigger,
                                realtime)
    result = fleet_metrics(run['logs'], run['window'], rate)
    result['cpu_s_per_s'] = run['cpu_process_s_per_s']
    result['window_ns'] = run['window']
    return result


def serve_loop(namespace: str, rate: str, executor: str, directory: str,
               trigger: str = 'timer', realtime: str = '0') -> int:
    """
    Run one loop's four nodes in this process until Ctrl-C (SIGINT), as ``run_node`` runs one.

    The program of a process of :func:`bench_fleet_processes` (:data:`LOOP_PROGRAM`); the
    timing logs are written when the nodes are destroyed.

    :param namespace: the loop's namespace
    :param rate: sample rate, Hz (as text)
    :param executor: the executor name
    :param directory: where the timing logs go
    :param trigger: the controller's ``trigger``
    :param realtime: the nodes' ``realtime_priority`` (as text); 0: none
    :return: the exit code, 0
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    from direct_str_ros.nodes.executors import (close_all, create_executor,
                                                handle_interrupts, quiet_interrupts, spin)

    quiet_interrupts()
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    context = rclpy.get_default_context()
    nodes: dict[str, Any] = {}
    executor_ = None
    try:
        create_loop(context, namespace, float(rate), Path(directory), trigger, int(realtime),
                    nodes)
        executor_ = create_executor(executor, context)
        for node in nodes.values():
            executor_.add_node(node)
        handle_interrupts(executor_, context)
        spin(executor_, context, nodes['controller'].progress_future)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: B902 (only to tell Ctrl-C during the start from a failure)
        if context.ok():
            raise
    finally:
        close_all(context, executor_, list(nodes.values()))
    return 0


def start_loop(namespace: str, rate: float, executor: str, directory: Path,
               trigger: str = 'timer', realtime: int = 0) -> subprocess.Popen:
    """
    Start one loop's four nodes in a process of their own (:func:`serve_loop`).

    :param namespace: the loop's namespace
    :param rate: sample rate, Hz
    :param executor: the executor the process spins with
    :param directory: where the timing logs go
    :param trigger: the controller's ``trigger``
    :param realtime: the nodes' ``realtime_priority``; 0: none
    :return: the process, its stdout and stderr together as text
    """
    return subprocess.Popen(
        [sys.executable, '-c', LOOP_PROGRAM, namespace, repr(float(rate)), executor,
         str(directory), trigger, str(realtime)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def bench_fleet_processes(loops: int, rate: float, duration: float, executor: str,
                          directory: Path, trigger: str = 'timer',
                          realtime: int = 0) -> dict[str, Any]:
    """
    Run a fleet of complete loops, each in its namespace and in a process of its own.

    :param loops: the number of loops (namespaces ``/loop_1`` ...), and of processes
    :param rate: sample rate, Hz
    :param duration: measured seconds (after every loop's samples flow and one second of
        warm-up)
    :param executor: the executor every process spins with
    :param directory: where the timing logs go (see :func:`timing_path`)
    :param trigger: the controllers' ``trigger``
    :param realtime: the nodes' ``realtime_priority`` (with ``lock_memory``); 0: none
    :return: :func:`fleet_metrics`, ``cpu_s_per_s`` of the processes together and the
        ``window_ns``
    """
    from direct_str_ros.nodes.tick_log import load
    from direct_str_ros.tools.scenario import NODES

    namespaces = fleet_namespaces(loops)
    _clear_logs(directory, namespaces)
    processes: dict[str, subprocess.Popen] = {}
    try:
        for namespace in namespaces:
            processes[namespace] = start_loop(namespace, rate, executor, directory, trigger,
                                              realtime)
    except OSError:  # a process could not be started: stop those that were
        stop(list(processes.values()))
        raise
    topics = tuple(f"{namespace.strip('/')}/{topic}" for namespace in namespaces
                   for topic in ('plant_output', 'control'))
    window, cpu = measure_processes(processes, topics, duration)
    logs = {namespace: {name: load(timing_path(directory, namespace, name)) for name in NODES}
            for namespace in namespaces}
    result = fleet_metrics(logs, window, rate)
    result['cpu_s_per_s'] = sum(cpu.values())
    result['window_ns'] = window
    return result


#: The fleet section's ways of running N loops: ``(nodes, executor, function)``.
FLEET_MODES = (('one process', 'events', bench_fleet_one_process),
               ('one process', 'single', bench_fleet_one_process),
               ('one per loop', 'events', bench_fleet_processes))


def bench_fleet(sizes: list[int], rate: float, duration: float, repeats: int,
                directory: Path, realtime: int = 0) -> dict[str, Any]:
    """
    Measure fleets of each size in every way of :data:`FLEET_MODES`, ``repeats`` times each.

    :param sizes: the numbers of loops, increasing
    :param rate: sample rate, Hz
    :param duration: measured seconds of each run
    :param repeats: runs of each fleet
    :param directory: where the timing logs go
    :param realtime: the nodes' ``realtime_priority``; 0: none
    :return: ``rows`` (one per way and size: medians, ``run_values``, ``per_loop``) and
        ``largest`` (per way: :func:`largest_fleet` of the medians as ``loops``, of each run
        as ``runs``, and ``held_by``: the first size that failed, or None)
    """
    rows, largest = [], []
    for mode, executor, function in FLEET_MODES:
        group = []
        for loops in sizes:
            runs = []
            for index in range(repeats):
                log(f'fleet, {mode}, {executor}, {loops} loops at {rate:g} Hz: run '
                    f'{index + 1}/{repeats}')
                run = function(loops, rate, duration, executor, directory, 'timer', realtime)
                del run['window_ns']
                runs.append(run)
            row = median_of(runs)
            row.update({'mode': mode, 'executor': executor, 'loops': loops, 'rate_hz': rate,
                        'runs': len(runs), 'run_values': values_of(runs)})
            group.append(row)
        rows += group
        loops = largest_fleet({row['loops']: row['missed_ticks_pct'] for row in group})
        failed = next((row for row in group if row['loops'] > loops), None)
        largest.append({
            'mode': mode, 'executor': executor, 'loops': loops,
            'runs': [largest_fleet({row['loops']: row['run_values']['missed_ticks_pct'][run]
                                    for row in group}) for run in range(repeats)],
            'largest_measured': loops == max(sizes),
            'held_by': None if failed is None else {
                key: failed[key] for key in ('loops', 'missed_ticks_pct', 'cpu_s_per_s')}})
    return {'rate_hz': rate, 'duration_s': duration, 'sizes': list(sizes), 'trigger': 'timer',
            'limit_pct': FLEET_MISSED_LIMIT_PCT, 'repeat': repeats, 'rows': rows,
            'largest': largest}


def fleet_markdown(fleet: dict[str, Any]) -> list[str]:
    """
    Format the fleet section as a Markdown table and its headline line.

    :param fleet: :func:`bench_fleet`'s result
    :return: the lines
    """
    rate, limit = fleet['rate_hz'], fleet['limit_pct']
    lines = [f'## Fleets: N loops at {rate:g} Hz on wall-clock time', '',
             'Each loop its four nodes in its namespace (`/loop_1`, ...), the controller '
             '`tick_offset` after the plant; all loops in one process and one executor, or '
             f"one process per loop; {fleet['duration_s']:g} s measured per run. Missed "
             "ticks: all loops' controllers together, median (min-max) of "
             f"{fleet['repeat']} runs, and the worst loop's; period error p99: the worst "
             "loop's (% of the period); latency (plant published y to controller published "
             "u): the median loop's p50 and the worst loop's p99; CPU: seconds per second of "
             'the process, or of all loop processes together.', '',
             '| nodes | executor | loops | missed % | worst loop missed % | period error p99 '
             '% | latency p50 / p99 us | CPU s/s |',
             '| --- | --- | --- | --- | --- | --- | --- | --- |']
    for row in fleet['rows']:
        missed = _cell(spread(row['run_values']['missed_ticks_pct']), 2)
        lines.append(
            f"| {row['mode']} | {row['executor']} | {row['loops']} | {missed} | "
            f"{row['worst_loop_missed_ticks_pct']:.2f} | {row['period_error_p99_pct']:.1f} | "
            f"{row['latency_p50_us']:.0f} / {row['latency_p99_us']:.0f} | "
            f"{row['cpu_s_per_s']:.2f} |")
    parts = []
    for best in fleet['largest']:
        text = (f"{best['mode']}, {best['executor']}: {best['loops']} "
                f"loop{'' if best['loops'] == 1 else 's'}")
        held = best['held_by']
        if best['largest_measured']:
            text += ' (the largest measured)'
        elif held is not None:
            text += (f" (at {held['loops']}: {held['missed_ticks_pct']:.2f}% missed, CPU "
                     f"{held['cpu_s_per_s']:.2f} s/s)")
        parts.append(text)
    lines += ['', f'**The largest fleet under {limit:g}% missed ticks at {rate:g} Hz** (every '
              'fleet up to it under the limit, medians): ' + '; '.join(parts) + '.', '']
    return lines


# -- sweep and soak --------------------------------------------------------------------------

def bench_sweep(runs_per_axis: int, directory: Path, repeats: int = 1) -> dict[str, Any]:
    """
    Time the ``sweep`` command as a user starts it: the lesson's study over a gamma grid.

    :param runs_per_axis: values of gamma_y and of gamma_r (runs: its square)
    :param directory: where the sweep writes
    :param repeats: how many times the command runs (medians; every run in ``run_values``)
    :return: runs, workers, the command's wall time, the time of the runs alone, and one
        compiled run on one core
    """
    from direct_str_ros.offline import compiled_loop
    from direct_str_ros.offline.sampled_loop import Scenario
    from direct_str_ros.tools.sweep import run_summary
    command = [str(Path(sys.executable).parent / 'sweep'),
               '--vary', f'controller.gamma_y=0.5:5:{runs_per_axis}',
               '--vary', f'controller.gamma_r=0.5:5:{runs_per_axis}',
               '--output-dir', str(directory), '--quiet', '--no-plot']
    subprocess.run(command[:3] + ['--vary', 'controller.gamma_r=1', '--output-dir',
                                  str(directory), '--quiet', '--no-plot'],
                   check=True, capture_output=True, timeout=600)  # compiled into the cache
    walls, runs_walls = [], []
    for _ in range(repeats):
        start = time.monotonic()
        subprocess.run(command, check=True, capture_output=True, timeout=1800)
        walls.append(time.monotonic() - start)
        summary = json.loads((directory / 'sweep.json').read_text())
        runs_walls.append(summary['wall_seconds'])
    ones = [seconds * 1e3 for seconds in run_times(lambda: run_summary(Scenario(), 25.0), 20)] \
        if compiled_loop.available() else [math.nan]
    return {'runs': summary['runs'], 'jobs': summary['jobs'],
            'command_wall_s': statistics.median(walls),
            'runs_wall_s': statistics.median(runs_walls),
            'one_run_one_core_ms': statistics.median(ones),
            'run_values': {'command_wall_s': walls, 'runs_wall_s': runs_walls,
                           'one_run_one_core_ms': ones}}


def bench_commands(command: list[str], repeats: int, directory: Path) -> dict[str, Any]:
    """
    Time ``run_scenario`` as a user starts it against a reference program's command.

    Both are whole commands (interpreter start, imports, the run, CSV and figure), best of
    ``repeats``, each in a fresh directory.

    :param command: the reference program's command line (the lesson's program)
    :param repeats: runs of each
    :param directory: where they run
    :return: both best times and their ratio
    """
    def best(line: list[str], name: str) -> list[float]:
        times = []
        for index in range(repeats):
            where = directory / f'{name}_{index}'
            where.mkdir()
            start = time.monotonic()
            subprocess.run(line, cwd=where, check=True, capture_output=True, timeout=600,
                           env=dict(os.environ, MPLBACKEND='Agg'))
            times.append(time.monotonic() - start)
        return times
    scenario = best([str(Path(sys.executable).parent / 'run_scenario'), '--quiet'],
                    'run_scenario')
    lesson = best(command, 'lesson')
    return {'run_scenario_s': min(scenario), 'lesson_program_s': min(lesson),
            'ratio': min(scenario) / min(lesson),
            'run_values': {'run_scenario_s': scenario, 'lesson_program_s': lesson,
                           'ratio': [a / b for a, b in zip(scenario, lesson)]}}


def rss_megabytes(pid: int) -> float:
    """
    Return the resident memory of a process.

    :param pid: the process id
    :return: VmRSS in MiB
    """
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return math.nan


def bench_soak(duration: float, rate: float, sample_every: float = 10.0) -> dict[str, Any]:
    """
    Run the four nodes as processes on wall-clock time for a long time; watch memory and rate.

    Resident memory of each process every ``sample_every`` seconds, and each node's achieved
    tick rate from its ``tick rate`` status on /diagnostics (once a second), so nothing the
    benchmark adds to the nodes (a timing log) grows with the run.

    :param duration: seconds
    :param rate: sample rate, Hz
    :param sample_every: seconds between memory samples, and the window of the missed ticks
    :return: the series and the verdicts: memory growth after the first minute, the worst
        window's missed ticks
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from direct_str_ros.nodes.executors import close_all
    from direct_str_ros.tools.scenario import NODES

    processes = {name: start_node(name, '-p', f'rate_hz:={rate}', '-r', '__ns:=/soak')
                 for name in NODES}
    rates: dict[str, list[tuple[float, float]]] = {name: [] for name in NODES}
    memory: dict[str, list[float]] = {name: [] for name in NODES}
    times: list[float] = []
    context = Context()
    rclpy.init(context=context, args=[])
    node = executor = None
    try:
        node = Node('soak_watch', context=context)
        start = time.monotonic()

        def keep(message: DiagnosticArray) -> None:
            for status in message.status:
                owner, _, task = status.name.partition(': ')
                name = owner.rsplit('/', 1)[-1]
                if task == 'tick rate' and name in rates and owner.startswith('soak/'):
                    values = {pair.key: pair.value for pair in status.values}
                    if 'achieved_rate_hz' in values:
                        rates[name].append((time.monotonic() - start,
                                            float(values['achieved_rate_hz'])))
        node.create_subscription(DiagnosticArray, '/diagnostics', keep, 100)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        next_sample = start
        while time.monotonic() - start < duration:
            for name, process in processes.items():
                if process.poll() is not None:
                    raise RuntimeError(f'{name} exited during the soak: {process.stdout.read()}')
            if time.monotonic() >= next_sample:
                times.append(time.monotonic() - start)
                for name, process in processes.items():
                    memory[name].append(rss_megabytes(process.pid))
                next_sample += sample_every
                if len(times) % 6 == 1:
                    log(f'soak: {times[-1]:.0f} / {duration:g} s')
            executor.spin_once(timeout_sec=0.1)
    finally:
        close_all(context, executor, [node] if node is not None else [])
        stop(list(processes.values()))
    result: dict[str, Any] = {'rate_hz': rate, 'duration_s': duration, 'times_s': times,
                              'rss_mib': memory, 'growth_after_first_minute_pct': {},
                              'worst_window_missed_pct': {}, 'achieved_rate_hz': {}}
    after = [i for i, t in enumerate(times) if t >= 60.0]
    for name in NODES:
        if after:
            first, last = memory[name][after[0]], memory[name][-1]
            result['growth_after_first_minute_pct'][name] = 100.0 * (last - first) / first
        series = rates[name]
        result['achieved_rate_hz'][name] = [value for _, value in series]
        worst = 0.0
        for window_start in np.arange(0.0, duration, sample_every):
            window = [value for at, value in series
                      if window_start <= at < window_start + sample_every]
            if window:
                worst = max(worst, 100.0 * max(0.0, 1.0 - float(np.mean(window)) / rate))
        result['worst_window_missed_pct'][name] = worst
    return result


# -- profile ---------------------------------------------------------------------------------

def bench_profile(duration: float) -> list[dict[str, Any]]:
    """
    Profile a short lockstep run in one process (EventsExecutor); return the top functions.

    :param duration: simulated seconds at 500 Hz
    :return: the 12 functions with the most own time
    """
    from direct_str_ros.tools.scenario import run_nodes
    profile = cProfile.Profile()
    profile.enable()
    run_nodes({}, duration, 500.0)
    profile.disable()
    stats = pstats.Stats(profile, stream=io.StringIO())
    total = sum(entry[2] for entry in stats.stats.values())
    rows = []
    for (filename, line, function), entry in sorted(
            stats.stats.items(), key=lambda item: -item[1][2])[:12]:
        where = function if filename == '~' else f'{Path(filename).name}:{line} {function}'
        rows.append({'function': where, 'calls': entry[1], 'own_s': entry[2],
                     'cumulative_s': entry[3], 'own_pct': 100 * entry[2] / total})
    return rows


def bench_hop(hops: int, repeats: int = 1) -> dict[str, Any]:
    """
    Measure one DDS hop in one process: a Float64 published and its callback run.

    Two nodes in one EventsExecutor play ping-pong with the QoS of a lockstep run; each
    callback publishes the next message. A lockstep tick is made of such hops (every data
    sample to each subscriber, /clock to every node), so their cost is the floor of a tick.

    :param hops: messages in all, per run
    :param repeats: runs of the ping-pong (medians; every run in ``run_values``)
    :return: microseconds per hop, and of a bare publish
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from std_msgs.msg import Float64
    from direct_str_ros.nodes.executors import close_all, create_executor
    from direct_str_ros.nodes.qos import data_qos

    context = Context()
    rclpy.init(context=context, args=[])
    nodes, executor = [], None
    try:
        ping, pong = Node('hop_ping', context=context), Node('hop_pong', context=context)
        nodes += [ping, pong]
        to_pong = ping.create_publisher(Float64, 'hop_a', data_qos(True, publisher=True))
        to_ping = pong.create_publisher(Float64, 'hop_b', data_qos(True, publisher=True))
        count = [0]
        message = Float64()

        def bounce(publisher):
            def callback(received: Float64) -> None:
                count[0] += 1
                if count[0] < hops:
                    message.data = received.data + 1.0
                    publisher.publish(message)
            return callback
        pong.create_subscription(Float64, 'hop_a', bounce(to_ping),
                                 data_qos(True, publisher=False))
        ping.create_subscription(Float64, 'hop_b', bounce(to_pong),
                                 data_qos(True, publisher=False))
        executor = create_executor('events', context)
        for node in nodes:
            executor.add_node(node)
        deadline = time.monotonic() + 30.0
        while (to_pong.get_subscription_count() == 0 or to_ping.get_subscription_count() == 0) \
                and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        hop_runs = []
        for _ in range(repeats):
            count[0] = 0
            start = time.perf_counter()
            to_pong.publish(message)
            deadline = time.monotonic() + 120.0
            while count[0] < hops and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
            hop_runs.append((time.perf_counter() - start) / max(count[0], 1) * 1e6)
        bare_runs = [seconds / 1000 * 1e6 for seconds in run_times(
            lambda: [to_pong.publish(message) for _ in range(1000)], max(repeats, 3))]
    finally:
        close_all(context, executor, nodes)
    return {'hops': count[0], 'hop_us': statistics.median(hop_runs),
            'publish_us': statistics.median(bare_runs),
            'run_values': {'hop_us': hop_runs, 'publish_us': bare_runs}}


# -- comparison ------------------------------------------------------------------------------

#: The wall-clock loop's figures compared, and which way is better.
WALL_FIGURES = {'achieved_rate_hz': 'higher', 'period_error_p99_pct': 'lower',
                'missed_ticks_pct': 'lower', 'latency_p50_us': 'lower',
                'latency_p99_us': 'lower'}
#: A fleet's figures compared, and which way is better.
FLEET_FIGURES = {'missed_ticks_pct': 'lower', 'period_error_p99_pct': 'lower',
                 'latency_p50_us': 'lower', 'latency_p99_us': 'lower'}
#: Per-tick counts are compared at this resolution (their last digits are the run's edges).
COUNT_DIGITS = 2


def figures(results: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """
    Return every figure of a benchmark result that a comparison judges, with its runs.

    Reads this version's results (``run_values``, budgets' ``runs``) and earlier ones, which
    stored most figures as one summary value (a median or a best run) without its runs:
    such a figure is ``summary_only``.

    :param results: a benchmark result, as :func:`main` writes it
    :return: by name: ``runs`` (one value per run), ``better`` (``'lower'`` or
        ``'higher'``), ``summary_only``
    """
    found: dict[str, dict[str, Any]] = {}

    def add(name: str, values: Any, better: str = 'lower', summary_only: bool = False,
            digits: Optional[int] = None) -> None:
        runs = [float(value) for value in values if value is not None]
        if digits is not None:
            runs = [round(value, digits) for value in runs]
        if runs:
            found[name] = {'runs': runs, 'better': better, 'summary_only': summary_only}

    def section_figure(section: dict[str, Any], key: str, name: str,
                       better: str = 'lower') -> None:
        values = (section.get('run_values') or {}).get(key)
        if values:
            add(name, values, better)
        elif section.get(key) is not None:
            add(name, [section[key]], better, summary_only=True)

    core = results.get('core') or {}
    for key, label in (('controller_tick_us', 'one controller tick, us'),
                       ('offline_run_s', 'offline loop, s'),
                       ('compiled_run_s', 'compiled loop, s'),
                       ('lesson_run_s', "the lesson's program, s (the machine's speed)")):
        section_figure(core, key, f'core: {label}')
    for row in results.get('lockstep') or []:
        add(f"lockstep, {row['mode']}, {row['executor']}: wall s",
            row.get('runs') or [row['wall_s']], summary_only=not row.get('runs'))
    commands = results.get('commands') or {}
    for key, label in (('run_scenario_s', 'run_scenario s'),
                       ('lesson_program_s', "the lesson's program s"),
                       ('ratio', 'ratio')):
        section_figure(commands, key, f'commands: {label}')
    for row in results.get('wall') or []:
        where = (f"wall, {row['mode']}, {row['executor']}, {row.get('trigger', 'timer')}, "
                 f"{row['rate_hz']:g} Hz")
        for key, better in WALL_FIGURES.items():
            section_figure(row, key, f'{where}: {key}', better)
    fleet = results.get('fleet') or {}
    for row in fleet.get('rows') or []:
        where = (f"fleet, {row['mode']}, {row['executor']}, {row['loops']} loops, "
                 f"{row['rate_hz']:g} Hz")
        for key, better in FLEET_FIGURES.items():
            section_figure(row, key, f'{where}: {key}', better)
    for best in fleet.get('largest') or []:
        add(f"fleet, {best['mode']}, {best['executor']}, {fleet['rate_hz']:g} Hz: the "
            f"largest N under {fleet['limit_pct']:g}% missed ticks", best['runs'], 'higher')
    sweep = results.get('sweep') or {}
    for key in ('command_wall_s', 'runs_wall_s', 'one_run_one_core_ms'):
        if sweep.get('run_values'):
            section_figure(sweep, key, f'sweep: {key}')
        elif sweep.get(key) is not None:  # measured once
            add(f'sweep: {key}', [sweep[key]])
    hop = results.get('hop') or {}
    for key in ('hop_us', 'publish_us'):
        if hop.get('run_values'):
            section_figure(hop, key, f'hop: {key}')
        elif hop.get(key) is not None:  # measured once
            add(f'hop: {key}', [hop[key]])
    budget = results.get('budget')
    if budget:
        add('budget: the tick, us', budget['tick_us']['runs'])
        add('budget: outside the callbacks, us', budget['outside_us']['runs'])
        for name, node in budget['nodes'].items():
            for part, value in node['parts_us'].items():
                add(f'budget, {name}: {part} us', value['runs'])
            add(f'budget, {name}: sum us', node['total_us']['runs'])
            for key in ('publications', 'deliveries'):
                add(f'budget, {name}: {key} per tick', node[key]['runs'],
                    digits=COUNT_DIGITS)
    return found


def verdict(old: dict[str, Any], new: dict[str, Any]) -> str:
    """
    Judge one figure: ``'worse'``, ``'better'``, ``'within spread'`` or ``'not judged'``.

    Worse means every new run is worse than every stored run (for a figure where lower is
    better: the new minimum above the stored maximum). If nothing changed, the runs of both
    sides are exchangeable, and so complete separation happens by chance with probability
    1 / C(n + m, n) for n and m runs (1 in 20 for 3 and 3, 1 in 252 for 5 and 5): the rule
    needs no assumption on the distribution of the noise. A side with fewer than two runs,
    or only a stored summary, has no spread to judge by.

    :param old: the stored figure (see :func:`figures`)
    :param new: this run's
    :return: the verdict
    """
    if old['summary_only'] or new['summary_only'] or len(old['runs']) < 2 or \
            len(new['runs']) < 2:
        return 'not judged'
    sign = 1.0 if new['better'] == 'lower' else -1.0
    old_runs = [sign * value for value in old['runs']]
    new_runs = [sign * value for value in new['runs']]
    if min(new_runs) > max(old_runs):
        return 'worse'
    if max(new_runs) < min(old_runs):
        return 'better'
    return 'within spread'


def compare(old: dict[str, Any], new: dict[str, Any]) -> list[dict[str, Any]]:
    """
    Compare two benchmark results figure by figure (the figures both have).

    :param old: the stored result
    :param new: this run's
    :return: one row per common figure: ``figure``, ``old`` and ``new`` (see
        :func:`figures`), ``verdict``
    """
    before, after = figures(old), figures(new)
    return [{'figure': name, 'old': before[name], 'new': figure,
             'verdict': verdict(before[name], figure),
             'every_run_worse': every_run_worse(before[name], figure)}
            for name, figure in after.items() if name in before]


def every_run_worse(old: dict[str, Any], new: dict[str, Any]) -> bool:
    """
    Tell whether every new run is worse than every stored value (for an unjudged figure).

    Said of a figure :func:`verdict` does not judge, so that a change is not silent.

    :param old: the stored figure
    :param new: this run's
    :return: True if so
    """
    sign = 1.0 if new['better'] == 'lower' else -1.0
    return min(sign * value for value in new['runs']) > \
        max(sign * value for value in old['runs'])


def _span(figure: dict[str, Any]) -> str:
    runs = figure['runs']
    if figure['summary_only']:
        return f'{runs[0]:.4g} (stored without its runs)'
    return (f'{min(runs):.4g} / {statistics.median(runs):.4g} / {max(runs):.4g} '
            f'({len(runs)})')


def comparison_markdown(rows: list[dict[str, Any]], old: dict[str, Any],
                        new: dict[str, Any], source: Path) -> str:
    """
    Format a comparison as a Markdown section ending with its verdict line.

    :param rows: :func:`compare`'s rows
    :param old: the stored result
    :param new: this run's
    :param source: the stored result's file
    :return: the section
    """
    before, after = (result.get('machine', {}) for result in (old, new))
    lines = [f"## Compared with {source} ({before.get('date', 'undated')})", '',
             'Each side: minimum / median / maximum of its runs (how many). A figure is '
             'worse when every run of this benchmark is worse than every stored run, better '
             'in the opposite case, otherwise within the run-to-run spread; one with a '
             'single value on a side (measured once, or stored without its runs) is shown, '
             'not judged.', '']
    for key in ('cpu', 'cores', 'system', 'python', 'rclpy', 'rmw'):
        if before.get(key) != after.get(key):
            lines += [f'Not the same {key}: stored {before.get(key)!r}, this run '
                      f"{after.get(key)!r}; a difference may be the machine's.", '']
    lines += ['| figure | stored | this run | median change | verdict |',
              '| --- | --- | --- | --- | --- |']
    for row in rows:
        old_median = statistics.median(row['old']['runs'])
        new_median = statistics.median(row['new']['runs'])
        change = f'{100 * (new_median - old_median) / abs(old_median):+.1f}%' \
            if old_median else 'n/a'
        verdict_text = row['verdict'] if row['verdict'] != 'worse' else '**worse**'
        if row['verdict'] == 'not judged' and row['every_run_worse']:
            verdict_text += ' (every run worse than the stored value)'
        lines.append(f"| {row['figure']} | {_span(row['old'])} | {_span(row['new'])} | "
                     f'{change} | {verdict_text} |')
    lines.append('')
    unmeasured = len(set(figures(old)) - set(figures(new)))
    if unmeasured:
        lines += [f'{unmeasured} stored figures were not measured in this run.', '']
    lines.append(verdict_line(rows))
    return '\n'.join(lines) + '\n'


def verdict_line(rows: list[dict[str, Any]]) -> str:
    """
    Say in one line whether a figure got worse beyond its run-to-run spread.

    :param rows: :func:`compare`'s rows
    :return: the line (it begins with ``WORSE:`` when one did); it also names the figures
        not judged whose every run is worse than the stored value
    """
    worse = [row['figure'] for row in rows if row['verdict'] == 'worse']
    judged = sum(row['verdict'] != 'not judged' for row in rows)
    unjudged = [row['figure'] for row in rows
                if row['verdict'] == 'not judged' and row['every_run_worse']]
    also = ('; not judged (no spread on a side), but every run worse than the stored value: '
            + '; '.join(unjudged)) if unjudged else ''
    if worse:
        return (f'WORSE: {len(worse)} of {judged} judged figures got worse beyond their '
                f"run-to-run spread: {'; '.join(worse)}{also}")
    return (f'No figure got worse beyond its run-to-run spread ({judged} judged, '
            f'{len(rows) - judged} not judged){also}.')


# -- report ----------------------------------------------------------------------------------

def markdown(results: dict[str, Any]) -> str:
    """
    Format the results as Markdown tables.

    :param results: what :func:`main` measured
    :return: the report
    """
    m = results['machine']
    lines = ['# direct_str_ros benchmark', '',
             f"{m['date']}; {m['cpu']}, {m['cores']} cores; {m['system']}; Python "
             f"{m['python']}; rclpy {m['rclpy']}; {m['rmw']}. Medians of "
             f"{results['repeat']} runs where repeated.", '']
    core = results.get('core')
    if core:
        lines += ['## Pure core', '', '| measurement | value |', '| --- | --- |',
                  '| one controller tick (`AdaptiveController.update`, as the node runs it) | '
                  f"{core['controller_tick_us']:.2f} us |",
                  '| offline sampled loop, 40 s at 500 Hz (20,000 ticks) | '
                  f"{core['offline_run_s'] * 1e3:.1f} ms |",
                  f"| {core['lesson_reference']}, 20,000 RK4 steps | "
                  f"{core['lesson_run_s'] * 1e3:.1f} ms |",
                  "| offline loop speed-up over the lesson's program | "
                  f"{core['speedup']:.1f}x |"]
        if core.get('compiled_run_s') is not None:
            lines += ['| compiled offline loop (`compiled_loop`, numba), same 40 s | '
                      f"{core['compiled_run_s'] * 1e3:.2f} ms |",
                      "| compiled loop speed-up over the lesson's program | "
                      f"{core['compiled_speedup']:.0f}x |"]
        lines.append('')
    lockstep = results.get('lockstep')
    if lockstep:
        lines += ['## Lockstep on simulated time (the study: 40 s at 500 Hz)', '',
                  '| nodes | executor | wall s | simulated s per wall s |',
                  '| --- | --- | --- | --- |']
        for row in lockstep:
            lines.append(f"| {row['mode']} | {row['executor']} | {row['wall_s']:.2f} | "
                         f"{row['real_time_factor']:.2f} |")
        lines.append('')
    budget = results.get('budget')
    if budget:
        lines += budget_markdown(budget)
    wall = results.get('wall')
    if wall:
        priority = wall[0].get('realtime_priority', 0)
        lines += ['## Wall-clock loop' + (f' (every node SCHED_FIFO {priority}, memory locked)'
                                          if priority else ''), '',
                  'Controller tick period error |actual - nominal| and missed ticks from the '
                  "controller's own log; latency from the plant having published y to the "
                  'controller having published the control computed from it; with trigger '
                  'timer the controller ticks `tick_offset` after the plant, with trigger '
                  'input on each plant sample. CPU: seconds per second of each node '
                  "process, or, in one process, of the whole process and of each node's own "
                  'callbacks.', '',
                  '| nodes | executor | trigger | rate Hz | achieved Hz | period error p50 / '
                  'p99 / max (% of period) | missed % (worst node) | latency p50 / p99 us | '
                  'offset us | CPU s/s |',
                  '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
        for row in wall:
            cpu = row['cpu_process_s_per_s']
            per_node = cpu if isinstance(cpu, dict) else row['cpu_callbacks_s_per_s']
            cpu_text = ', '.join(f"{name.split('_')[-1]} {value:.2f}"
                                 for name, value in per_node.items())
            if not isinstance(cpu, dict):
                cpu_text = f'process {cpu:.2f}: callbacks {cpu_text}'
            lines.append(
                f"| {row['mode']} | {row['executor']} | {row.get('trigger', 'timer')} | "
                f"{row['rate_hz']:g} | "
                f"{row['achieved_rate_hz']:.1f} | {row['period_error_p50_pct']:.1f} / "
                f"{row['period_error_p99_pct']:.1f} / {row['period_error_max_pct']:.1f} | "
                f"{row['missed_ticks_pct']:.2f} ({row['worst_node_missed_ticks_pct']:.2f}) | "
                f"{row['latency_p50_us']:.0f} / {row['latency_p99_us']:.0f} | "
                f"{row['controller_offset_us']:.0f} | {cpu_text} |")
        lines.append('')
    fleet = results.get('fleet')
    if fleet:
        lines += fleet_markdown(fleet)
    commands = results.get('commands')
    if commands:
        lines += ["## `run_scenario` as a user starts it, against the lesson's program", '',
                  'Whole commands, best of the runs: start, imports, the 40 s study, the CSV '
                  'and the figure.', '', '| run_scenario s | lesson program s | ratio |',
                  '| --- | --- | --- |',
                  f"| {commands['run_scenario_s']:.2f} | {commands['lesson_program_s']:.2f} | "
                  f"{commands['ratio']:.1f} |", '']
    sweep = results.get('sweep')
    if sweep:
        lines += ['## Sweep (`sweep`, the study over a grid of adaptation gains)', '',
                  '| runs | workers | command wall s | runs alone s | one run on one core ms |',
                  '| --- | --- | --- | --- | --- |',
                  f"| {sweep['runs']} | {sweep['jobs']} | {sweep['command_wall_s']:.1f} | "
                  f"{sweep['runs_wall_s']:.1f} | {sweep['one_run_one_core_ms']:.2f} |", '']
    soak = results.get('soak')
    if soak:
        lines += [f"## Soak: the four nodes as processes at {soak['rate_hz']:g} Hz for "
                  f"{soak['duration_s']:g} s", '',
                  '| node | RSS MiB at 1 min / end | growth after 1 min | worst 10 s window: '
                  'missed ticks |', '| --- | --- | --- | --- |']
        times = soak['times_s']
        minute = next((i for i, t in enumerate(times) if t >= 60.0), 0)
        for name, series in soak['rss_mib'].items():
            growth = soak['growth_after_first_minute_pct'].get(name, math.nan)
            missed = soak['worst_window_missed_pct'][name]
            lines.append(f'| {name} | {series[minute]:.1f} / {series[-1]:.1f} | '
                         f'{growth:+.1f}% | {missed:.2f}% |')
        lines.append('')
    hop = results.get('hop')
    if hop:
        lines += ['## One DDS hop in one process (the floor of a lockstep tick)', '',
                  'A Float64 published and its callback run, two nodes playing ping-pong in '
                  "one EventsExecutor with a lockstep run's QoS.", '',
                  '| hops | us per hop | us per bare publish |', '| --- | --- | --- |',
                  f"| {hop['hops']} | {hop['hop_us']:.1f} | {hop['publish_us']:.1f} |", '']
    profile = results.get('profile')
    if profile:
        lines += ['## Where a lockstep tick goes (cProfile, one process, EventsExecutor)', '',
                  '| function | calls | own s | own % | cumulative s |',
                  '| --- | --- | --- | --- | --- |']
        for row in profile:
            lines.append(f"| `{row['function']}` | {row['calls']} | {row['own_s']:.3f} | "
                         f"{row['own_pct']:.1f} | {row['cumulative_s']:.3f} |")
        lines.append('')
    return '\n'.join(lines)


def _cell(figure: dict[str, Any], digits: int = 1) -> str:
    """Return a spread as ``median (min-max)``."""
    return (f"{figure['median']:.{digits}f} ({figure['min']:.{digits}f}-"
            f"{figure['max']:.{digits}f})")


def budget_markdown(budget: dict[str, Any]) -> list[str]:
    """
    Format the per-tick budget as a Markdown table and its totals.

    :param budget: :func:`budget_spread` of the runs, with ``rate_hz`` and ``duration_s``
    :return: the lines
    """
    from direct_str_ros.nodes.tick_log import PARTS
    lines = [f"## Where a lockstep tick goes: the budget per tick ({budget['duration_s']:g} s "
             f"at {budget['rate_hz']:g} Hz as run_scenario runs it: one process, "
             f"{budget.get('executor', 'events')} executor)", '',
             'Microseconds per tick of each part, from the timing logs of the nodes and the '
             'clock over the steady ticks (after tick 1), median (min-max) of '
             f"{budget['runs']} runs of {budget['ticks']} ticks; publications and "
             'deliveries (messages received by subscriptions) per tick. Outside the '
             'callbacks: the measured tick less every part (executor, DDS, rclpy).', '',
             '| node | ' + ' | '.join(PARTS) + ' | sum | publications | deliveries |',
             '| --- ' * (len(PARTS) + 4) + '|']
    for name, node in budget['nodes'].items():
        parts = ' | '.join(_cell(node['parts_us'][part]) for part in PARTS)
        lines.append(f"| {name} | {parts} | {_cell(node['total_us'])} | "
                     f"{_cell(node['publications'], 2)} | {_cell(node['deliveries'], 2)} |")
    blank = ' | '.join([''] * len(PARTS))
    lines += [f"| all nodes and the clock | {blank} | {_cell(budget['accounted_us'])} | "
              f"{sum(n['publications']['median'] for n in budget['nodes'].values()):.2f} | "
              f"{sum(n['deliveries']['median'] for n in budget['nodes'].values()):.2f} |",
              f"| outside the callbacks | {blank} | {_cell(budget['outside_us'])} | | |",
              f"| the tick (measured) | {blank} | {_cell(budget['tick_us'])} | | |", '']
    return lines


def _plain(value: Any) -> Any:
    """Return ``value`` as plain JSON data: NumPy scalars as numbers, NaN as None."""
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _rates(text: str) -> list[float]:
    try:
        rates = [float(part) for part in text.split(',') if part]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a comma-separated list of Hz') \
            from None
    if not rates or any(not math.isfinite(r) or not 0 < r <= 10000 for r in rates):
        raise argparse.ArgumentTypeError(f'{text!r}: every rate must be in (0, 10000] Hz')
    return rates


SECTIONS = ('core', 'lockstep', 'budget', 'commands', 'wall', 'fleet', 'profile', 'sweep',
            'soak')
#: The sections run unless --sections names others (the soak takes ten minutes).
DEFAULT_SECTIONS = ('core', 'lockstep', 'budget', 'commands', 'wall', 'fleet', 'profile',
                    'sweep')


def _fleet_sizes(text: str) -> list[int]:
    try:
        sizes = [int(part) for part in text.split(',') if part]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a comma-separated list of whole '
                                         'numbers') from None
    if not sizes or any(not 1 <= size <= FLEET_MAX_LOOPS for size in sizes):
        raise argparse.ArgumentTypeError(
            f'{text!r}: every fleet size must be in 1..{FLEET_MAX_LOOPS} loops')
    if any(later <= earlier for earlier, later in zip(sizes, sizes[1:])):
        raise argparse.ArgumentTypeError(f'{text!r}: the fleet sizes must increase')
    return sizes


def _sections(text: str) -> list[str]:
    chosen = [part for part in text.split(',') if part]
    unknown = sorted(set(chosen) - set(SECTIONS))
    if unknown or not chosen:
        raise argparse.ArgumentTypeError(f'unknown sections {unknown}: choose from {SECTIONS}')
    return chosen


def build_parser() -> argparse.ArgumentParser:
    """
    Return the command-line parser of ``benchmark``.

    :return: the parser
    """
    parser = argparse.ArgumentParser(
        prog='benchmark', description='Measure the speed of the control loop on the real '
        'nodes; print Markdown tables and write them as JSON.')
    parser.add_argument('--sections', type=_sections, default=list(DEFAULT_SECTIONS),
                        help=f"comma-separated, from {','.join(SECTIONS)} (default: all but "
                             'soak)')
    parser.add_argument('--sweep-grid', type=whole(1), default=100,
                        help='values per axis of the sweep section (runs: its square; '
                             'default 100)')
    parser.add_argument('--soak-duration', type=real(above=0.0), default=600.0,
                        help='seconds of the soak section (default 600)')
    parser.add_argument('--repeat', type=whole(1), default=3,
                        help='runs of each repeated measurement (default 3; medians)')
    parser.add_argument('--rates', type=_rates, default=list(DEFAULT_RATES),
                        help='wall-clock rates, Hz (default 100,250,500,1000)')
    parser.add_argument('--realtime', type=whole(0, at_most=98), default=0, metavar='PRIORITY',
                        help='wall and fleet sections: run every node SCHED_FIFO at this '
                             'priority with its memory locked (default 0: normal scheduling)')
    parser.add_argument('--wall-duration', type=real(above=0.0), default=5.0,
                        help='measured seconds of each wall-clock run (default 5)')
    parser.add_argument('--lockstep-duration', type=real(above=0.0), default=40.0,
                        help="simulated seconds of each lockstep run, the budget's too "
                             '(default 40)')
    parser.add_argument('--budget-rate', type=real(above=0.0, at_most=10000.0), default=500.0,
                        metavar='HZ',
                        help="sample rate of the budget section's runs (default 500)")
    parser.add_argument('--fleet-sizes', type=_fleet_sizes, default=list(DEFAULT_FLEET_SIZES),
                        metavar='N,N,...',
                        help='numbers of loops of the fleet section, increasing (default '
                             f"{','.join(map(str, DEFAULT_FLEET_SIZES))})")
    parser.add_argument('--fleet-rate', type=real(above=0.0, at_most=10000.0), default=500.0,
                        metavar='HZ', help="sample rate of the fleet section's loops "
                                           '(default 500)')
    parser.add_argument('--fleet-duration', type=real(above=0.0), default=5.0,
                        help='measured seconds of each fleet run (default 5)')
    parser.add_argument('--output', type=Path,
                        help='JSON results (default benchmark.json; none with --load)')
    parser.add_argument('--markdown', type=Path,
                        help='also write the Markdown report here (below the line '
                             f'{REPORT_MARKER!r} if the file has it: docs/benchmark.md)')
    parser.add_argument('--compare', type=Path, metavar='FILE',
                        help='a stored result to compare with, figure by figure (default '
                             f'{DEFAULT_COMPARE} when it exists); exit code {WORSE} if a '
                             'figure got worse beyond its run-to-run spread')
    parser.add_argument('--no-compare', action='store_true',
                        help='compare with no stored result')
    parser.add_argument('--load', type=Path, metavar='FILE',
                        help='measure nothing: report (and compare) the result in FILE')
    return parser


def read_result(path: Path) -> dict[str, Any]:
    """
    Read a benchmark result written by :func:`main`.

    :param path: the JSON file
    :return: the result
    :raises ValueError: naming the file and what is wrong with it
    """
    try:
        result = json.loads(path.read_text(encoding='utf-8'))
    except OSError as error:
        raise ValueError(f'{path}: cannot be read: {error.strerror}') from None
    except json.JSONDecodeError as error:
        raise ValueError(f'{path}: not JSON: {error}') from None
    if not isinstance(result, dict) or 'machine' not in result:
        raise ValueError(f'{path}: not a benchmark result (no "machine")')
    return result


def main(args: Optional[list[str]] = None,
         reference: Optional[ReferenceProgram] = None,
         reference_command: Optional[list[str]] = None) -> int:
    """
    Run the benchmark.

    :param reference_command: the command line of the program the ``commands`` section
        compares ``run_scenario`` with (the section is skipped without one)
    :param args: command-line arguments (``sys.argv[1:]`` when None)
    :param reference: the program the core section compares the offline loop with
        (default: :func:`lesson_method`)
    :return: the exit code: 0, :data:`WORSE` if a figure got worse than the compared result
        beyond its run-to-run spread, 2 for a bad option or file
    """
    parser = build_parser()
    options = parser.parse_args(args)
    compare_with = None if options.no_compare else options.compare
    if compare_with is None and not options.no_compare and DEFAULT_COMPARE.is_file():
        compare_with = DEFAULT_COMPARE
    try:  # both read before anything is measured (or written over: --output may be it)
        stored = read_result(compare_with) if compare_with is not None else None
        results = read_result(options.load) if options.load is not None else None
    except ValueError as error:
        parser.error(str(error))
    if results is None:
        results = measure(options, reference, reference_command)
    report = markdown(results)
    rows: list[dict[str, Any]] = []
    if stored is not None:
        rows = compare(stored, results)
        report += '\n' + comparison_markdown(rows, stored, results, compare_with)
    print(report)
    written = []
    output = options.output or (None if options.load is not None else Path('benchmark.json'))
    if output is not None:
        output.write_text(
            json.dumps(_plain(results), indent=2, allow_nan=False) + '\n', encoding='utf-8')
        written.append(output)
    if options.markdown is not None:
        write_report(options.markdown, report)
        written.append(options.markdown)
    if written:
        log('wrote ' + ', '.join(str(path) for path in written))
    if stored is not None:
        log(verdict_line(rows))
    return WORSE if any(row['verdict'] == 'worse' for row in rows) else 0


def write_report(path: Path, report: str) -> None:
    """
    Write the Markdown report; in a file with :data:`REPORT_MARKER`, only below that line.

    So docs/benchmark.md keeps its guide when a run writes its report into it.

    :param path: the file
    :param report: the report
    """
    try:
        text = path.read_text(encoding='utf-8')
    except (FileNotFoundError, IsADirectoryError, UnicodeDecodeError):
        text = ''
    head, marker, _ = text.partition(REPORT_MARKER)
    prefix = head + marker + '\n\n' if marker else ''
    path.write_text(prefix + report, encoding='utf-8')


def measure(options: argparse.Namespace, reference: Optional[ReferenceProgram],
            reference_command: Optional[list[str]]) -> dict[str, Any]:
    """
    Run the chosen sections.

    :param options: the parsed command line
    :param reference: the program the core section compares the offline loop with
    :param reference_command: the command the ``commands`` section compares with
    :return: the results, by section
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    results: dict[str, Any] = {'machine': machine(), 'repeat': options.repeat}
    sections = options.sections
    if 'core' in sections:
        log('core: controller tick')
        results['core'] = bench_core(options.repeat, reference or lesson_method())
    if 'lockstep' in sections:
        rows, duration = [], options.lockstep_duration
        for mode, executor, repeats, function in (
                ('one process', 'events', options.repeat, bench_lockstep_one_process),
                ('one process', 'single', 1, bench_lockstep_one_process),
                ('one per node', 'events', options.repeat, bench_lockstep_processes),
                ('one per node', 'single', 1, bench_lockstep_processes)):
            walls = []
            for index in range(repeats):
                log(f'lockstep, {mode}, {executor}: run {index + 1}/{repeats}')
                walls.append(function(executor, duration, 500.0))
            wall = statistics.median(walls)
            rows.append({'mode': mode, 'executor': executor, 'wall_s': wall,
                         'runs': walls, 'real_time_factor': duration / wall})
        results['lockstep'] = rows
    if 'budget' in sections:
        runs, rate = [], options.budget_rate
        with tempfile.TemporaryDirectory(prefix='direct_str_ros_budget_') as directory:
            for index in range(options.repeat):
                log(f'budget: {options.lockstep_duration:g} s at {rate:g} Hz, timing logs: '
                    f'run {index + 1}/{options.repeat}')
                runs.append(bench_budget(options.lockstep_duration, rate, Path(directory)))
        results['budget'] = {'duration_s': options.lockstep_duration, 'rate_hz': rate,
                             'executor': 'events', **budget_spread(runs)}
    if 'commands' in sections:
        if reference_command is None:
            log('commands: skipped (no reference program; benchmarks/lesson_program.py '
                "passes the lesson's)")
        else:
            log("commands: run_scenario against the lesson's program, best of "
                f'{options.repeat}')
            with tempfile.TemporaryDirectory(prefix='direct_str_ros_commands_') as directory:
                results['commands'] = bench_commands(reference_command, options.repeat,
                                                     Path(directory))
    if 'wall' in sections:
        rows = []
        with tempfile.TemporaryDirectory(prefix='direct_str_ros_benchmark_') as directory:
            for rate in options.rates:
                for mode, executor, trigger, function in (
                        ('one process', 'events', 'timer', bench_wall_one_process),
                        ('one process', 'events', 'input', bench_wall_one_process),
                        ('one process', 'single', 'timer', bench_wall_one_process),
                        ('one per node', 'events', 'timer', bench_wall_processes),
                        ('one per node', 'events', 'input', bench_wall_processes)):
                    runs = []
                    for index in range(options.repeat):
                        log(f'wall clock, {mode}, {executor}, trigger {trigger}, {rate:g} Hz: '
                            f'run {index + 1}/{options.repeat}')
                        runs.append(function(rate, options.wall_duration, executor,
                                             Path(directory), trigger, options.realtime))
                    row = median_of(runs)
                    row.update({'mode': mode, 'executor': executor, 'trigger': trigger,
                                'rate_hz': rate, 'runs': len(runs),
                                'realtime_priority': options.realtime,
                                'run_values': values_of(runs)})
                    rows.append(row)
        results['wall'] = rows
    if 'fleet' in sections:
        with tempfile.TemporaryDirectory(prefix='direct_str_ros_fleet_') as directory:
            results['fleet'] = bench_fleet(options.fleet_sizes, options.fleet_rate,
                                           options.fleet_duration, options.repeat,
                                           Path(directory), options.realtime)
    if 'profile' in sections:
        log('profile: 4 s lockstep run')
        results['profile'] = bench_profile(4.0)
        log('profile: one DDS hop in one process')
        results['hop'] = bench_hop(20000, options.repeat)
    if 'sweep' in sections:
        log(f'sweep: {options.sweep_grid ** 2} runs of the study')
        with tempfile.TemporaryDirectory(prefix='direct_str_ros_sweep_') as directory:
            results['sweep'] = bench_sweep(options.sweep_grid, Path(directory),
                                           options.repeat)
    if 'soak' in sections:
        log(f'soak: the four nodes at 500 Hz for {options.soak_duration:g} s')
        results['soak'] = bench_soak(options.soak_duration, 500.0)
    return results


if __name__ == '__main__':
    sys.exit(main())
