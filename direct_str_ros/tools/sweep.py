"""
``sweep``: the scenario run over a grid or a random sample of parameters, offline and fast.

Each run is the scenario ``run_scenario`` would run on the nodes with the same parameter files
and the swept values (the compiled offline loop computes the nodes' numbers bit for bit;
tested against ``run_scenario`` itself), on every core, with a progress line::

    sweep --params-file config/lesson_study.yaml --vary plant.measurement_delay=0:200:21

A swept parameter is ``node.name`` (or ``name`` if only one node has it; ``rate_hz`` is the
rate of all of them), with an index for one entry of a list (``plant.schedule_a[1]``). Its
values: ``start:stop:count`` (``count`` evenly spaced values, both ends included),
``v1,v2,...``, or, with ``--random N``, ``low:high`` (uniform; whole numbers for a whole-number
parameter). Writes ``sweep.csv`` (one row per run: the swept values, the RMS tracking error,
the final gains, whether the run stayed bounded, when it diverged, the lost measurements),
``sweep.png`` (for two swept parameters a heat map of the RMS, for one a curve) and
``sweep.json``: each checked before the first run, written as ``NAME.partial`` and renamed,
the CSV first, so that a late failure (a full disk) keeps what was computed.
"""

import argparse
import contextlib
import csv
from dataclasses import dataclass
from fractions import Fraction
import itertools
import json
import math
import multiprocessing
import os
from pathlib import Path
import re
import signal
import sys
import time
from typing import Any, Callable, Iterator, Optional, Sequence

from direct_str_ros.core.control_law import ignored_by
from direct_str_ros.core.sample_period import (
    DEFAULT_INPUT_TIMEOUT, MAX_DURATION, MAX_RATE_HZ, MIN_RATE_HZ, require_input_timeout,
    tick_count)
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.offline import compiled_loop
from direct_str_ros.offline.results_file import summarize_columns
from direct_str_ros.offline.sampled_loop import (
    CommandCache, NODE_CONFIGS, offline_parameters, run_ticks, Scenario, scenario_columns,
    scenario_from_parameters, simulate)
from direct_str_ros.tools.command_line import real, whole
from direct_str_ros.tools.output_files import directory_problem, partial_path, write_atomically
from direct_str_ros.tools.params_file import ParametersFileError
import numpy as np

#: The columns of sweep.csv after the swept parameters.
RESULT_COLUMNS = ('rms_tracking_error', 'final_gain_y', 'final_gain_r', 'bounded',
                  'diverged_at', 'lost_measurements')
RATE = 'rate_hz'
DEFAULT_RMS_FROM = 25.0
#: The most runs one sweep may ask for.
MAX_RUNS = 1_000_000
#: The nodes with inputs: each has ``input_timeout``, which the rate bounds.
NODES_WITH_INPUTS = ('reference_model', 'plant', 'controller')


class SweepError(ValueError):
    """A sweep that cannot be run as asked; the message names the value and the rule."""


@dataclass(frozen=True)
class Axis:
    """One swept parameter: where it goes and its values."""

    #: as the user wrote it, and the CSV column's name
    label: str
    node: Optional[str]
    name: str
    index: Optional[int]
    values: tuple


def resolve_name(text: str) -> tuple[Optional[str], str, Optional[int]]:
    """
    Find the parameter ``text`` names: ``node.name``, ``name`` or either with ``[index]``.

    :param text: what the user wrote before ``=``
    :return: ``(node, name, index)``; ``node`` is None for ``rate_hz``
    :raises SweepError: for a name no node has, one that several nodes have, or an index on
        a parameter that is not a list
    """
    match = re.fullmatch(r'(?:(\w+)\.)?(\w+)(?:\[(\d+)\])?', text.strip())
    if not match:
        raise SweepError(f"'{text}': a swept parameter is node.name, name or name[index]")
    node, name, index = match.group(1), match.group(2), match.group(3)
    if name == RATE and node is None:
        if index is not None:
            raise SweepError(f"'{text}': rate_hz is a number, not a list")
        return None, RATE, None
    owners = [owner for owner in NODE_CONFIGS if name in offline_parameters(owner)]
    if node is not None:
        if node not in NODE_CONFIGS:
            raise SweepError(f"'{text}': no node '{node}'; the nodes are {sorted(NODE_CONFIGS)}")
        if node not in owners:
            raise SweepError(f"'{text}': node '{node}' has no parameter '{name}' that the loop "
                             f'uses; its parameters are {sorted(offline_parameters(node))}')
    elif not owners:
        raise SweepError(f"'{text}': no node has a parameter '{name}' that the loop uses")
    elif len(owners) > 1:
        raise SweepError(f"'{text}': {' and '.join(owners)} both have '{name}': write "
                         f'{owners[0]}.{name} or {owners[1]}.{name}')
    else:
        node = owners[0]
    default = offline_parameters(node)[name]
    is_list = isinstance(default, (tuple, list))
    if index is not None and not is_list:
        raise SweepError(f"'{text}': {node}.{name} is not a list, it takes no [index]")
    if index is None and is_list:
        raise SweepError(f"'{text}': {node}.{name} is a list; sweep one entry, e.g. "
                         f'{node}.{name}[0]')
    return node, name, None if index is None else int(index)


