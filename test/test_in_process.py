"""
A loop's nodes in one process on wall-clock time, handing one another their samples by calls.

Nothing here is timed: each test waits (bounded) for what the nodes report on
``/diagnostics`` and publish to an observer, with no subscription left between them.
"""

import gc
import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from direct_str_ros.nodes.executors import frozen_startup
from direct_str_ros.nodes.in_process import deliver_in_process, guard_in_reader
from direct_str_ros.tools.scenario import NODES
from helpers import Driver, spin_until
import pytest
from rclpy.parameter import Parameter

#: Every input of a loop by call: (topic, reader), as the loop's wiring reads them.
LOOP_INPUTS = [('reference', 'reference_model'), ('control', 'plant'),
               ('reference', 'controller'), ('plant_output', 'controller'),
               ('model_output', 'controller')]


def loop(ros, namespace, **controller):
    """Make a loop's four nodes on wall-clock time at 100 Hz in ``namespace``."""
    overrides = {'controller': [Parameter(name, value=value)
                                for name, value in controller.items()]}
    return {name: ros.node(node_class(context=ros.context, namespace=namespace,
                                      parameter_overrides=[Parameter('rate_hz', value=100.0),
                                                           *overrides.get(name, [])]))
            for name, node_class in NODES.items()}


def reports_of(driver, namespace):
    """Keep every status of the loop's nodes published on /diagnostics, by node and task."""
    reports: dict[tuple[str, str], list[DiagnosticStatus]] = {}

    def keep(message: DiagnosticArray) -> None:
        for status in message.status:
            node, _, task = status.name.partition(': ')
            prefix = namespace.strip('/')
            if node.startswith(prefix + '/') or not prefix and '/' not in node:
                reports.setdefault((node.rpartition('/')[2], task), []).append(status)
    driver.create_subscription(DiagnosticArray, '/diagnostics', keep, 100)
    return reports


def test_a_loop_in_one_process_adapts_with_every_sample_given_by_call(ros):
    nodes = loop(ros, '/by_call')
    delivered = deliver_in_process(list(nodes.values()))
    assert delivered == [(f'/by_call/{topic}', f'/by_call/{reader}')
                         for topic, reader in LOOP_INPUTS]
    assert all(node.read_topics() == [] for node in nodes.values())  # no subscription left
    driver = ros.node(Driver(ros.context, listen_to=('/by_call/control',
                                                     '/by_call/controller/gain_r')))
    reports = reports_of(driver, '/by_call')
    executor = ros.executor(*nodes.values(), driver, kind='events')
    # OK while adapting needs every input fresh: the samples arrive, by call only
    spin_until(executor, lambda: any(
        status.level == DiagnosticStatus.OK and status.message == 'adapting'
        for status in reports.get(('controller', 'adaptive control'), [])[1:]),
        timeout=60.0, what='the controller to report OK while adapting')
    count = len(driver.received['/by_call/control'])
    spin_until(executor, lambda: len(driver.received['/by_call/control']) >= count + 50,
               timeout=60.0, what='50 more control samples')
    # an observer outside still gets what it subscribes to, over DDS
    assert all(math.isfinite(u) for u in driver.received['/by_call/control'])
    assert driver.received['/by_call/controller/gain_r'][-1] > 0.0  # k_r adapts towards b_m/b
    # a publisher from outside on an input given by call is named, and said not to be read
    intruder = ros.node(Driver(ros.context, publish_to=('/by_call/plant_output',)))
    executor.add_node(intruder)
    reason = ("2 publishers on 'plant_output' (/by_call/plant, /test_driver): only "
              "/by_call/plant's samples are read, by call in this process; the others' are not")
    spin_until(executor, lambda: intruder.publish('/by_call/plant_output', 5.0) or any(
        status.level == DiagnosticStatus.WARN and reason in status.message
        for status in reports.get(('controller', 'adaptive control'), [])),
        timeout=60.0, what='the controller to name the publisher it does not read')
    # and nobody reads the readouts: they are not serialized
    excitation = nodes['controller'].output_topic('~/excitation')
    assert excitation.publisher.handle.get_subscription_count() == 0
    assert excitation.publish(0.0) is False


