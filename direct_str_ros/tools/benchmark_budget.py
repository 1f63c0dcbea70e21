"""
The benchmark's ``budget`` section: where one lockstep tick of the lesson's study goes.

Per node and for the clock, the microseconds of each part of a tick
(:data:`~direct_str_ros.nodes.tick_log.PARTS`) from the nodes' own timing logs, the
publications and deliveries per tick, and what is left outside the callbacks (executor, DDS,
rclpy) (:func:`tick_budget`); measured as ``run_scenario`` runs the study (:func:`bench_budget`),
spread over repeated runs (:func:`budget_spread`) and reported (:func:`budget_markdown`).
"""

from pathlib import Path
from typing import Any

from direct_str_ros.tools.benchmark_runs import spread, spread_cell
import numpy as np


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
        parts = ' | '.join(spread_cell(node['parts_us'][part]) for part in PARTS)
        lines.append(f"| {name} | {parts} | {spread_cell(node['total_us'])} | "
                     f"{spread_cell(node['publications'], 2)} | "
                     f"{spread_cell(node['deliveries'], 2)} |")
    blank = ' | '.join([''] * len(PARTS))
    lines += [f"| all nodes and the clock | {blank} | {spread_cell(budget['accounted_us'])} | "
              f"{sum(n['publications']['median'] for n in budget['nodes'].values()):.2f} | "
              f"{sum(n['deliveries']['median'] for n in budget['nodes'].values()):.2f} |",
              f"| outside the callbacks | {blank} | {spread_cell(budget['outside_us'])} | | |",
              f"| the tick (measured) | {blank} | {spread_cell(budget['tick_us'])} | | |", '']
    return lines