def _kind(node: Optional[str], name: str) -> type:
    """Return the type of a parameter's value: float, int, bool or str."""
    if node is None:
        return float
    default = offline_parameters(node)[name]
    if isinstance(default, (tuple, list)):
        return float
    return type(default)


def _convert(text: str, kind: type, label: str) -> Any:
    text = text.strip()
    if kind is str:
        return text
    if kind is bool:
        if text.lower() not in ('true', 'false'):
            raise SweepError(f"{label}: '{text}' is not true or false")
        return text.lower() == 'true'
    if kind is int:
        try:  # exactly (a float holds whole numbers exactly up to 2**53 only)
            return int(text)
        except ValueError:
            pass  # 1e3, 5.0: whole numbers written as reals
    try:
        value = float(text)
    except ValueError:
        raise SweepError(f"{label}: '{text}' is not a number") from None
    if not math.isfinite(value):
        raise SweepError(f"{label}: '{text}' must be finite")
    if kind is int:
        if value != round(value):
            raise SweepError(f'{label}: {text} is not a whole number ({label} takes whole '
                             'numbers)')
        return int(round(value))
    return value


def parse_axis(text: str, random_runs: Optional[int]) -> tuple[Axis, Optional[tuple]]:
    """
    Parse one ``--vary NAME=VALUES``.

    :param text: the option's value
    :param random_runs: the ``--random`` sample size, None for a grid
    :return: ``(axis, bounds)``: for a grid the axis holds its values and ``bounds`` is None;
        for a random sample ``bounds`` is ``(low, high)`` and the values come later
    :raises SweepError: naming the part that is wrong and the rule
    """
    if '=' not in text:
        raise SweepError(f"--vary '{text}': write NAME=VALUES, e.g. controller.gamma_y=0.5:3:6")
    label, spec = (part.strip() for part in text.split('=', 1))
    node, name, index = resolve_name(label)
    kind = _kind(node, name)
    parts = spec.split(':')
    if random_runs is not None:
        if len(parts) != 2 or kind not in (int, float):
            raise SweepError(f"--vary {text}: with --random, a numeric parameter's range is "
                             'low:high')
        low, high = (_convert(part, kind, label) for part in parts)
        if not low < high:
            raise SweepError(f'--vary {text}: low must be below high')
        if kind is int and not -2 ** 63 <= low < high <= 2 ** 63 - 1:
            raise SweepError(f'--vary {text}: a whole-number range must lie in [-2^63, 2^63 - 1] '
                             '(what the random generator draws)')
        if kind is float and not math.isfinite(high - low):
            raise SweepError(f'--vary {text}: high - low must be finite (a uniform draw)')
        return Axis(label, node, name, index, ()), (low, high)
    if len(parts) == 3:
        if kind not in (int, float):
            raise SweepError(f'--vary {text}: {label} is not a number; list its values: a,b,c')
        start, stop = (_convert(part, kind, label) for part in parts[:2])
        try:
            count = int(parts[2])
        except ValueError:
            raise SweepError(f"--vary {text}: the count '{parts[2]}' is not a whole number") \
                from None
        if count < 1:
            raise SweepError(f'--vary {text}: the count must be >= 1')
        if count > MAX_RUNS:  # before the values are made: they would not fit in memory
            raise SweepError(f'--vary {text}: {count} values; a sweep has at most {MAX_RUNS} '
                             'runs')
        if kind is int:  # exactly: start + (stop - start) * i / (count - 1), whole or refused
            steps = [Fraction(stop - start) * i / max(count - 1, 1) for i in range(count)]
            for step in steps:
                if step.denominator != 1:
                    raise SweepError(f'{label}: {float(start + step):.12g} is not a whole '
                                     f'number ({label} takes whole numbers)')
            values = tuple(start + int(step) for step in steps)
        else:  # 12 significant digits: 0:0.5:6 gives 0.3, not linspace's 0.30000000000000004
            exact = np.linspace(start, stop, count)
            values = tuple(_convert(f'{value:.12g}', kind, label) for value in exact)
            if len(set(values)) < len(set(exact)):  # closer than that: every digit kept
                values = tuple(float(value) for value in exact)
    elif len(parts) == 1:
        values = tuple(_convert(part, kind, label) for part in spec.split(','))
    else:
        raise SweepError(f'--vary {text}: values are start:stop:count or a,b,c')
    return Axis(label, node, name, index, values), None