def test_a_wall_clock_trigger_input_keeps_its_subscription(ros):
    nodes = loop(ros, '/triggered', trigger='input')
    delivered = deliver_in_process(list(nodes.values()))
    assert ('/triggered/plant_output', '/triggered/controller') not in delivered
    assert len(delivered) == len(LOOP_INPUTS) - 1
    assert nodes['controller'].read_topics() == ['/triggered/plant_output']
    assert nodes['controller'].wall_clock_trigger_topic == '/triggered/plant_output'
    assert nodes['plant'].wall_clock_trigger_topic is None


def test_what_a_reader_raises_is_its_failed_tick_not_the_publishers(ros, monkeypatch):
    nodes = loop(ros, '/failing')
    deliver_in_process(list(nodes.values()))
    sample = nodes['controller'].input_topic('plant_output')

    def refuse(value, now):
        raise RuntimeError(f'refused {value!r}')
    monkeypatch.setattr(sample, 'offer', refuse)
    driver = ros.node(Driver(ros.context, listen_to=('/failing/control',)))
    reports = reports_of(driver, '/failing')
    executor = ros.executor(*nodes.values(), driver, kind='events')
    reason = "the sample of '/failing/plant_output' could not be given to '/failing/controller'"
    spin_until(executor, lambda: any(
        status.level == DiagnosticStatus.ERROR and reason in status.message
        and 'RuntimeError: refused' in status.message
        for status in reports.get(('controller', 'adaptive control'), [])),
        timeout=60.0, what='the controller to report the sample it could not take')
    ticks = nodes['plant'].ticks
    spin_until(executor, lambda: nodes['plant'].ticks >= ticks + 20, timeout=60.0,
               what='20 more plant ticks')
    # the plant that published the sample did not fail: its reports carry no failure
    plant = reports[('plant', 'plant simulation')]
    assert plant and all(status.level != DiagnosticStatus.ERROR for status in plant)
    assert not any('could not be given' in status.message for status in plant)


def test_a_guarded_delivery_hands_the_error_to_its_reader():
    class Reader:
        failed: list = []

        def fail_delivery(self, what, error):
            self.failed.append((what, error))

    def receive(message):
        raise ValueError(message)
    reader = Reader()
    guard_in_reader(receive, 'the sample of /y', reader)(1.5)
    ((what, error),) = reader.failed
    assert what == 'the sample of /y' and isinstance(error, ValueError)
    taken = []
    guard_in_reader(taken.append, 'the sample of /y', reader)(2.5)
    assert taken == [2.5] and len(reader.failed) == 1


def test_start_up_objects_are_frozen_out_of_the_collector_while_the_nodes_spin():
    before = gc.get_freeze_count()
    objects = [[index] for index in range(1000)]  # (tracked, alive: they get frozen)
    with frozen_startup():
        assert gc.get_freeze_count() >= before + len(objects)
    assert gc.get_freeze_count() == before  # (then collectable again: no leak in a caller)


def test_the_benchmarks_loops_in_one_process_take_their_samples_by_call(tmp_path,
                                                                        monkeypatch):
    import direct_str_ros.nodes.in_process as in_process
    from direct_str_ros.tools.benchmark_wall import offsets, run_loops_one_process
    calls = []
    deliver = in_process.deliver_in_process

    def recorded(nodes, *args, **kwargs):
        calls.append(deliver(nodes, *args, **kwargs))
        return calls[-1]
    monkeypatch.setattr(in_process, 'deliver_in_process', recorded)
    grids = []  # and their timers shared as a loop process shares them: (phase, nodes on it)
    share = in_process.share_timers

    def shared(nodes):
        timers = share(nodes)
        grids.extend((grid.offset_ns, [node.get_fully_qualified_name() for node in nodes
                                       if node.shares_timer and node._scheduler in grid.members])
                     for grid in timers.grids)
        return timers
    monkeypatch.setattr(in_process, 'share_timers', shared)
    run = run_loops_one_process(50.0, 1.0, 'events', tmp_path, ('/a', '/b'))
    assert calls == [[(f'{namespace}/{topic}', f'{namespace}/{reader}')
                      for namespace in ('/a', '/b') for topic, reader in LOOP_INPUTS]]
    assert grids == [
        (0, [f'{namespace}/{name}' for namespace in ('/a', '/b')
             for name in ('reference_generator', 'reference_model', 'plant')]),
        (round(offsets(50.0)['controller'] * 1e9), ['/a/controller', '/b/controller'])]
    for namespace in ('/a', '/b'):  # and the loops ran: every node ticked in the window
        for name, log in run['logs'][namespace].items():
            started = log['started_ns']
            assert ((started >= run['window'][0]) & (started <= run['window'][1])).sum() > 10


