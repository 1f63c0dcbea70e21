"""
The benchmark's budget per lockstep tick: its accounting, its arithmetic, a short real run.

The short run's counts are checked against what the run's topology implies, computed here
from the publishers and subscriptions each node reports: every data topic (std_msgs) and
``/clock`` carry one message per tick from each of their publishers, so a node publishes one
message per tick on each such publisher, and a subscription receives one per tick from each
publisher of its topic.
"""

import json
import re
from time import monotonic_ns

from direct_str_ros.nodes.tick_log import (
    CLOCK, COUNTS, GATE, load, PARTS, PUBLISH, RECEIVE, SHELL, TickLog, UPDATE)
from direct_str_ros.tools.benchmark import main
from direct_str_ros.tools.benchmark_budget import tick_budget
import numpy as np
import pytest

#: The message types published once per tick by each of their publishers (docs/interface.md:
#: one Float64 per signal per tick, the self-tuner's Float64MultiArray, the clock's Clock).
PER_TICK_TYPES = {'std_msgs/Float64', 'std_msgs/Float64MultiArray', 'rosgraph_msgs/Clock'}
NODES = ('reference_generator', 'reference_model', 'plant', 'controller', 'lockstep_clock')


def test_a_nested_region_is_counted_once():
    log = TickLog(())
    started, accounted = monotonic_ns(), log.accounted_ns
    log.add(GATE, 1_000)  # a nested part, measured inside the region
    log.tick_parts(monotonic_ns(), monotonic_ns(), monotonic_ns(), monotonic_ns(), 3)
    nested = log.accounted_ns - accounted
    ended = log.close(RECEIVE, started, accounted)
    # every nanosecond of the region is in exactly one part
    assert sum(log.part_ns) == log.accounted_ns == ended - started
    assert log.part_ns[RECEIVE] == ended - started - nested
    assert log.part_ns[GATE] == 1_000 and log.publications == 3
    assert log.last_ns == ended


def test_tick_parts_split_the_tick_at_its_instants():
    log = TickLog(())
    log.tick_parts(100, 130, 180, 260, 2)
    assert log.part_ns[UPDATE] == 50 and log.part_ns[PUBLISH] == 80
    # the shell: before the update, and from the publications to the end (now)
    assert log.part_ns[SHELL] == 30 + log.last_ns - 260


def test_another_nodes_code_in_a_tick_is_in_none_of_its_parts_and_counted_once():
    # a lockstep clock fed from a node's publication runs inside that node's tick, inside
    # the region (its clock callback) the tick runs in: the node's parts leave it out
    log, fed = TickLog(()), []
    feed = log.foreign(fed.append)
    started, accounted = monotonic_ns(), log.accounted_ns
    tick_started = monotonic_ns()
    taken = monotonic_ns()
    before = log.foreign_ns
    feed('estimate')  # during the update
    updated = monotonic_ns()
    during_update = log.foreign_ns - before
    feed('control')  # during the publications
    published = monotonic_ns()
    during_publish = log.foreign_ns - before - during_update
    log.tick_parts(tick_started, taken, updated, published, 1, (during_update, during_publish))
    ended = log.close(CLOCK, started, accounted)
    assert fed == ['estimate', 'control']
    assert during_update > 0 and during_publish > 0
    assert log.part_ns[UPDATE] == updated - taken - during_update
    assert log.part_ns[PUBLISH] == published - updated - during_publish
    # the region and its parts, with the foreign time, make the region's time exactly once
    assert sum(log.part_ns) + log.foreign_ns == log.accounted_ns == ended - started
    assert log.foreign_ns == during_update + during_publish


def test_a_nodes_own_region_inside_another_nodes_code_is_counted_once():
    # run_scenario: the plant hands y to the controller inside its publish (foreign), and
    # the controller's control, handed back, is the plant's own receive nested in that
    log = TickLog(())

    def controller(sample):
        started, accounted = monotonic_ns(), log.accounted_ns
        while monotonic_ns() - started < 200_000:  # the plant taking the control, 0.2 ms
            pass
        log.close(RECEIVE, started, accounted)
    feed = log.foreign(controller)
    started, accounted = monotonic_ns(), log.accounted_ns
    taken = monotonic_ns()
    updated, before = monotonic_ns(), log.accounted_ns
    feed('y')
    published = monotonic_ns()
    log.tick_parts(started, taken, updated, published, 1, (0, log.accounted_ns - before))
    ended = log.close(CLOCK, started, accounted)
    assert log.part_ns[RECEIVE] >= 200_000
    # the nested receive is in its part only: not in the foreign time, not in the publish
    assert log.foreign_ns < published - updated - log.part_ns[RECEIVE] + 1
    assert sum(log.part_ns) + log.foreign_ns == log.accounted_ns == ended - started