def value_count(text: str) -> Optional[int]:
    """
    Return how many values a grid's ``--vary NAME=VALUES`` gives, from the text alone.

    Nothing is made: the counts of a grid are multiplied and checked against
    :data:`MAX_RUNS` before any axis's values exist.

    :param text: the option's value
    :return: the count, None for a text :func:`parse_axis` refuses (it says why)
    """
    if '=' not in text:
        return None
    parts = text.split('=', 1)[1].split(':')
    if len(parts) == 1:
        return parts[0].count(',') + 1
    if len(parts) != 3:
        return None
    try:
        count = int(parts[2])
    except ValueError:
        return None
    return count if count >= 1 else None


def grid(axes: Sequence[Axis]) -> Iterator[tuple]:
    """
    Yield every combination of the axes' values, the last axis varying fastest.

    :param axes: the swept parameters
    :return: an iterator of value tuples, one per run
    """
    return itertools.product(*(axis.values for axis in axes))


def random_sample(axes: Sequence[Axis], bounds: Sequence[tuple], runs: int,
                  seed: int) -> list[tuple]:
    """
    Draw ``runs`` points uniformly in the axes' ranges (seeded: the same seed, the same runs).

    :param axes: the swept parameters
    :param bounds: ``(low, high)`` of each
    :param runs: how many points
    :param seed: the random generator's seed
    :return: one value tuple per run
    """
    generator = np.random.default_rng(seed)
    columns = []
    for axis, (low, high) in zip(axes, bounds):
        if _kind(axis.node, axis.name) is int:
            columns.append([int(value) for value in generator.integers(low, high,
                                                                       endpoint=True,
                                                                       size=runs)])
        else:
            columns.append([float(value) for value in generator.uniform(low, high, size=runs)])
    return list(zip(*columns))


def apply_values(table: dict[str, dict[str, Any]], rate_hz: float, axes: Sequence[Axis],
                 values: Sequence[Any]) -> tuple[dict[str, dict[str, Any]], float]:
    """
    Return the parameter table and rate of one run: the files' values with the swept ones.

    :param table: parameters by node, as the files give them
    :param rate_hz: the rate the files give
    :param axes: the swept parameters
    :param values: this run's value of each
    :return: ``(table, rate_hz)`` of the run
    """
    run = {node: dict(table.get(node, {})) for node in NODE_CONFIGS}
    for axis, value in zip(axes, values):
        if axis.node is None:
            rate_hz = value
            continue
        if axis.index is None:
            run[axis.node][axis.name] = value
            continue
        entries = list(run[axis.node].get(axis.name, offline_parameters(axis.node)[axis.name]))
        if axis.index >= len(entries):
            raise SweepError(f'{axis.label}: {axis.node}.{axis.name} has {len(entries)} '
                             f'entries, there is no entry {axis.index}')
        entries[axis.index] = value
        run[axis.node][axis.name] = entries
    return run, rate_hz


def run_summary(scenario: Scenario, rms_from: float,
                commands: Optional[CommandCache] = None) -> tuple:
    """
    Run one scenario with the compiled loop (pure Python without numba) and summarize it.

    :param scenario: the run
    :param rms_from: the RMS covers t >= this
    :param commands: the command columns runs of the sweep share (None: computed)
    :return: the values of :data:`RESULT_COLUMNS`
    """
    loop = compiled_loop.compiled_tick_loop() if compiled_loop.available() else run_ticks
    columns = simulate(scenario, loop, commands)
    summary = summarize_columns(columns, rms_from)
    # (the self-tuner has no gains: its runs leave these two columns empty)
    return (summary['rms_tracking_error'], summary.get('final_gain_y'),
            summary.get('final_gain_r'),
            not summary['diverged'], summary['diverged_at'], summary['lost_measurements'])


#: A worker's runs, given once when it starts (tasks are then ranges of indices).
_WORK: tuple[Sequence[Scenario], float] = ((), DEFAULT_RMS_FROM)


def _worker_start(scenarios: Sequence[Scenario], rms_from: float) -> None:
    global _WORK
    # Ctrl-C reaches the whole process group: the parent stops the pool and says so, the
    # workers leave without a traceback each
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORK = (scenarios, rms_from)
    if compiled_loop.available():
        compiled_loop.compiled_tick_loop()  # loads what the parent compiled into the cache


#: A worker's command columns, shared by its runs of the same command and model.
_COMMANDS = CommandCache()


