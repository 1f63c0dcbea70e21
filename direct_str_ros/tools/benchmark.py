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
  :data:`~direct_str_ros.tools.benchmark_fleet.FLEET_MISSED_LIMIT_PCT` % missed ticks; and
  the same for the control, as many empty rclpy timers as the loops' nodes (the floor);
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
when every new run is worse than every stored run (see
:func:`~direct_str_ros.tools.benchmark_compare.verdict`); the exit code is then
:data:`~direct_str_ros.tools.benchmark_compare.WORSE`. The JSON and the Markdown are each
written whole or not at all (``NAME.partial``, then renamed); one that cannot be written (a
full disk) is named in one line and the exit code is 3, the report printed all the same.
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

from direct_str_ros.tools.benchmark_budget import bench_budget, budget_markdown, budget_spread
from direct_str_ros.tools.benchmark_compare import (
    compare, comparison_markdown, MISSED_TICKS_COUNT, verdict_line, WORSE)
from direct_str_ros.tools.benchmark_fleet import (bench_fleet, DEFAULT_FLEET_SIZES,
                                                  fleet_markdown, FLEET_MAX_LOOPS)
from direct_str_ros.tools.benchmark_runs import log, median_of, values_of
from direct_str_ros.tools.benchmark_wall import (bench_wall_one_process, bench_wall_processes,
                                                 DEFAULT_RATES)
from direct_str_ros.tools.command_line import real, whole
from direct_str_ros.tools.output_files import file_problem, write_atomically
from direct_str_ros.tools.processes import start_node, stop
import numpy as np

#: The result compared with unless ``--compare`` names another (when it exists).
DEFAULT_COMPARE = Path('docs') / 'benchmark.json'
#: The direct self-tuner's lockstep row runs this configuration unless ``--str-params``
#: names another (when it exists): the book's Example 3.7, as ``run_scenario`` runs it.
DEFAULT_STR_PARAMS = Path('config') / 'astrom_wittenmark_3_7.yaml'
#: Wall seconds the soak waits for every node's first tick-rate report before its time counts.
SOAK_START_TIMEOUT = 60.0
#: In a ``--markdown`` file that has this line, the report replaces what follows it only.
REPORT_MARKER = '<!-- the report: written by benchmark --markdown, everything below -->'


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


# -- core -----------------------------------------------------------------------------------------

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


# -- lockstep -------------------------------------------------------------------------------------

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


def str_configuration(path: Path) -> tuple[dict[str, dict[str, Any]], set[str], float]:
    """
    Read a direct self-tuner's ``run_scenario`` parameter file for the lockstep section.

    :param path: the file: one loop, whose controller runs ``law: direct_str``
    :return: the loop's parameters by node, the ``/**`` parameters, the run's rate in Hz
    :raises ValueError: naming the file and the rule it breaks (unreadable, not YAML of
        parameters, several loops, another law, rates that differ)
    """
    from direct_str_ros.tools.scenario import CLOCK, read_loops, scenario_rate, ScenarioError
    try:
        loops, clock_table, shared = read_loops([path])
        if set(loops) != {'/'}:
            raise ValueError(f'it describes the loops {sorted(loops)}: give one loop')
        table = loops['/']
        law = table.get('controller', {}).get('law')
        if law != 'direct_str':
            raise ValueError(f'its controller does not set law: direct_str (law {law!r})')
        rate = scenario_rate({**table, CLOCK: clock_table}, None)
    except (OSError, ValueError, ScenarioError) as error:
        raise ValueError(f'--str-params {path}: {error}') from None
    return table, shared, rate


def bench_lockstep_str(path: Path, ticks: int, executor: str = 'events') -> dict[str, Any]:
    """
    Run a direct self-tuner's configuration on the nodes in one process, for ``ticks`` ticks.

    The configuration's own rate (Example 3.7: 2 Hz), run for as many ticks as the study, so
    its wall time is the self-tuner's per-tick cost beside the lesson's law.

    :param path: a ``run_scenario`` parameter file (see :func:`str_configuration`)
    :param ticks: ticks to run
    :param executor: the executor name
    :return: ``wall_s`` (from tick 1 to the end), ``rate_hz``, ``ticks``
    :raises ValueError: if the file is not such a configuration
    """
    from direct_str_ros.tools.scenario import run_nodes
    table, shared, rate = str_configuration(path)
    wall = run_nodes(table, ticks / rate, rate, executor=executor, shared=shared).wall_seconds
    return {'wall_s': wall, 'rate_hz': rate, 'ticks': ticks}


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