def test_a_repeated_clock_time_is_a_repeated_delivery():
    log, received = TickLog(()), []
    timed = log.timed_callback(received.append, CLOCK, lambda message: message)
    for message in (1, 1, 2, 3, 3, 3):
        timed(message)
    assert received == [1, 1, 2, 3, 3, 3]
    assert (log.deliveries, log.repeated_deliveries) == (3, 3)
    assert log.part_ns[CLOCK] > 0


def synthetic(window_ns, last_ns, window_part_ns, part_ns, window_counts, counts,
              publishers=(), subscriptions=()):
    return {'windowed': np.array(True), 'window_ns': np.array([window_ns, last_ns]),
            'window_part_ns': np.array(window_part_ns), 'part_ns': np.array(part_ns),
            'window_counts': np.array(window_counts), 'counts': np.array(counts),
            'publishers': np.array(publishers, dtype=str).reshape(-1, 2),
            'subscriptions': np.array(subscriptions, dtype=str).reshape(-1, 2)}


def test_budget_of_known_logs():
    # 10 steady ticks from t = 1000 ns to 41000 ns: a tick is 4 us.
    a = synthetic(1_000, 40_000, [5, 0, 0, 0, 0, 0, 0], [5 + 2_000, 0, 3_000, 0, 0, 0, 0],
                  [1, 1, 0, 0], [11, 11, 25, 0], [('/x', 'std_msgs/Float64')])
    clock = synthetic(2_000, 41_000, [0] * 7, [0, 1_000, 0, 4_000, 0, 0, 500],
                      [1, 1, 0, 0], [11, 11, 10, 2])
    budget = tick_budget({'a': a, 'lockstep_clock': clock})
    assert budget['ticks'] == 10
    assert budget['tick_us'] == pytest.approx(4.0)
    assert budget['nodes']['a']['parts_us'] == pytest.approx(
        {'receive': 0.2, 'gate': 0.0, 'update': 0.3, 'publish': 0.0, 'clock': 0.0,
         'diagnostics': 0.0, 'shell': 0.0})
    assert budget['nodes']['lockstep_clock']['total_us'] == pytest.approx(0.55)
    assert budget['accounted_us'] == pytest.approx(1.05)
    assert budget['outside_us'] == pytest.approx(4.0 - 1.05)
    assert budget['nodes']['a']['deliveries'] == pytest.approx(2.5)
    assert budget['nodes']['lockstep_clock']['repeated_deliveries'] == 2
    assert budget['topology']['a']['publishes'] == [['/x', 'std_msgs/Float64']]
    assert list(PARTS) == list(budget['nodes']['a']['parts_us'])


def test_a_log_without_a_steady_window_is_refused():
    log = synthetic(0, 0, [0] * 7, [0] * 7, [0] * 4, [1, 1, 0, 0])
    log['windowed'] = np.array(False)
    with pytest.raises(ValueError, match='the timing log of lockstep_clock has no steady'):
        tick_budget({'lockstep_clock': log})


def test_the_clock_timing_log_directory_must_exist(ros):
    from direct_str_ros.core.validation import ParameterError
    from direct_str_ros.nodes.lockstep_clock_node import LockstepClock
    from rclpy.parameter import Parameter
    with pytest.raises(ParameterError, match="'timing_log' = '/nonexistent/c.npz' is invalid: "
                       'its directory must exist'):
        ros.node(LockstepClock(context=ros.context, parameter_overrides=[
            Parameter('timing_log', value='/nonexistent/c.npz')]))


def expected_counts(topology):
    """Return each node's publications and deliveries per tick, from the topology alone."""
    per_tick = {}  # topic -> publishers that publish on it every tick
    for node in topology.values():
        for topic, kind in node['publishes']:
            if kind in PER_TICK_TYPES:
                per_tick[topic] = per_tick.get(topic, 0) + 1
    # run_scenario serializes a sample only while a subscription of another node reads it
    # (the nodes feed one another in its process; the clock's watch of /clock is its own)
    read = {topic for name, node in topology.items() for topic, _ in node['subscribes']
            if topic not in {published for published, _ in node['publishes']}}
    return {name: (sum(kind in PER_TICK_TYPES and topic in read
                       for topic, kind in node['publishes']),
                   sum(per_tick.get(topic, 0) for topic, _ in node['subscribes']
                       if topic in read),
                   sum(topic in per_tick and topic in read and topic != '/clock'
                       for topic, _ in node['subscribes']))
            for name, node in topology.items()}