def _run_range(bounds: tuple[int, int], work: Optional[tuple] = None,
               commands: Optional[CommandCache] = None) -> list[tuple]:
    scenarios, rms_from = work or _WORK
    commands = _COMMANDS if commands is None else commands
    return [run_summary(scenarios[index], rms_from, commands) for index in range(*bounds)]


#: How workers start: ``spawn`` (a fresh interpreter each) wherever the caller may have run
#: DDS, since a fork of a process with DDS's threads can deadlock (it did); ``fork`` only
#: for the ``sweep`` command's own process (:func:`command`), which starts no participant.
#: A forked worker inherits the loaded loop and the runs: no import, no cache load, no
#: pickled runs (2.4 s of the 14 s of 10,000 runs on two cores, docs/performance.md).
START_METHODS = ('spawn', 'fork')


def run_all(scenarios: Sequence[Scenario], rms_from: float, jobs: int,
            progress: Optional[Callable[[int, int, float], None]] = None,
            start_method: str = 'spawn') -> list[tuple]:
    """
    Run every scenario, ``jobs`` at a time, and return their summaries in order.

    :param scenarios: the runs
    :param rms_from: the RMS covers t >= this
    :param jobs: worker processes (1: in this process)
    :param progress: called with ``(runs done, runs, wall seconds since the loop was
        ready)`` as chunks complete
    :param start_method: one of :data:`START_METHODS` (``fork`` falls back to ``spawn``
        where the platform cannot fork)
    :return: one :data:`RESULT_COLUMNS` tuple per scenario
    :raises ValueError: for another start method
    """
    if start_method not in START_METHODS:
        raise ValueError(f'start_method {start_method!r} is not one of {START_METHODS}')
    if start_method not in multiprocessing.get_all_start_methods():
        start_method = 'spawn'
    if compiled_loop.available():  # compiled (or loaded from the cache) once, for all workers
        simulate(Scenario(duration=0.01), compiled_loop.compiled_tick_loop())
    size = max(1, min(200, len(scenarios) // (8 * jobs) or 1))
    chunks = [(start, min(start + size, len(scenarios)))
              for start in range(0, len(scenarios), size)]
    results: list[tuple] = []
    if jobs == 1:
        start, commands = time.monotonic(), CommandCache()
        for bounds in chunks:
            results += _run_range(bounds, (scenarios, rms_from), commands)
            if progress:
                progress(len(results), len(scenarios), time.monotonic() - start)
        return results
    # The runs go to each worker once, at its start (inherited by a forked one), and the
    # tasks are index ranges, so a pool stopped by Ctrl-C has no large task stuck in its pipe.
    with multiprocessing.get_context(start_method).Pool(
            jobs, initializer=_worker_start, initargs=(list(scenarios), rms_from)) as pool:
        start = time.monotonic()
        for part in pool.imap(_run_range, chunks):
            results += part
            if progress:
                progress(len(results), len(scenarios), time.monotonic() - start)
    return results


def build_parser() -> argparse.ArgumentParser:
    """
    Return the command-line parser of ``sweep``.

    :return: the parser
    """
    parser = argparse.ArgumentParser(prog='sweep', description=__doc__.splitlines()[1],
                                     epilog='example: sweep --vary controller.gamma_y=0.5:3:6 '
                                            '--vary plant.measurement_delay=0,50,100')
    parser.add_argument('--params-file', type=Path, metavar='FILE', action='append',
                        help='ROS 2 parameter file of the scenario, as for run_scenario (may '
                             'be given more than once; later files override earlier ones)')
    parser.add_argument('--vary', action='append', metavar='NAME=VALUES', required=True,
                        help='a swept parameter and its values (see above); once per parameter')
    parser.add_argument('--random', type=whole(1, at_most=MAX_RUNS), metavar='N',
                        help='N runs at random points of the ranges instead of the grid')
    parser.add_argument('--seed', type=whole(0), default=0,
                        help='seed of --random (default 0)')
    parser.add_argument('--duration', type=real(above=0.0, at_most=MAX_DURATION),
                        metavar='SECONDS',
                        help='simulated seconds of each run (default: as run_scenario)')
    parser.add_argument('--rate', type=real(above=0.0, at_least=MIN_RATE_HZ, at_most=MAX_RATE_HZ),
                        metavar='HZ',
                        help='sample rate (default: as run_scenario)')
    parser.add_argument('--rms-from', type=real(at_least=0.0), default=DEFAULT_RMS_FROM,
                        metavar='SECONDS', help='RMS error over t >= this (default 25)')
    parser.add_argument('--jobs', type=whole(1), default=os.cpu_count() or 1,
                        help='worker processes (default: one per core)')
    parser.add_argument('--output-dir', type=Path, default=Path('.'), metavar='DIR',
                        help='where to write sweep.csv, sweep.png, sweep.json (default: .)')
    parser.add_argument('--title', default='', help="the figure's title, before what it shows")
    parser.add_argument('--no-plot', action='store_true', help='skip sweep.png')
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    return parser


def prepare(options: argparse.Namespace) -> tuple[list[Axis], list[tuple], list[Scenario],
                                                  dict[str, list[str]]]:
    """
    Turn the options into the runs, every one validated before any runs.

    :param options: the parsed command line
    :return: ``(axes, values of each run, scenario of each run, node-only parameters)``
    :raises SweepError: for a sweep that cannot run, naming the value and the rule
    :raises ParametersFileError: for a file that is not a ROS 2 parameter file
    """
    from direct_str_ros.tools.scenario import (
        CLOCK, DEFAULT_DURATION, read_loops, scenario_rate, ScenarioError)
    try:
        if options.params_file:
            loops, clock, shared = read_loops(options.params_file)
        else:
            loops, clock, shared = {'/': {}}, {}, set()
        if len(loops) != 1:
            raise SweepError(f'the files describe {len(loops)} loops ({", ".join(sorted(loops))}'
                             '); a sweep runs one')
        (table,) = loops.values()
        rate = scenario_rate({**table, CLOCK: clock}, options.rate)
    except ScenarioError as error:
        raise SweepError(str(error)) from None
    duration = options.duration or clock.get('duration') or DEFAULT_DURATION
    if not options.random:  # from the counts, as whole numbers: no axis made yet
        count = math.prod(value_count(text) or 1 for text in options.vary)
        if count > MAX_RUNS:
            raise SweepError(f'the grid has {count} runs; at most {MAX_RUNS} (use --random)')
    parsed = [parse_axis(text, options.random) for text in options.vary]
    axes = [axis for axis, _ in parsed]
    labels = [(axis.node, axis.name, axis.index) for axis in axes]
    for position, key in enumerate(labels):
        if key in labels[:position]:
            raise SweepError(f'--vary {axes[position].label} is given twice')
    if options.random:  # at most MAX_RUNS (the option's rule)
        points = random_sample(axes, [bounds for _, bounds in parsed], options.random,
                               options.seed)
    else:
        points = list(grid(axes))
    scenarios = []
    unused: dict[str, list[str]] = {}
    built: dict = {}  # a part that no axis changes is made (and checked) once
    for values in points:
        run_table, run_rate = apply_values(table, rate, axes, values)
        try:
            scenario, unused = scenario_from_parameters(run_table, duration, run_rate, built)
            tick_count(duration, run_rate)  # the rate's and the duration's rules
            for node in NODES_WITH_INPUTS:  # (node-only, unused offline: the nodes' rule)
                require_input_timeout(run_table.get(node, {}).get(
                    'input_timeout', DEFAULT_INPUT_TIMEOUT), run_rate)
        except ParameterError as error:
            where = ', '.join(f'{axis.label}={value!r}' for axis, value in zip(axes, values))
            raise SweepError(f'the run with {where}: {error}') from None
        scenarios.append(scenario)
    # as run_scenario's nodes refuse them: a name a node does not have (one of /** need not
    # be every node's, but some node's)
    for node, names in unused.items():  # node-only, or not a parameter of the node at all
        unknown = [name for name in names if not node_declares(node, name) and
                   name not in shared]
        if unknown:
            raise SweepError(f"node '{node}' has no parameters {unknown}")
    nobody = sorted(name for name in shared if not any(
        node_declares(node, name) for node in (*NODE_CONFIGS, CLOCK)))
    if nobody:
        raise SweepError(f'no node has the /** parameters {nobody}')
    laws = sorted({scenario.control_law.law for scenario in scenarios})
    for axis in axes:  # as the controller says: a parameter of another law changes nothing
        owners = {ignored_by(law).get(axis.name) for law in laws} if \
            axis.node in (None, 'controller') else {None}
        if None not in owners:
            raise SweepError(f"--vary {axis.label}: law {', '.join(laws)} does not use it (a "
                             f"parameter of law {', '.join(sorted(owners))}): every run "
                             'would be the same; set controller.law')
    check_run_memory(scenarios, min(options.jobs, len(scenarios)))
    return axes, points, scenarios, unused


#: The share of the machine's memory the workers' runs may hold at once.
MEMORY_SHARE = 0.5


def check_run_memory(scenarios: Sequence[Scenario], jobs: int) -> None:
    """
    Refuse runs whose columns would not fit in memory, ``jobs`` of them at once.

    A run holds every tick's columns (8 bytes each, and two more for its noise draws) until
    it is summarized; a long run at a high rate (``--duration 1e9``) once failed in the
    workers, asking NumPy for terabytes.

    :param scenarios: the runs
    :param jobs: the workers that hold a run each
    :raises SweepError: naming the longest run, what it holds and the limit
    """
    longest = max(scenarios, key=lambda scenario: tick_count(scenario.duration,
                                                             scenario.rate_hz))
    ticks = tick_count(longest.duration, longest.rate_hz)
    needed = ticks * (len(scenario_columns(longest)) + 2) * 8
    memory = os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES')
    limit = MEMORY_SHARE * memory / max(jobs, 1)
    if needed > limit:
        raise SweepError(
            f'a run of {longest.duration:g} s at {longest.rate_hz:g} Hz ({ticks} ticks) holds '
            f'{needed / 2**30:.3g} GiB of columns; at most {limit / 2**30:.3g} GiB each for '
            f'{jobs} workers here (half of the {memory / 2**30:.3g} GiB of memory): shorten '
            '--duration or lower the rate')


def node_declares(node: str, name: str) -> bool:
    """
    Tell whether a node of the loop declares a parameter (as ``run_scenario``'s nodes would).

    :param node: a node of the loop
    :param name: the parameter
    :return: True if the node has it
    """
    from direct_str_ros.nodes import (controller_node, lockstep_clock_node, plant_node,
                                      reference_generator_node, reference_model_node)
    from direct_str_ros.nodes.parameters import declares
    schema, has_inputs = {  # each node's schema, and whether it has inputs
        'controller': (controller_node.SCHEMA, True), 'plant': (plant_node.SCHEMA, True),
        'lockstep_clock': (lockstep_clock_node.SCHEMA, False),
        'reference_model': (reference_model_node.SCHEMA, True),
        'reference_generator': (reference_generator_node.SCHEMA, False)}[node]
    return declares(schema.names(), has_inputs, name)


def _cell(value: Any) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return '1' if value else '0'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def prepare_outputs(directory: Path, names: Sequence[str]) -> dict[str, Path]:
    """
    Check, before the first run, that every output can be written.

    Each output is written as ``NAME.partial`` and renamed, so neither may be a directory,
    and a probe byte written to the partial file (then removed) must succeed: a directory in
    the way, a read-only or a full filesystem is found before the runs, not after them.

    :param directory: the output directory (created if missing)
    :param names: the files to write there
    :return: the path of each name
    :raises SweepError: naming the path and the problem
    """
    problem = directory_problem(directory)
    if problem is not None:
        raise SweepError(problem)
    paths = {name: directory / name for name in names}
    for path in paths.values():
        partial = partial_path(path)
        for target in (path, partial):
            if target.is_dir():
                raise SweepError(f'{target} is a directory: cannot write the result there')
        try:
            partial.unlink(missing_ok=True)  # left by an interrupted sweep
            with open(partial, 'xb') as probe:
                probe.write(b'\n')
            partial.unlink()
        except OSError as error:
            with contextlib.suppress(OSError):
                partial.unlink(missing_ok=True)
            raise SweepError(f'cannot write {path}: {_reason(error)}') from None
    return paths


def _reason(error: OSError) -> str:
    """Return an OSError's number and reason without its file name (often the partial)."""
    return f'[Errno {error.errno}] {error.strerror}' if error.strerror else str(error)


def write_results(path: Path, axes: Sequence[Axis], points: Sequence[tuple],
                  results: Sequence[tuple]) -> None:
    """
    Write sweep.csv: a row per run; empty cells for values that are not finite.

    :param path: the file (written as ``sweep.csv.partial``, then renamed)
    :param axes: the swept parameters
    :param points: each run's values
    :param results: each run's :data:`RESULT_COLUMNS`
    """
    def write(partial: Path) -> None:
        with open(partial, 'w', newline='', encoding='utf-8') as file:
            writer = csv.writer(file, lineterminator='\n')
            writer.writerow(['run', *(axis.label for axis in axes), *RESULT_COLUMNS])
            for run, (values, result) in enumerate(zip(points, results)):
                writer.writerow([run, *map(_cell, values), *map(_cell, result)])
    write_atomically(path, write)


def plot_sweep(path: Path, axes: Sequence[Axis], points: Sequence[tuple],
               results: Sequence[tuple], random: bool, title: str) -> bool:
    """
    Draw sweep.png: a heat map of the RMS over two swept parameters, a curve over one.

    Parameters given a single value are named in the title, not drawn.

    :param path: the file
    :param axes: the swept parameters
    :param points: each run's values
    :param results: each run's :data:`RESULT_COLUMNS`
    :param random: True for a random sample (a scatter instead of a heat map)
    :param title: the figure's title
    :return: False if there is no figure for this sweep (more than two parameters take more
        than one value, or one of them is text)
    """
    shown_axes = [i for i, axis in enumerate(axes) if random or len(axis.values) > 1]
    fixed = [f'{axis.label} = {axis.values[0]}' for i, axis in enumerate(axes)
             if i not in shown_axes]
    numeric = all(_kind(axes[i].node, axes[i].name) in (int, float) for i in shown_axes)
    if not 1 <= len(shown_axes) <= 2 or not numeric:
        return False
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rms = np.array([math.nan if result[0] is None else result[0] for result in results])
    bounded = np.array([result[3] for result in results])
    coordinates = [np.array([values[i] for values in points], dtype=float)
                   for i in shown_axes]
    labels = [axes[i].label for i in shown_axes]
    figure, axis = plt.subplots(figsize=(8, 5.5), constrained_layout=True)
    if len(shown_axes) == 1:
        x = coordinates[0]
        axis.semilogy(x[bounded], rms[bounded], 'o-', label='bounded')
        if (~bounded).any():
            top = np.nanmax(rms[bounded]) if bounded.any() else 1.0
            axis.semilogy(x[~bounded], np.full((~bounded).sum(), top), 'rx', markersize=9,
                          label='diverged')
        axis.set_xlabel(labels[0])
        axis.set_ylabel('RMS tracking error')
        axis.grid(True, which='both')
        axis.legend()
    else:
        with np.errstate(divide='ignore', invalid='ignore'):
            level = np.where(bounded, np.log10(rms), np.nan)
        if random:
            x, y = coordinates
            shown = axis.scatter(x[bounded], y[bounded], c=level[bounded], cmap='viridis', s=12)
            axis.scatter(x[~bounded], y[~bounded], marker='x', color='red', s=16,
                         label='diverged')
            if (~bounded).any():
                axis.legend(loc='upper right')
        else:
            xs, ys = (axes[i].values for i in shown_axes)
            image = level.reshape(len(xs), len(ys)).T
            shown = axis.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(image),
                                    cmap='viridis', shading='flat')
            axis.set_facecolor('#d62728')  # diverged cells show the background
        figure.colorbar(shown, ax=axis, label='log10 RMS tracking error (red: diverged)')
        axis.set_xlabel(labels[0])
        axis.set_ylabel(labels[1])
    axis.set_title(title + ('\n' + ', '.join(fixed) if fixed else ''))
    try:
        figure.savefig(path, dpi=110, format='png')
    finally:
        plt.close(figure)
    return True


def _edges(values: Sequence[float]) -> np.ndarray:
    """Return the cell edges around sorted grid values (for pcolormesh)."""
    centres = np.array(values, dtype=float)
    if centres.size == 1:
        return np.array([centres[0] - 0.5, centres[0] + 0.5])
    middles = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate([[2 * centres[0] - middles[0]], middles,
                           [2 * centres[-1] - middles[-1]]])


def command() -> int:
    """
    Run the ``sweep`` command: :func:`main` in a process of its own, its workers forked.

    :return: the exit code of :func:`main`
    """
    return main(start_method='fork')


def main(args: Optional[list[str]] = None, start_method: str = 'spawn') -> int:
    """
    Run a sweep from the command line.

    :param args: command-line arguments (``sys.argv[1:]`` when None)
    :param start_method: how workers start (:data:`START_METHODS`; ``fork`` only in a process
        that has run no DDS participant)
    :return: the exit code: 0, 2 for a sweep that cannot run (nothing run, nothing written),
        3 if the runs completed but an output could not be written (one line each; the others
        are written, the CSV first), 130 if interrupted
    """
    options = build_parser().parse_args(args)
    started = time.monotonic()
    try:
        axes, points, scenarios, unused = prepare(options)
        paths = prepare_outputs(options.output_dir, ['sweep.csv', 'sweep.json'] +
                                ([] if options.no_plot else ['sweep.png']))
    except (SweepError, ParametersFileError, OSError) as error:
        print(f'sweep: error: {error}', file=sys.stderr)
        return 2
    for node, names in unused.items():
        print(f'sweep: {node}: {", ".join(names)} matter only on the nodes, not in the loop',
              file=sys.stderr)
    compiled = compiled_loop.available()
    if not options.quiet:
        print(f'sweep: {len(scenarios)} runs of {scenarios[0].duration:g} s, {options.jobs} '
              f'worker(s), {"compiled" if compiled else "pure-Python (no numba)"} loop',
              file=sys.stderr, flush=True)
        if compiled and not compiled_loop.cache_directory().is_dir():
            print(f'sweep: compiling the loop (once: cached in '
                  f'{compiled_loop.cache_directory()})', file=sys.stderr, flush=True)
    bar = None if options.quiet else ProgressLine(sys.stderr)
    try:
        results = run_all(scenarios, options.rms_from, min(options.jobs, len(scenarios)),
                          bar.update if bar else None, start_method)
    except KeyboardInterrupt:
        print('\nsweep: interrupted; no results written', file=sys.stderr)
        return 130
    if bar:
        bar.close()
    wall = time.monotonic() - started
    # the best run: the smallest RMS of a bounded run (none if no bounded run has an RMS:
    # every run diverged, or none has a sample at t >= rms_from)
    ranked = [i for i, result in enumerate(results) if result[3] and result[0] is not None]
    best = min(ranked, key=lambda i: results[i][0]) if ranked else None
    n_bounded = sum(1 for result in results if result[3])
    summary = {
        'runs': len(results), 'bounded': n_bounded,
        'swept': [axis.label for axis in axes],
        'best': None if best is None else {
            'run': best, **dict(zip((axis.label for axis in axes), points[best])),
            'rms_tracking_error': results[best][0]},
        'duration': scenarios[0].duration, 'rms_from': options.rms_from,
        'jobs': options.jobs, 'compiled': compiled, 'wall_seconds': wall,
        'runs_per_second': len(results) / wall if wall > 0 else None,
    }
    title = (f'{options.title}: ' if options.title else '') + \
        f'{len(scenarios)} runs, RMS error for t >= {options.rms_from:g} s'
    # the CSV first, the figure (the largest) last: a full disk keeps what fits
    writers = {  # each as NAME.partial, then renamed
        'sweep.csv': lambda path: write_results(path, axes, points, results),
        'sweep.json': lambda path: write_atomically(path, lambda partial: partial.write_text(
            json.dumps(summary, indent=2) + '\n', encoding='utf-8')),
        'sweep.png': lambda path: write_atomically(path, lambda partial: plot_sweep(
            partial, axes, points, results, bool(options.random), title)),
    }
    written, failed = [], False
    for name, path in paths.items():
        try:
            if writers[name](path) is not False:
                written.append(path)
        except OSError as error:
            failed = True
            kept = '' if paths['sweep.csv'] not in written else \
                f'; the results are in {paths["sweep.csv"]}'
            if path.exists() and not path.is_dir():  # an earlier sweep's: not of these runs
                with contextlib.suppress(OSError):
                    path.unlink()
                    kept += f' (the {path.name} of an earlier sweep removed)'
            print(f'sweep: error: cannot write {path}: {_reason(error)}{kept}', file=sys.stderr)
    figure = options.output_dir / 'sweep.png'
    if figure not in written and figure.is_file():  # an earlier sweep's, beside these results
        with contextlib.suppress(OSError):
            figure.unlink()
            print(f'sweep: removed {figure} of an earlier sweep (no figure of these runs)',
                  file=sys.stderr)
    if best is not None:
        found = f'smallest RMS {results[best][0]!r} at run {best} (' + ', '.join(
            f'{axis.label}={value!r}' for axis, value in zip(axes, points[best])) + ')'
    elif n_bounded:
        found = f'no RMS: no bounded run has a sample at t >= {options.rms_from:g} s (runs of ' \
            f'{scenarios[0].duration:g} s)'
    else:
        found = 'no RMS: no run stayed bounded'
    print(f'{n_bounded} of {len(results)} runs bounded; {found}; {wall:.1f} s wall')
    if written:
        print('Wrote ' + ', '.join(str(path) for path in written))
    if failed:
        return 3
    return 0


class ProgressLine:
    """
    A progress line on a terminal (rewritten in place), or a line every 10% elsewhere.

    :param stream: where to write it
    """

    def __init__(self, stream) -> None:
        self._stream = stream
        self._tty = stream.isatty()
        self._shown = -1

    def update(self, done: int, total: int, wall: float) -> None:
        """
        Show that ``done`` of ``total`` runs are done after ``wall`` seconds.

        :param done: runs done
        :param total: runs in all
        :param wall: wall seconds since the start
        """
        tenth = 10 * done // total
        if not self._tty and tenth == self._shown and done < total:
            return
        self._shown = tenth
        width = 30
        filled = width * done // total
        left = wall * (total - done) / done if done else math.inf
        text = (f'[{"#" * filled}{"." * (width - filled)}] {done}/{total} runs, '
                f'{wall:.1f} s, about {left:.0f} s to go')
        if self._tty:
            self._stream.write('\r' + text)
        else:
            self._stream.write(text + '\n')
        self._stream.flush()

    def close(self) -> None:
        """End the line."""
        if self._tty:
            self._stream.write('\n')
            self._stream.flush()


if __name__ == '__main__':
    sys.exit(command())
