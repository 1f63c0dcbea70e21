"""
The benchmark's loops on wall-clock time (the ``wall`` section, and what the fleets build on).

A loop's four nodes, phased (:func:`offsets`) and each keeping a timing log
(:func:`timing_path`), all in one process (:func:`run_loops_one_process`) or one process per
node (:func:`measure_processes`); what their logs say (:func:`loop_metrics`: achieved rate,
tick-period error, missed ticks, sensor-to-actuation latency) and the CPU time per node.
"""

import math
import os
from pathlib import Path
import time
from typing import Any, Optional

from direct_str_ros.tools.processes import start_node, stop
import numpy as np


#: The wall-clock rates measured by default, Hz.
DEFAULT_RATES = (100.0, 250.0, 500.0, 1000.0)
#: The controller ticks this fraction of a period after the plant: late enough that the
#: plant's sample has arrived despite timer jitter (measured: p99 of several percent of the
#: period, hundreds of microseconds), so it is used in the same period.
CONTROLLER_LAG = 0.25
#: ... and at least this many seconds after it: in one process the three nodes due with the
#: plant run first, one after the other, 0.1 to 0.3 ms together here (p50 to p99); a
#: controller due a quarter period after them at 1 kHz (0.25 ms) is often still waiting for
#: them, late by their overrun (p99 period error 11 to 22% in three runs, by call; 6 to 11%
#: at 0.5 ms). From 500 Hz a quarter period is at least this.
CONTROLLER_LAG_MIN = 0.5e-3


def offsets(rate: float, trigger: str = 'timer') -> dict[str, float]:
    """
    Return the tick phase of each node: the controller after the plant.

    A quarter period (:data:`CONTROLLER_LAG`) after it, or :data:`CONTROLLER_LAG_MIN` if
    that is later.

    :param rate: sample rate, Hz
    :param trigger: the controller's ``trigger``; with ``input`` it ticks on the plant's
        samples and needs no phase
    :return: ``tick_offset`` by node name
    """
    lag = max(CONTROLLER_LAG / rate, CONTROLLER_LAG_MIN) if trigger == 'timer' else 0.0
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


#: A tick this close before a grid instant (in periods) starts in that instant's period:
#: the rounding of the times, not a tick early.
GRID_TOLERANCE = 1e-6


