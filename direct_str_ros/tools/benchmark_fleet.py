"""
The benchmark's ``fleet`` section: N complete loops, each in its namespace, on wall-clock time.

All in one process (each executor) or one process per loop (the ``loop`` executable,
:func:`start_loop`), for each N of ``--fleet-sizes``: missed ticks, p99 period error and
sensor-to-actuation latency, each loop from its own timing logs (:func:`fleet_metrics`), and
the largest N under :data:`FLEET_MISSED_LIMIT_PCT` % missed ticks (:func:`largest_fleet`).
Beside them, the control (:func:`bench_bare_timers`): as many empty rclpy timers as the
loops' nodes, in one process, measured the same way: what the machine and rclpy miss alone.
"""

import math
from pathlib import Path
import statistics
import subprocess
import time
from typing import Any, Optional

from direct_str_ros.tools.benchmark_runs import log, median_of, spread, spread_cell, values_of
from direct_str_ros.tools.benchmark_wall import (loop_metrics, loop_parameters, loop_tick_figures,
                                                 measure_processes, offsets,
                                                 run_loops_one_process, timing_path)
from direct_str_ros.tools.processes import start_node, stop
import numpy as np
import yaml


#: The loop counts the fleet section measures unless ``--fleet-sizes`` names others.
DEFAULT_FLEET_SIZES = (1, 2, 4, 8, 12, 16)
#: The most loops ``--fleet-sizes`` takes (four nodes each; one process each in one mode).
FLEET_MAX_LOOPS = 64
#: A fleet holds its rate while fewer than this percentage of its controllers' ticks are
#: missed (issue 16's figure).
FLEET_MISSED_LIMIT_PCT = 0.1


def fleet_namespaces(loops: int) -> tuple[str, ...]:
    """
    Return the namespaces of a fleet's loops, as ``run_scenario``'s loops are named.

    :param loops: how many
    :return: ``('/loop_1', ..., '/loop_N')``
    """
    return tuple(f'/loop_{index}' for index in range(1, loops + 1))


def fleet_metrics(logs: dict[str, dict[str, dict[str, np.ndarray]]], window: tuple[int, int],
                  rate: float) -> dict[str, Any]:
    """
    Compute a fleet's timing, each loop from its own nodes' timing logs.

    Each loop's :func:`loop_metrics` (``per_loop``), put together by :func:`fleet_figures`.

    :param logs: by loop namespace, each node's log (see :mod:`~direct_str_ros.tick_log`)
    :param window: ``(start, end)`` monotonic nanoseconds
    :param rate: the nominal rate, Hz
    :return: the fleet's figures and ``per_loop``
    """
    return fleet_figures({namespace: loop_metrics(loop_logs, window, rate)
                          for namespace, loop_logs in logs.items()})


def fleet_figures(per_loop: dict[str, dict[str, float]]) -> dict[str, Any]:
    """
    Put a fleet's loops' figures together.

    Over the fleet: the missed ticks of all loops' controllers together
    (``missed_ticks_pct``), the worst loop's missed ticks, the worst node's, the worst loop's
    p99 period error and p99 latency, the median of the loops' p50 latencies, and how many
    loops' controllers ticked in the window.

    :param per_loop: by loop, :func:`loop_metrics`'s figures
    :return: the fleet's figures and ``per_loop``
    """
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