# -- sweep and soak -------------------------------------------------------------------------------

def bench_sweep(runs_per_axis: int, directory: Path, repeats: int = 1,
                reference_command: Optional[list[str]] = None) -> dict[str, Any]:
    """
    Time the ``sweep`` command as a user starts it: the lesson's study over a gamma grid.

    :param runs_per_axis: values of gamma_y and of gamma_r (runs: its square)
    :param directory: where the sweep writes
    :param repeats: how many times the command runs (medians; every run in ``run_values``)
    :param reference_command: the lesson's program, timed as often between the sweeps (the
        issue's target: the runs in at most 10 times one run of it)
    :return: runs, workers, the command's wall time, the time of the runs alone, one
        compiled run on one core, and with a reference the program's time and the ratio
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
    walls, runs_walls, lesson = [], [], []
    for index in range(repeats):
        start = time.monotonic()
        subprocess.run(command, check=True, capture_output=True, timeout=1800)
        walls.append(time.monotonic() - start)
        summary = json.loads((directory / 'sweep.json').read_text())
        runs_walls.append(summary['wall_seconds'])
        if reference_command is not None:  # side by side: the same minutes of the machine
            lesson += command_times(reference_command, 1, directory / f'lesson_{index}')
    ones = [seconds * 1e3 for seconds in run_times(lambda: run_summary(Scenario(), 25.0), 20)] \
        if compiled_loop.available() else [math.nan]
    result = {'runs': summary['runs'], 'jobs': summary['jobs'],
              'command_wall_s': statistics.median(walls),
              'runs_wall_s': statistics.median(runs_walls),
              'one_run_one_core_ms': statistics.median(ones),
              'run_values': {'command_wall_s': walls, 'runs_wall_s': runs_walls,
                             'one_run_one_core_ms': ones}}
    if lesson:
        result['lesson_program_s'] = statistics.median(lesson)
        result['ratio'] = result['runs_wall_s'] / result['lesson_program_s']
        result['run_values'].update(lesson_program_s=lesson, ratio=[
            runs / program for runs, program in zip(runs_walls, lesson)])
    return result


def command_times(line: list[str], repeats: int, directory: Path) -> list[float]:
    """
    Return the wall times of ``repeats`` runs of a command, each in a fresh directory.

    :param line: the command
    :param repeats: how many runs
    :param directory: the runs' directories go in it (``0``, ``1``, ...; created)
    :return: seconds of each run
    """
    times = []
    for index in range(repeats):
        where = directory / str(index)
        where.mkdir(parents=True)
        start = time.monotonic()
        subprocess.run(line, cwd=where, check=True, capture_output=True, timeout=600,
                       env=dict(os.environ, MPLBACKEND='Agg'))
        times.append(time.monotonic() - start)
    return times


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
    scenario = command_times([str(Path(sys.executable).parent / 'run_scenario'), '--quiet'],
                             repeats, directory / 'run_scenario')
    lesson = command_times(command, repeats, directory / 'lesson')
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
    benchmark adds to the nodes (a timing log) grows with the run. ``duration`` counts from
    the first such report of every node (start-up and discovery left out).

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

        def check_running() -> None:
            for name, process in processes.items():
                if process.poll() is not None:
                    raise RuntimeError(f'{name} exited during the soak: {process.stdout.read()}')
        # The soak's time counts from the first tick-rate report of every node (started,
        # ticking and seen here), not from the processes' start.
        while not all(rates.values()):
            check_running()
            if time.monotonic() - start > SOAK_START_TIMEOUT:
                missing = sorted(name for name, series in rates.items() if not series)
                raise RuntimeError(f'no tick-rate report from {missing} within '
                                   f'{SOAK_START_TIMEOUT:g} s of their start')
            executor.spin_once(timeout_sec=0.1)
        for series in rates.values():
            series.clear()
        start = time.monotonic()
        next_sample = start
        while time.monotonic() - start < duration:
            check_running()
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


# -- profile --------------------------------------------------------------------------------------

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


# -- report ---------------------------------------------------------------------------------------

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
                  "The lesson's law on the study; the direct self-tuner's row runs its "
                  "configuration at its own rate for the study's number of ticks.", '',
                  '| nodes | executor | law | wall s | simulated s per wall s |',
                  '| --- | --- | --- | --- | --- |']
        for row in lockstep:
            law = row.get('law', 'mrac')
            if 'params' in row:
                law += f" ({row['params']}, {row['ticks']} ticks at {row['rate_hz']:g} Hz)"
            lines.append(f"| {row['mode']} | {row['executor']} | {law} | {row['wall_s']:.2f} | "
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
                  'input on each plant sample. In one process the nodes hand one another '
                  "their samples by calls (a trigger input's stay on DDS). CPU: seconds per "
                  'second of each node process, or, in one process, of the whole process and '
                  "of each node's own callbacks.", '',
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
        lesson = sweep.get('lesson_program_s')
        lines += ['## Sweep (`sweep`, the study over a grid of adaptation gains)', '',
                  "The lesson's program as a command is timed after each sweep; the ratio is "
                  "the runs' median over its median (target: at most 10).", '',
                  '| runs | workers | command wall s | runs alone s | one run on one core ms | '
                  "lesson's program s | ratio |",
                  '| --- | --- | --- | --- | --- | --- | --- |',
                  f"| {sweep['runs']} | {sweep['jobs']} | {sweep['command_wall_s']:.1f} | "
                  f"{sweep['runs_wall_s']:.1f} | {sweep['one_run_one_core_ms']:.2f} | "
                  + ('- | - |' if lesson is None else
                     f"{lesson:.2f} | {sweep['ratio']:.1f} |"), '']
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
    parser.add_argument('--str-params', type=Path, metavar='FILE',
                        help="lockstep section: the direct self-tuner's configuration, run for "
                             "the study's ticks (default "
                             f'{DEFAULT_STR_PARAMS} when it exists)')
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


#: What a result says of the machine it was measured on (:func:`machine`).
MACHINE_KEYS = ('date', 'cpu', 'cores', 'system', 'python', 'rclpy', 'rmw')
#: Exit code when a result could not be written (the report is printed all the same).
WRITE_FAILED = 3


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
    if not isinstance(result, dict) or not isinstance(result.get('machine'), dict):
        raise ValueError(f'{path}: not a benchmark result (no "machine")')
    missing = [key for key in MACHINE_KEYS if key not in result['machine']]
    if missing or not isinstance(result.get('repeat'), int):
        what = f'"machine" without {missing}' if missing else 'no whole "repeat"'
        raise ValueError(f'{path}: not a whole benchmark result ({what})')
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
        beyond its run-to-run spread, 2 for a bad option or file, :data:`WRITE_FAILED` if
        ``--output`` or ``--markdown`` could not be written (each is whole or not written)
    """
    parser = build_parser()
    options = parser.parse_args(args)
    compare_with = None if options.no_compare else options.compare
    if compare_with is None and not options.no_compare and DEFAULT_COMPARE.is_file():
        compare_with = DEFAULT_COMPARE
    if options.str_params is None and DEFAULT_STR_PARAMS.is_file():
        options.str_params = DEFAULT_STR_PARAMS
    try:  # read before anything is measured (or written over: --output may be it)
        output = options.output or (None if options.load is not None else
                                    Path('benchmark.json'))
        for path, label in ((output, '--output'), (options.markdown, '--markdown')):
            problem = None if path is None else file_problem(path, label)
            if problem is not None:  # found now, not after an hour of measuring
                raise ValueError(problem)
        stored = read_result(compare_with) if compare_with is not None else None
        results = read_result(options.load) if options.load is not None else None
        if results is None and 'lockstep' in options.sections and \
                options.str_params is not None:
            str_configuration(options.str_params)
    except ValueError as error:
        parser.error(str(error))
    measured = results is None
    if measured:
        results = measure(options, reference, reference_command)
    broken = (KeyError, TypeError, ValueError, AttributeError)
    try:
        report = markdown(results)
    except broken as error:
        if measured:
            raise  # our own result: a bug, not a bad file
        parser.error(f'{options.load}: not a whole benchmark result '
                     f'({type(error).__name__}: {error})')
    rows: list[dict[str, Any]] = []
    if stored is not None:
        try:
            rows = compare(stored, results)
            report += '\n' + comparison_markdown(rows, stored, results, compare_with)
        except broken as error:  # (the stored one: the new one made a report above)
            parser.error(f'{compare_with}: not a whole benchmark result '
                         f'({type(error).__name__}: {error})')
    print(report)
    written, failed = [], []
    jobs = []
    if output is not None:
        text = json.dumps(_plain(results), indent=2, allow_nan=False) + '\n'
        jobs.append((output, lambda path: path.write_text(text, encoding='utf-8')))
    if options.markdown is not None:
        jobs.append((options.markdown, lambda path: write_report(path, report,
                                                                 options.markdown)))
    for path, write in jobs:  # each whole or not there; one failing keeps the other
        try:
            write_atomically(path, write)
            written.append(path)
        except OSError as error:
            failed.append(path)
            log(f'cannot write {path}: {error.strerror or error}')
    if written:
        log('wrote ' + ', '.join(str(path) for path in written))
    if stored is not None:
        log(verdict_line(rows))
    if failed:
        return WRITE_FAILED
    return WORSE if any(row['verdict'] == 'worse' for row in rows) else 0