def test_a_benchmark_loop_of_its_own_process_has_no_subscription_between_its_nodes(
        ros, tmp_path):
    from direct_str_ros.tools.benchmark_fleet import start_loop
    from direct_str_ros.tools.processes import stop
    # a trigger input keeps its subscription: the control that discovery has seen the
    # process's subscriptions when the others are counted
    process = start_loop('/own', 50.0, 'events', tmp_path, trigger='input')
    try:
        watch = ros.node(Driver(ros.context))
        reports = reports_of(watch, '/own')
        executor = ros.executor(watch)
        spin_until(executor, lambda: {node for node, _ in reports} == set(NODES),
                   timeout=60.0, what="every node of the loop's process to report")
        topics = [f'/own/{topic}' for topic in ('reference', 'model_output', 'plant_output',
                                                'control')]
        spin_until(executor, lambda: [watch.count_publishers(topic) for topic in topics]
                   == [1, 1, 1, 1], timeout=30.0, what='a publisher on each data topic')
        # over DDS the model, the plant and the controller would read five of them
        spin_until(executor, lambda: [watch.count_subscribers(topic) for topic in topics]
                   == [0, 0, 1, 0], timeout=30.0,
                   what="the controller's trigger input the only subscription")
        running = process.poll() is None
    finally:
        codes = stop([process])
    assert running and codes == [0], process.stdout.read()


@pytest.mark.parametrize('arguments, problem', [
    (['--ros-args', '-r', '__node:=one'], "a loop's four nodes need their own names"),
    (['--ros-args', '-p', 'rate_hz:=-5.0'], 'rate_hz'),
    (['--colour', 'red'], 'unrecognized arguments: --colour red'),
    (['--ros-args', '--params-file', 'no/such/file.yaml'], 'no/such/file.yaml'),
])
def test_the_loop_executable_refuses_bad_input_naming_it(arguments, problem):
    import subprocess
    import sys
    from pathlib import Path
    done = subprocess.run([str(Path(sys.executable).parent / 'loop'), *arguments],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done
    assert problem in done.stderr, done.stderr


@pytest.mark.parametrize('lockstep', [False, True])
def test_a_sample_a_node_could_not_take_publishes_safe_outputs_only_on_wall_clock_time(
        ros, lockstep):
    from direct_str_ros.nodes.controller_node import ControllerNode
    from helpers import sim_params
    overrides = sim_params(rate_hz=100.0, lockstep=True) if lockstep else \
        [Parameter('rate_hz', value=100.0)]
    controller = ros.node(ControllerNode(context=ros.context, parameter_overrides=overrides))
    published = []
    for output in controller.sample_outputs():  # (what the failure publishes, if anything)
        output.publish = lambda value, topic=output.publisher.topic_name: \
            published.append((topic, value)) or True
    controller.fail_delivery("the sample of '/plant_output' could not be given to "
                             "'/controller'", ValueError('refused'))
    # on wall-clock time the safe control; in lockstep a sample outside a tick would be one
    # too many for the clock's count
    assert [topic for topic, _ in published][:1] == ([] if lockstep else ['/control'])
    driver = ros.node(Driver(ros.context))
    reports = reports_of(driver, '/')
    executor = ros.executor(controller, driver, kind='events')
    spin_until(executor, lambda: any(
        status.level == DiagnosticStatus.ERROR and 'ticks failed' in status.message
        and "could not be given to '/controller': ValueError: refused" in status.message
        for status in reports.get(('controller', 'adaptive control'), [])),
        timeout=30.0, what='the controller to report the sample it could not take')