def start_loop(namespace: str, rate: float, executor: str, directory: Path,
               trigger: str = 'timer', realtime: int = 0) -> subprocess.Popen:
    """
    Start one loop's four nodes in a process of their own, the ``loop`` executable.

    Its nodes hand one another their samples by calls, as in
    :func:`~direct_str_ros.tools.benchmark_wall.run_loops_one_process`; their parameters
    come from a file next to the timing logs
    (:func:`~direct_str_ros.tools.benchmark_wall.loop_parameters`).

    :param namespace: the loop's namespace
    :param rate: sample rate, Hz
    :param executor: the executor the process spins with
    :param directory: where the timing logs and the parameter file go
    :param trigger: the controller's ``trigger``
    :param realtime: the nodes' ``realtime_priority``; 0: none
    :return: the process, its stdout and stderr together as text
    """
    prefix = namespace.strip('/').replace('/', '.') or 'root'
    params = directory / f'{prefix}.params.yaml'
    params.write_text(yaml.safe_dump({
        f"{namespace.rstrip('/')}/{name}": {'ros__parameters': values} for name, values in
        loop_parameters(namespace, rate, directory, trigger, realtime).items()}))
    return start_node('loop', '-r', f'__ns:={namespace}', '--params-file', str(params),
                      executor=executor)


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