def skipped_ticks(started_ns: np.ndarray, period_ns: float,
                  window: Optional[tuple[int, int]] = None) -> int:
    """
    Count the ticks of a node's timer grid that did not run.

    A tick is due once a period, and rcl runs each at most once and never early: a callback
    late by more than a period skips the ticks it was late for, one late by less still runs and
    the next falls on the grid again. So each tick is put in the period of the grid it started
    in, and the missed ticks are the periods without one: a tick late by half a period is late
    (the period error says how late), not missed, and two ticks in one period (a ``trigger:
    input`` controller catching up on queued samples) do not make up for a period without any.
    The grid is not logged (its instants are on the node's ROS clock, the starts on the
    monotonic one), so its phase is the one that explains the ticks with the fewest periods
    without a tick: a grid instant at the start of some tick (every tick's phase is tried, all
    at once). The true grid has no period with two timer ticks, so any other phase finds at
    least as many missed (less one at the ends of the run): the count is the true one, or one
    fewer at the run's ends, whatever the spread of the ticks' lateness. Until 2026-12-18 the
    instants were taken a little before the phase where most ticks start, which counted late
    ticks of a loaded process, whose lateness peaks well after the grid, as early ones of the
    next period and their periods as missed (``missed_ticks_count`` in the results says which
    way a result counted).

    :param started_ns: the monotonic times at which the node's ticks started, ascending
    :param period_ns: the nominal period, nanoseconds
    :param window: ``(start, end)`` monotonic nanoseconds of the measurement: the instants
        between its start and the first tick and between the last tick and its end count
        too (a node that stopped ticking; half a period of tolerance at the end, for a tick
        due that has not started yet); None: from the first tick to the last only
    :return: the ticks due that did not run
    """
    if started_ns.size == 0:
        return 0 if window is None else max(int((window[1] - window[0]) // period_ns), 0)
    first = int(started_ns[0])
    # in periods from the first tick, a hair later: a tick that close before an instant
    # (rounding, not a tick early) is in that instant's period, across a period's end too
    times = (started_ns.astype(np.int64) - first).astype(float) / period_ns + GRID_TOLERANCE
    whole = np.floor(times)
    phases = times - whole
    # A grid instant at phase c puts tick i in period whole_i - (phase_i < c): two ticks
    # in a row share a period (one period fewer with a tick) for every c except, if they
    # are in the same whole period, c in (phase_i, phase_i+1], and share it, if they are in
    # successive ones, for c in (phase_i+1, phase_i]. Counted for every candidate at once.
    # each instant a tick's own start, which its shifted phase is then not before
    instants = np.unique(phases) - GRID_TOLERANCE
    step = np.diff(whole)
    same, next_ = step == 0, step == 1
    before, after = phases[:-1], phases[1:]

    def containing(low: np.ndarray, high: np.ndarray) -> np.ndarray:
        # how many of the intervals (low, high] hold each instant
        return (np.searchsorted(np.sort(low), instants, side='left')
                - np.searchsorted(np.sort(high), instants, side='left'))
    wrapped = after[next_] < before[next_]
    shared = (int(same.sum()) - containing(before[same], after[same])
              + containing(after[next_][wrapped], before[next_][wrapped]))
    first_period = int(whole[0]) - (phases[0] < instants).astype(np.int64)
    last_period = int(whole[-1]) - (phases[-1] < instants).astype(np.int64)
    missed = last_period - first_period + 1 - (times.size - shared)
    if window is not None:
        start = first + instants * period_ns  # (the ticks' own starts, in nanoseconds)
        first_instant = start + first_period * period_ns
        last_instant = start + last_period * period_ns
        missed = missed + np.maximum(np.floor((first_instant - window[0]) / period_ns), 0)
        missed = missed + np.maximum(
            np.floor((window[1] - last_instant) / period_ns - 0.5), 0)
    return int(missed.min())


def tick_figures(started_ns: np.ndarray, window: tuple[int, int],
                 rate: float) -> dict[str, float]:
    """
    Compute one timer's figures from its ticks' start times in a window.

    :param started_ns: the monotonic start times of its ticks in the window, ascending
    :param window: ``(start, end)`` monotonic nanoseconds
    :param rate: the nominal rate, Hz
    :return: ``achieved_rate_hz``, ``period_error_p50_pct``, ``_p99_pct``, ``_max_pct`` (of
        the period), ``missed_ticks_pct``, and the counts ``ticks`` and ``missed_ticks``
        (:func:`skipped_ticks`); fewer than two ticks: a rate of 0 and no period error (NaN)
    """
    period_ns = 1e9 / rate
    missed = skipped_ticks(started_ns, period_ns, window)
    due = started_ns.size + missed
    result = {
        'achieved_rate_hz': 0.0, 'period_error_p50_pct': math.nan,
        'period_error_p99_pct': math.nan, 'period_error_max_pct': math.nan,
        'missed_ticks_pct': 100 * float(missed) / due if due else 0.0,
        'ticks': int(started_ns.size), 'missed_ticks': float(missed),
    }
    if started_ns.size >= 2:  # a period needs two ticks; a starved loop has none
        error = np.abs(np.diff(started_ns).astype(float) - period_ns)
        result.update({
            'achieved_rate_hz':
                (started_ns.size - 1) / ((started_ns[-1] - started_ns[0]) / 1e9),
            'period_error_p50_pct': 100 * float(np.percentile(error, 50)) / period_ns,
            'period_error_p99_pct': 100 * float(np.percentile(error, 99)) / period_ns,
            'period_error_max_pct': 100 * float(error.max()) / period_ns,
        })
    return result


def loop_tick_figures(started_ns: dict[str, np.ndarray], window: tuple[int, int],
                      rate: float) -> dict[str, float]:
    """
    Compute a loop's timer figures: its controller's, and its worst node's missed ticks.

    :param started_ns: by node name, the monotonic start times of its ticks in the window,
        ascending (``controller`` among them)
    :param window: ``(start, end)`` monotonic nanoseconds
    :param rate: the nominal rate, Hz
    :return: :func:`tick_figures` of the controller, and ``worst_node_missed_ticks_pct``
    """
    result = tick_figures(started_ns['controller'], window, rate)
    result['worst_node_missed_ticks_pct'] = max(
        tick_figures(ticks, window, rate)['missed_ticks_pct'] for ticks in started_ns.values())
    return result


def loop_metrics(logs: dict[str, dict[str, np.ndarray]], window: tuple[int, int],
                 rate: float) -> dict[str, float]:
    """
    Compute the loop's timing from the nodes' timing logs over a window.

    :param logs: each node's log (see :mod:`~direct_str_ros.tick_log`)
    :param window: ``(start, end)`` monotonic nanoseconds
    :param rate: the nominal rate, Hz
    :return: achieved rate, period error percentiles, missed ticks (percent, and the count
        ``missed_ticks`` beside the controller's ``ticks`` in the window), latency percentiles;
        a controller that ticked fewer than twice in the window (a starved loop, a stalled
        node) missed every other tick of it and has an achieved rate of 0 and no period error
        (NaN), and no latency without a tick
    """
    start, end = window

    def ticks_of(name: str) -> np.ndarray:
        started = logs[name]['started_ns']
        return started[(started >= start) & (started <= end)]

    result = loop_tick_figures({name: ticks_of(name) for name in logs}, window, rate)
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


def loop_parameters(namespace: str, rate: float, directory: Path, trigger: str = 'timer',
                    realtime: int = 0) -> dict[str, dict[str, Any]]:
    """
    Return the parameters of one loop's four nodes: phased, each keeping a timing log.

    :param namespace: the loop's namespace (``'/'`` for the root)
    :param rate: sample rate, Hz
    :param directory: where the timing logs go (see :func:`timing_path`)
    :param trigger: the controller's ``trigger`` (timer or input)
    :param realtime: the nodes' ``realtime_priority`` (with ``lock_memory``); 0: none
    :return: by node name, the values by parameter name
    """
    from direct_str_ros.tools.scenario import NODES
    phase = offsets(rate, trigger)
    parameters = {}
    for name in NODES:
        values: dict[str, Any] = {
            'rate_hz': float(rate), 'tick_offset': phase[name],
            'timing_log': str(timing_path(directory, namespace, name))}
        if name == 'controller':
            values['trigger'] = trigger
        if realtime:
            values.update(realtime_priority=realtime, lock_memory=True)
        parameters[name] = values
    return parameters


def create_loop(context: Any, namespace: str, rate: float, directory: Path,
                trigger: str = 'timer', realtime: int = 0,
                nodes: Optional[dict[str, Any]] = None) -> dict[str, Any]:
    """
    Create one loop's four nodes in a namespace with :func:`loop_parameters`.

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

    nodes = {} if nodes is None else nodes
    parameters = loop_parameters(namespace, rate, directory, trigger, realtime)
    for name, node_class in NODES.items():
        nodes[name] = node_class(context=context, namespace=namespace, parameter_overrides=[
            Parameter(key, value=value) for key, value in parameters[name].items()])
    return nodes


def run_loops_one_process(rate: float, duration: float, executor: str, directory: Path,
                          namespaces: tuple[str, ...] = ('/',), trigger: str = 'timer',
                          realtime: int = 0) -> dict[str, Any]:
    """
    Run complete loops, one per namespace, in this process's one executor on wall-clock time.

    The nodes are wired as the ``loop`` executable wires its four
    (:func:`~direct_str_ros.nodes.in_process.compose_in_process`): they hand one another
    their samples by calls (a ``trigger: input`` controller's plant samples stay on DDS)
    and the nodes due at the same instants tick from one timer; and what start-up
    made is frozen while they spin (:func:`~direct_str_ros.nodes.executors.frozen_startup`),
    as the ``loop`` executable does (:mod:`~direct_str_ros.tools.loop`).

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
    from direct_str_ros.nodes.executors import (
        close_all, create_executor, frozen_startup, spin)
    from direct_str_ros.nodes.in_process import compose_in_process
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
        every = [node for nodes in loops.values() for node in nodes.values()]
        compose_in_process(every)  # (samples by call, one timer per grid: as `loop` does)
        executor_ = create_executor(executor, context)
        for node in every:
            executor_.add_node(node)
        progress = loops[namespaces[0]]['controller'].progress_future

        def spin_for(duration: float) -> None:
            # As run_node spins: until a controller's progress future, checking between.
            end = time.monotonic() + duration
            if not spin(executor_, context, progress, until=lambda: time.monotonic() >= end):
                raise KeyboardInterrupt  # shut down (Ctrl-C): no window to measure

        def callbacks_cpu() -> dict[str, dict[str, int]]:
            return {namespace: {name: node.tick_log.callback_cpu_ns
                                for name, node in nodes.items()}
                    for namespace, nodes in loops.items()}

        with frozen_startup():  # (unfrozen after: the benchmark makes many loops in turn)
            spin_for(1.0)
            cpu0, callbacks0 = time.process_time(), callbacks_cpu()
            window0 = time.monotonic_ns()
            spin_for(duration)
            cpu1, callbacks1 = time.process_time(), callbacks_cpu()
            window1 = time.monotonic_ns()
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