def test_a_short_run_has_every_part_of_every_node_and_the_topology_counts(tmp_path):
    output, report = tmp_path / 'b.json', tmp_path / 'b.md'
    assert main(['--sections', 'budget', '--repeat', '2', '--lockstep-duration', '2',
                 '--budget-rate', '50', '--no-compare', '--output', str(output),
                 '--markdown', str(report)]) == 0
    budget = json.loads(output.read_text())['budget']
    assert tuple(budget['nodes']) == NODES
    ticks = budget['ticks']
    assert ticks == 2 * 50 - 1  # the steady ticks: all but the first
    expected = expected_counts(budget['topology'])
    # in run_scenario's one process the nodes hand one another their samples and the clock
    # its time by calls: nothing subscribes but the clock's watch of /clock (for intruders)
    assert {name: node['subscribes'] for name, node in budget['topology'].items()} == {
        **{name: [] for name in NODES[:-1]}, 'lockstep_clock': [['/clock', 'rosgraph_msgs/Clock']]}
    assert set(expected.values()) == {(0, 0, 0)}  # so no sample is serialized or delivered
    for name, node in budget['nodes'].items():
        assert list(node['parts_us']) == list(PARTS)
        publications, deliveries, data_inputs = expected[name]
        for run in range(budget['runs']):
            assert node['publications']['runs'][run] == publications
            # each data subscription may gain or miss one sample at the window's two edges
            received = node['deliveries']['runs'][run] * ticks
            assert abs(received - deliveries * ticks) <= data_inputs + 1e-9, name
            assert node['repeated_deliveries']['runs'][run] >= 0
        # what each node's callbacks do shows in their parts
        parts = {part: value['median'] for part, value in node['parts_us'].items()}
        assert parts['publish'] > 0 and parts['gate'] > 0  # (the clock: giving its time)
        # the samples fed by their publishers: the clock's sync topics, the nodes' inputs
        assert (parts['receive'] > 0) == (name != 'reference_generator'), name
        if name != 'lockstep_clock':
            assert parts['update'] > 0 and parts['clock'] > 0 and parts['shell'] > 0
        assert node['total_us']['runs'] == pytest.approx(
            [sum(node['parts_us'][part]['runs'][run] for part in PARTS)
             for run in range(budget['runs'])])
    for run in range(budget['runs']):
        accounted = sum(node['total_us']['runs'][run] for node in budget['nodes'].values())
        assert accounted == pytest.approx(budget['accounted_us']['runs'][run])
        assert accounted <= budget['tick_us']['runs'][run]
        assert budget['outside_us']['runs'][run] >= 0
    table = report.read_text().split('## Where a lockstep tick goes', 1)[1]
    header = next(line for line in table.splitlines() if line.startswith('| node |'))
    assert [cell.strip() for cell in header.strip('|').split('|')] == \
        ['node', *PARTS, 'sum', 'publications', 'deliveries']
    for name in NODES:
        row = next(line for line in table.splitlines() if line.startswith(f'| {name} |'))
        cells = [cell.strip() for cell in row.strip('|').split('|')][1:]
        assert len(cells) == len(PARTS) + 3
        assert all(re.fullmatch(r'-?\d+\.\d+ \(-?\d+\.\d+--?\d+\.\d+\)', cell)
                   for cell in cells), row


def test_a_timing_log_keeps_the_nodes_endpoints(tmp_path):
    from direct_str_ros.tools.scenario import run_nodes
    path = tmp_path / 'plant.npz'
    run_nodes({'plant': {'timing_log': str(path)}}, 0.1, 50.0)
    log = load(path)
    assert ['/plant_output', 'std_msgs/Float64'] in log['publishers'].tolist()
    # in run_scenario's process its control and its time come by calls, not subscriptions
    assert log['subscriptions'].tolist() == []
    assert dict(zip(COUNTS, log['counts'].tolist()))['ticks'] == 5


def test_a_timing_log_describes_a_nodes_subscriptions():
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from std_msgs.msg import Float64
    context = Context()
    rclpy.init(context=context)
    try:
        node = Node('described', context=context)
        try:
            node.create_subscription(Float64, 'control', lambda message: None, 10)
            node.create_publisher(Float64, 'plant_output', 10)
            log = TickLog(())
            log.describe_node(node)
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert log.subscriptions == [('/control', 'std_msgs/Float64')]
    assert ('/plant_output', 'std_msgs/Float64') in log.publishers