def bench_bare_timers(loops: int, rate: float, duration: float, executor: str,
                      directory: Optional[Path], trigger: str = 'timer',
                      realtime: int = 0) -> dict[str, Any]:
    """
    Run what a fleet's nodes tick on, without the nodes: rclpy's floor on this machine.

    For each of ``loops`` loops, four bare rclpy nodes (no parameter services) with one
    empty tick each at ``rate``, on a node's grid by a node's
    :class:`~direct_str_ros.nodes.tick_scheduler.TickScheduler` and phased as a loop's nodes
    are (:func:`offsets`: the fourth, the controller's, later), all in one process and one
    executor, the ticks due at the same instants from one timer as the loops' are
    (:class:`~direct_str_ros.nodes.shared_timers.SharedTimers`), measured as a fleet is:
    one second of warm-up, then ``duration`` seconds; each loop's figures are its
    controller-phase timer's, its worst node the worst of its four (:func:`loop_tick_figures`).
    What the loops miss beyond this, their nodes' work costs; what this misses, rclpy's
    timers and the machine do.

    :param loops: the number of groups of four timers
    :param rate: the timers' rate, Hz
    :param duration: measured seconds (after one second of warm-up)
    :param executor: the executor name
    :param directory: unused (the signature of the fleet's ways)
    :param trigger: unused (the timers tick on their own)
    :param realtime: must be 0: the bare timers take no real-time scheduling
    :return: :func:`fleet_figures` (no latency: nothing is published), ``cpu_s_per_s`` of
        the process and the ``window_ns``
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.task import Future
    from direct_str_ros.nodes.executors import close_all, create_executor, spin
    from direct_str_ros.nodes.shared_timers import SharedTimers
    from direct_str_ros.nodes.tick_scheduler import TickScheduler
    from direct_str_ros.tools.scenario import NODES

    if realtime:
        raise ValueError(f'bare timers: realtime {realtime!r}: they take no real-time '
                         'scheduling (0 only)')
    phase, period_ns = offsets(rate, 'timer'), round(1e9 / rate)
    schedulers: list[TickScheduler] = []
    shared = SharedTimers()
    context = Context()
    rclpy.init(context=context, args=[])
    nodes: list[Any] = []
    starts: dict[str, dict[str, list[int]]] = {}
    executor_ = None
    try:
        for namespace in fleet_namespaces(loops):
            starts[namespace] = {}
            for name in NODES:
                ticks = starts[namespace][name] = []
                node = Node(f'bare_{name}', namespace=namespace, context=context,
                            start_parameter_services=False)
                nodes.append(node)
                # on the grid a node's ticks are on, by the scheduler a node's are run by
                scheduler = TickScheduler(node, node.get_clock(),
                                          lambda now_ns, ticks=ticks: ticks.append(
                                              time.monotonic_ns()))
                scheduler.shared = shared
                scheduler.start(period_ns, round(phase[name] * 1e9))
                schedulers.append(scheduler)
        executor_ = create_executor(executor, context)
        for node in nodes:
            executor_.add_node(node)
        never = Future()

        def spin_for(seconds: float) -> None:
            end = time.monotonic() + seconds
            if not spin(executor_, context, lambda: never,
                        until=lambda: time.monotonic() >= end):
                raise KeyboardInterrupt  # shut down (Ctrl-C): no window to measure

        spin_for(1.0)
        cpu0, window0 = time.process_time(), time.monotonic_ns()
        spin_for(duration)
        cpu1, window1 = time.process_time(), time.monotonic_ns()
    finally:
        for scheduler in schedulers:  # (off their shared timers before the nodes go)
            scheduler.stop()
        close_all(context, executor_, nodes)
    window = (window0, window1)
    per_loop = {}
    for namespace, timers in starts.items():
        def in_window(name: str) -> np.ndarray:
            started = np.array(timers[name], dtype=np.int64)
            return started[(started >= window0) & (started <= window1)]
        figures = loop_tick_figures({name: in_window(name) for name in timers}, window, rate)
        figures.update(latency_p50_us=math.nan, latency_p99_us=math.nan, latency_samples=0)
        per_loop[namespace] = figures
    result = fleet_figures(per_loop)
    result['cpu_s_per_s'] = (cpu1 - cpu0) / ((window1 - window0) / 1e9)
    result['window_ns'] = window
    return result


#: The fleet section's ways of running N loops: ``(nodes, executor, function)``.
FLEET_MODES = (('one process', 'events', bench_fleet_one_process),
               ('one process', 'single', bench_fleet_one_process),
               ('one per loop', 'events', bench_fleet_processes),
               ('bare timers', 'events', bench_bare_timers))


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
        if realtime and function is bench_bare_timers:
            log(f'fleet, {mode}: left out (--realtime {realtime}: the bare timers run '
                'without real-time scheduling, so they are no control for it)')
            continue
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


def _number(value: Any, digits: int) -> str:
    """
    Return a figure with ``digits`` decimals, or a dash where it was not measured.

    Not measured: NaN in a result just made, null (None) in one read back (a starved loop's
    period error and latency, the bare timers' latency).
    """
    if value is None or math.isnan(value):
        return '-'
    return f'{value:.{digits}f}'


def _latency_cell(row: dict[str, Any]) -> str:
    """Return a row's latency cell, or a dash where nothing was published (bare timers)."""
    p50, p99 = (_number(row[key], 0) for key in ('latency_p50_us', 'latency_p99_us'))
    return '-' if p50 == p99 == '-' else f'{p50} / {p99}'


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
             'one process per loop, the nodes of a process handing one another their '
             f"samples by calls; {fleet['duration_s']:g} s measured per run. Missed "
             "ticks: all loops' controllers together, median (min-max) of "
             f"{fleet['repeat']} runs, and the worst loop's; period error p99: the worst "
             "loop's (% of the period); latency (plant published y to controller published "
             "u): the median loop's p50 and the worst loop's p99; CPU: seconds per second of "
             'the process, or of all loop processes together. The nodes of a process due '
             'at the same instants tick from one timer (shared timers: two per process). '
             'The bare timers are the control: for each loop four rclpy nodes with one '
             "empty tick each, phased as the loop's and sharing timers as the loops' nodes "
             "do, in one process and one EventsExecutor: what rclpy's timers and this "
             'machine miss with no work at all.', '',
             '| nodes | executor | loops | missed % | worst loop missed % | period error p99 '
             '% | latency p50 / p99 us | CPU s/s |',
             '| --- | --- | --- | --- | --- | --- | --- | --- |']
    for row in fleet['rows']:
        missed = spread_cell(spread(row['run_values']['missed_ticks_pct']), 2)
        lines.append(
            f"| {row['mode']} | {row['executor']} | {row['loops']} | {missed} | "
            f"{_number(row['worst_loop_missed_ticks_pct'], 2)} | "
            f"{_number(row['period_error_p99_pct'], 1)} | {_latency_cell(row)} | "
            f"{_number(row['cpu_s_per_s'], 2)} |")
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