def write_report(path: Path, report: str, existing: Optional[Path] = None) -> None:
    """
    Write the Markdown report; in a file with :data:`REPORT_MARKER`, only below that line.

    So docs/benchmark.md keeps its guide when a run writes its report into it.

    :param path: the file to write
    :param report: the report
    :param existing: the file whose guide is kept (default: ``path``; another when ``path``
        is the partial file of an atomic write)
    """
    try:
        text = (existing or path).read_text(encoding='utf-8')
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
    results: dict[str, Any] = {'machine': machine(), 'repeat': options.repeat,
                               'missed_ticks_count': MISSED_TICKS_COUNT}
    sections = options.sections
    if 'core' in sections:
        log('core: controller tick')
        results['core'] = bench_core(options.repeat, reference or lesson_method())
    if 'lockstep' in sections:
        rows, duration, rate = [], options.lockstep_duration, 500.0  # the study's rate
        for mode, executor, repeats, function in (
                ('one process', 'events', options.repeat, bench_lockstep_one_process),
                ('one process', 'single', 1, bench_lockstep_one_process),
                ('one per node', 'events', options.repeat, bench_lockstep_processes),
                ('one per node', 'single', 1, bench_lockstep_processes)):
            walls = []
            for index in range(repeats):
                log(f'lockstep, {mode}, {executor}: run {index + 1}/{repeats}')
                walls.append(function(executor, duration, rate))
            wall = statistics.median(walls)
            rows.append({'mode': mode, 'executor': executor, 'wall_s': wall,
                         'runs': walls, 'real_time_factor': duration / wall})
        str_params = options.str_params
        if str_params is None:
            log(f'lockstep, direct_str: skipped (no --str-params, no {DEFAULT_STR_PARAMS} '
                'here)')
        else:
            runs = []
            for index in range(options.repeat):
                log(f'lockstep, one process, events, direct_str ({str_params}): run '
                    f'{index + 1}/{options.repeat}')
                runs.append(bench_lockstep_str(str_params, round(duration * rate)))
            wall = statistics.median(run['wall_s'] for run in runs)
            rows.append({'mode': 'one process', 'executor': 'events', 'law': 'direct_str',
                         'params': str(str_params), 'rate_hz': runs[0]['rate_hz'],
                         'ticks': runs[0]['ticks'], 'wall_s': wall,
                         'runs': [run['wall_s'] for run in runs],
                         'real_time_factor': runs[0]['ticks'] / runs[0]['rate_hz'] / wall})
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
                                           options.repeat, reference_command)
    if 'soak' in sections:
        log(f'soak: the four nodes at 500 Hz for {options.soak_duration:g} s')
        results['soak'] = bench_soak(options.soak_duration, 500.0)
    return results


if __name__ == '__main__':
    sys.exit(main())
