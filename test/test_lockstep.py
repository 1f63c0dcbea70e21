"""Lockstep runs of the real nodes on simulated time: the study, determinism, processes."""

import inspect
import os
import subprocess
import sys

from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.core.control_limits import ControlLimitsConfig
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.core.tracking_metrics import rms_after
from direct_str_ros.nodes.lockstep_clock_node import (
    DEFAULT_SYNC_TOPICS, LockstepClock, TICKS_PER_TASK)
from direct_str_ros.offline.sampled_loop import Scenario, simulate
from direct_str_ros.tools import scenario as scenario_tool
from direct_str_ros.tools.processes import read_until, start_node, stop
from direct_str_ros.tools.results import write_csv
from direct_str_ros.tools.scenario import (
    deliver_locally, feed_clock, local_publishers, NODES, run_nodes, ScenarioError,
    ScenarioStalled)
from helpers import Driver, sim_params, spin_until
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray
from test_str_loops import example_3_7
from test_str_node import example_table

LESSON_RMS = 1.81e-2
LESSON_GAINS = (-0.0404, 1.2213)


@pytest.mark.slow
def test_lessons_study_on_the_nodes_matches_the_lesson_and_the_offline_loop():
    run = run_nodes({}, duration=40.0, rate_hz=500.0)
    columns = run.columns
    assert columns['time'].size == 20000
    rms = rms_after(columns['time'], columns['tracking_error'], 25.0)
    assert abs(rms - LESSON_RMS) <= 0.02 * LESSON_RMS
    assert abs(columns['gain_y'][-1] - LESSON_GAINS[0]) <= 0.02
    assert abs(columns['gain_r'][-1] - LESSON_GAINS[1]) <= 0.02
    offline = simulate(Scenario())
    for name, values in columns.items():
        assert np.array_equal(values, offline[name]), f'{name} differs from the offline loop'


@pytest.mark.parametrize('law', ['mrac', 'direct_str'])
def test_run_scenario_hands_its_samples_and_times_over_by_calls_not_messages(monkeypatch, law):
    # in run_scenario's one process each node hands its samples to the nodes that read them
    # and to the clock as it publishes them, and the clock gives each node its time: no node
    # subscribes to anything (the clock only watches /clock for intruders), nothing is
    # serialized, and the run is still the offline loop's, bit for bit; the lesson's law on
    # its gains, the self-tuner on its estimate's array
    clocks, wired, names = [], [], []

    def recorded_clock(*args, **kwargs):
        clocks.append(LockstepClock(*args, **kwargs))
        return clocks[-1]
    monkeypatch.setattr(scenario_tool, 'LockstepClock', recorded_clock)
    deliver = scenario_tool.deliver_locally

    def recorded_delivery(clock, nodes, publishers):
        wired.extend(nodes)
        names.extend(node.get_name() for node in nodes)
        deliver(clock, nodes, publishers)
    monkeypatch.setattr(scenario_tool, 'deliver_locally', recorded_delivery)
    subscribed, sent = [], []

    def progress(simulated, duration, wall):  # (called while the clock runs)
        subscribed.append({node.get_name(): sorted(sub.topic_name for sub in node.subscriptions)
                           for node in [*wired, clocks[0]]})
        sent.append(sum(output.publisher.get_subscription_count()
                        for node in wired for output in node.sample_outputs()))
    if law == 'mrac':
        table, scenario, rate = {}, Scenario(duration=2.0), 500.0
        gains = ['controller/gain_r', 'controller/gain_y']
    else:
        table, scenario, rate = example_table(), example_3_7(duration=20.0), 2.0
        gains = ['controller/parameters']
    run = run_nodes(table, duration=scenario.duration, rate_hz=rate, progress=progress)
    assert sorted(clocks[0].fed_topics) == sorted([*DEFAULT_SYNC_TOPICS, *gains])
    assert sorted(names) == sorted(NODES)
    assert subscribed and all(topics == {**{name: [] for name in NODES},
                                         'lockstep_clock': ['/clock']} for topics in subscribed)
    assert set(sent) == {0}  # no subscription matched a publisher of the nodes
    offline = simulate(scenario)
    for name, values in run.columns.items():
        assert np.array_equal(values, offline[name]), f'{name} differs from the offline loop'


@pytest.mark.parametrize('law', ['mrac', 'direct_str'])
def test_run_scenario_serializes_a_readout_only_for_an_observer_from_when_it_subscribes(
        monkeypatch, ros, law):
    # nothing in run_scenario reads the gains, the estimate or the readouts (its clock is
    # fed), so they go out only while someone subscribes: an observer with a transient-local
    # reader, which would get up to 10 samples of history, gets them from its match on, each
    clocks, subscribed_at = [], []

    def recorded_clock(*args, **kwargs):
        clocks.append(LockstepClock(*args, **kwargs))
        return clocks[-1]
    monkeypatch.setattr(scenario_tool, 'LockstepClock', recorded_clock)
    if law == 'mrac':
        table, duration, rate, after = {}, 10.0, 500.0, 50
        topic, kind, value = '/controller/gain_y', Float64, lambda message: message.data
    else:
        table, duration, rate, after = example_table(), 100.0, 2.0, 20
        topic, kind = '/controller/parameters', Float64MultiArray
        value = lambda message: tuple(message.data)  # noqa: E731
    received = []
    observer = ros.node(Node('observer', context=ros.context))
    executor = ros.executor(observer)

    def progress(simulated, duration, wall):
        if not subscribed_at and clocks[0].tick > after:
            subscribed_at.append(clocks[0].tick)
            observer.create_subscription(
                kind, topic, lambda message: received.append(value(message)),
                QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL))
        executor.spin_once(timeout_sec=0.0)
    columns = run_nodes(table, duration=duration, rate_hz=rate, progress=progress).columns
    if law == 'mrac':
        published = list(columns['gain_y'])
    else:  # the estimate's values are the run's columns after the six of every law
        published = list(zip(*(columns[name] for name in tuple(columns)[6:])))
    spin_until(executor, lambda: received[-1:] == published[-1:], what="the run's last sample")
    first = len(published) - len(received)
    assert received == published[first:]  # every sample from its first on, in order
    assert first >= subscribed_at[0] - 1  # and nothing from before it subscribed


def test_a_controller_configured_after_the_start_joins_a_fed_clock(ros):
    # run_scenario's wiring with a controller not configured yet (autostart false, a
    # lifecycle manager configures it after t_1): it subscribes once it starts, so the
    # topics it will read stay serialized for every sample, and the plant's control and the
    # time come to it over DDS, so it joins at tick 1 as on separate processes
    later = {'controller': {'autostart': False}}
    nodes = [ros.node(NODES[name](context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, lockstep=True, **later.get(name, {})))) for name in NODES]
    publishers = local_publishers(nodes)
    samples = {}
    clock = ros.node(LockstepClock(
        on_sample=lambda topic, index, value: samples.setdefault(topic, []).append(value),
        context=ros.context, local_topics=publishers,
        parameter_overrides=[Parameter('rate_hz', value=100.0),
                             Parameter('duration', value=1.0)]))
    deliver_locally(clock, nodes, publishers)
    feed_clock(clock, nodes, publishers)
    assert sorted(clock.fed_topics) == ['model_output', 'plant_output', 'reference']
    subscribed = {node.get_name(): sorted(sub.topic_name for sub in node.subscriptions)
                  for node in nodes}
    # the model's reference comes by call; the plant's control, from the controller not
    # started, by its subscription, and so does the controller's time
    assert subscribed == {'reference_generator': [], 'reference_model': [],
                          'plant': ['/control'], 'controller': ['/clock']}
    executor = ros.executor(*nodes, clock)
    spin_until(executor, lambda: clock.tick == 1 and clock.waiting_for() == ['control'],
               what='tick 1, waiting for the controller')
    controller = nodes[list(NODES).index('controller')]
    controller.trigger_configure()
    controller.trigger_activate()
    spin_until(executor, lambda: clock.finished, what='the run to finish')
    # the run it would have been with the controller there from the start, sample for sample
    offline = simulate(Scenario(rate_hz=100.0, duration=1.0))
    for topic in DEFAULT_SYNC_TOPICS:
        assert np.array_equal(samples[topic], offline[topic]), topic


def test_a_clock_is_fed_its_local_topics_and_subscribes_to_the_others(ros):
    clock = ros.node(LockstepClock(
        context=ros.context, local_topics={'/reference', '/control', '/elsewhere'},
        parameter_overrides=[Parameter('rate_hz', value=100.0),
                             Parameter('duration', value=1.0)]))
    assert clock.fed_topics == ['reference', 'control']
    assert sorted(sub.topic_name for sub in clock.subscriptions) == [
        '/clock', '/model_output', '/plant_output']
    with pytest.raises(KeyError, match="'plant_output': not a fed sync topic of the lockstep "
                       r"clock \(fed: \['reference', 'control'\]"):
        clock.feed('plant_output')
    driver = ros.node(Driver(ros.context, publish_to=('model_output', 'plant_output')))
    executor = ros.executor(clock, driver)
    spin_until(executor, lambda: clock.tick == 1, what='the first tick')
    for topic in ('reference', 'control'):
        clock.feed(topic)(Float64(data=1.0))
    assert clock.tick == 1 and clock.waiting_for() == ['model_output', 'plant_output']
    driver.publish('model_output', 1.0)
    spin_until(executor, lambda: clock.waiting_for() == ['plant_output'],
               what='the delivered sample')
    assert clock.tick == 1
    driver.publish('plant_output', 1.0)
    spin_until(executor, lambda: clock.tick == 2, what='the tick the last sample completes')
    assert clock.waiting_for() == list(DEFAULT_SYNC_TOPICS)


def test_what_fails_in_a_fed_sample_stops_the_run_not_the_publishing_node(ros):
    # a feed runs inside the publishing node's tick: what it raises must not count as that
    # node's failed tick (whose safe outputs would be one sample too many); the run stops
    def broken(topic, index, value):
        raise RuntimeError(f'cannot take {topic} #{index}')
    clock = ros.node(LockstepClock(
        on_sample=broken, context=ros.context, local_topics={'/reference'},
        parameter_overrides=[Parameter('rate_hz', value=100.0),
                             Parameter('duration', value=1.0)]))
    clock.feed('reference')(Float64(data=1.0))  # raises nothing
    assert clock.done and not clock.finished
    assert clock.failure == ("lockstep run stopped at t = 0 s: the sample of 'reference' could "
                             'not be taken: RuntimeError: cannot take reference #0')


def test_run_scenario_publishes_the_time_and_a_signal_for_an_observer_from_its_match(
        monkeypatch, ros):
    # with every reader in its process fed by calls, run_scenario serializes /clock and the
    # signals only while someone else subscribes: an observer (default QoS, as `ros2 topic
    # echo`) gets every time and every sample from its first on, none lost
    clocks, subscribed_at = [], []

    def recorded_clock(*args, **kwargs):
        clocks.append(LockstepClock(*args, **kwargs))
        return clocks[-1]
    monkeypatch.setattr(scenario_tool, 'LockstepClock', recorded_clock)
    times, outputs = [], []
    observer = ros.node(Node('observer', context=ros.context))
    executor = ros.executor(observer)

    def progress(simulated, duration, wall):
        if not subscribed_at and clocks[0].tick > 50:
            subscribed_at.append(clocks[0].tick)
            observer.create_subscription(
                Clock, '/clock', lambda message: times.append(
                    message.clock.sec * 10**9 + message.clock.nanosec), 10000)
            observer.create_subscription(
                Float64, '/plant_output', lambda message: outputs.append(message.data), 10000)
        executor.spin_once(timeout_sec=0.0)
    columns = run_nodes({}, duration=10.0, rate_hz=500.0, progress=progress).columns
    published = list(columns['plant_output'])
    spin_until(executor, lambda: outputs[-1:] == published[-1:] and times[-1:] == [10**10],
               what="the run's last sample and time")
    first = len(published) - len(outputs)
    assert outputs == published[first:] and first >= subscribed_at[0] - 1
    # the times from its first on, one per tick (t_k = k * 2 ms), up to the run's last (a
    # time the clock published again while the run waited is that time again)
    distinct = [time for index, time in enumerate(times) if not index or time != times[index - 1]]
    assert distinct == list(range(times[0], 10**10 + 1, 2_000_000))
    assert times[0] >= subscribed_at[0] * 2_000_000


def test_times_are_given_in_turn_a_bounded_number_per_executor_task(ros):
    # a node given its time completes the tick inside the call (its sample fed at once):
    # the next time is given after that call has returned, not inside it (the stack stays
    # flat over the whole run), and every TICKS_PER_TASK ticks a new task takes over, so
    # the executor's other work gets its turn
    clock = ros.node(LockstepClock(
        context=ros.context, local_topics={'/reference'},
        parameter_overrides=[Parameter('rate_hz', value=100.0), Parameter('duration', value=1.0),
                             Parameter('sync_topics', value=['reference'])]))
    depths, given, tasks = [], [], []

    def node(time):
        depths.append(len(inspect.stack(0)))
        given.append(time.nanoseconds)
        clock.feed('reference')(Float64(data=0.0))  # the node's tick, its sample published
    clock.deliver_time('/node', node)
    deliver = clock._deliver_time

    def task():
        tasks.append(clock.tick)
        deliver()
    clock._deliver_time = task  # (what the clock hands its executor)
    executor = ros.executor(clock)
    spin_until(executor, lambda: clock.finished, what='the run to finish')
    assert given == [tick * 10_000_000 for tick in range(1, 101)]
    assert len(set(depths)) == 1
    assert tasks == list(range(1, 100, TICKS_PER_TASK))


def test_what_fails_as_a_node_is_given_its_time_stops_the_run_naming_it(ros):
    def broken(time):
        raise RuntimeError(f'cannot take t = {time.nanoseconds} ns')
    clock = ros.node(LockstepClock(
        context=ros.context, parameter_overrides=[Parameter('rate_hz', value=100.0),
                                                  Parameter('duration', value=1.0)]))
    clock.deliver_time('/broken', broken)
    executor = ros.executor(clock)
    spin_until(executor, lambda: clock.done, what='the run to stop')
    assert not clock.finished and clock.tick == 1
    assert clock.failure == ('lockstep run stopped at t = 0.01 s: t = 0.01 s could not be '
                             "given to '/broken': RuntimeError: cannot take t = 10000000 ns")


def test_what_a_node_raises_taking_a_sample_by_call_stops_the_run_naming_it(monkeypatch):
    # the plant takes the controller's control inside the controller's publish: what the
    # plant raises there must not count as the controller's failed tick (its safe control
    # one sample too many, the run out of step); the run stops, naming the plant
    from direct_str_ros.nodes.sampled_input import SampledInput
    offer = SampledInput.offer

    def failing(self, value, now):
        if self.name == 'control' and self.received == 5:
            raise RuntimeError('the plant cannot take this sample')
        return offer(self, value, now)
    monkeypatch.setattr(SampledInput, 'offer', failing)
    with pytest.raises(ScenarioStalled) as stopped:
        run_nodes({}, duration=1.0, rate_hz=100.0)
    assert str(stopped.value).startswith('lockstep run stopped at t = 0.06 s: ')
    assert ("the sample of '/control' could not be given to '/plant': RuntimeError: the plant "
            'cannot take this sample') in str(stopped.value)


def test_a_second_publisher_on_a_fed_topic_stops_run_scenario_with_both_names(ros):
    # a fed topic has no subscription of the clock's: the graph still shows its publishers
    intruder = ros.node(Driver(ros.context, publish_to=('plant_output',)))
    with pytest.raises(ScenarioStalled) as stopped:
        run_nodes({}, duration=1000.0, rate_hz=100.0)
    message = str(stopped.value)
    assert "2 publishers on sync topic 'plant_output'" in message
    assert '/plant' in message and f'/{intruder.get_name()}' in message


def test_runs_are_byte_identical_whatever_the_node_order_and_executor(tmp_path):
    table = {'reference_generator': {'waveform': 'square', 'angular_frequency': 2.0}}
    paths = []
    runs = [(tuple(NODES), 'events'), (tuple(reversed(NODES)), 'single')]
    for index, (order, executor) in enumerate(runs):
        run = run_nodes(table, duration=2.0, rate_hz=500.0, node_order=order,
                        executor=executor)
        paths.append(tmp_path / f'run{index}.csv')
        write_csv(paths[-1], run.columns)
    first, second = (path.read_bytes() for path in paths)
    assert len(first.splitlines()) == 1001
    assert first == second


def test_every_plant_and_law_option_runs_on_the_nodes_bit_identical_to_the_offline_loop():
    plant = {'schedule_times': [0.0, 1.0011], 'schedule_a': [-1.0, -0.5],
             'schedule_b': [2.0, 1.5], 'actuator_natural_frequency': 15.13,
             'actuator_damping_ratio': 0.99, 'output_disturbance_amplitude': 0.1,
             'output_disturbance_frequency': 16.1, 'output_noise_stddev': 0.01,
             'noise_seed': 3, 'input_disturbance': 0.05, 'measurement_delay': 3,
             'measurement_dropout': 0.2}
    law = {'leakage': 'sigma', 'leakage_gain': 0.1, 'dead_zone': 0.01, 'normalization': 0.5,
           'gain_y_min': -2.0, 'gain_y_max': 0.5}
    limits = {'control_min': -1.0, 'control_max': 1.5, 'control_rate_limit': 50.0}
    run = run_nodes({'plant': plant, 'controller': {**law, **limits}}, duration=2.0,
                    rate_hz=500.0)
    offline = simulate(Scenario(duration=2.0, plant=PlantConfig(**plant),
                                law=AdaptiveLawConfig(**law),
                                limits=ControlLimitsConfig(**limits)))
    assert np.isnan(run.columns['plant_output']).sum() > 50  # the channel lost samples
    for name, values in run.columns.items():
        assert np.array_equal(values, offline[name], equal_nan=True), name


def test_bad_scenario_configuration_is_refused_with_the_reason():
    with pytest.raises(ScenarioError, match="node 'reference_model'.*'a_m'"):
        run_nodes({'reference_model': {'a_m': 1.0}}, duration=0.1, rate_hz=100.0)
    with pytest.raises(ScenarioError, match=r"node 'plant' has no parameters \['gain'\]"):
        run_nodes({'plant': {'gain': 1.0}}, duration=0.1, rate_hz=100.0)
    with pytest.raises(ScenarioError, match='unknown nodes'):
        run_nodes({'plantt': {'rate_hz': 1.0}}, duration=0.1, rate_hz=100.0)


def test_lockstep_across_processes_reproduces_the_offline_loop(ros, processes):
    rate, duration = 100.0, 1.0
    processes += [start_node(name, '-p', 'use_sim_time:=true', '-p', 'lockstep:=true',
                             '-p', f'rate_hz:={rate}') for name in NODES]
    recorded = {topic: [] for topic in ('reference', 'plant_output', 'model_output', 'control')}
    clock = ros.node(LockstepClock(
        on_sample=lambda topic, index, value: recorded[topic].append(value),
        context=ros.context, parameter_overrides=[
            Parameter('rate_hz', value=rate), Parameter('duration', value=duration)]))
    spin_until(ros.executor(clock), lambda: clock.finished, timeout=120.0,
               what='the lockstep run across processes to finish')
    codes = stop(processes)
    assert codes == [0, 0, 0, 0], [process.stdout.read() for process in processes]
    offline = simulate(Scenario(rate_hz=rate, duration=duration))
    for topic, values in recorded.items():
        assert np.array_equal(np.array(values), offline[topic]), topic


def test_lockstep_clock_executable_runs_its_duration_and_exits(processes):
    lockstep = ('-p', 'use_sim_time:=true', '-p', 'lockstep:=true', '-p', 'rate_hz:=100.0')
    processes += [start_node(name, *lockstep) for name in NODES]
    clock = start_node('lockstep_clock', '-p', 'rate_hz:=100.0', '-p', 'duration:=0.5')
    processes.append(clock)
    clock_code = clock.wait(timeout=120)
    output = clock.stdout.read()
    assert clock_code == 0, output
    assert 'lockstep run finished at t = 0.5 s' in output
    assert stop(processes[:4]) == [0, 0, 0, 0]


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_node_process_stops_cleanly_on_ctrl_c_with_either_executor(ros, processes, executor):
    process = start_node('plant', '-r', f'__ns:=/ctrl_c_{executor}', executor=executor)
    processes.append(process)
    driver = ros.node(Driver(ros.context, listen_to=(f'/ctrl_c_{executor}/plant_output',)))
    spin_until(ros.executor(driver), lambda: driver.received[f'/ctrl_c_{executor}/plant_output'],
               timeout=60.0, what='the node to run')
    assert stop([process]) == [0], process.stdout.read()


def test_run_scenario_stops_on_ctrl_c_without_writing_results(processes, tmp_path):
    process = subprocess.Popen(
        [sys.executable, '-m', 'direct_str_ros.tools.scenario', '--output-dir', str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    processes.append(process)
    read_until(process.stderr, lambda line: line.startswith('[run_scenario] t ='), timeout=60.0)
    assert stop([process]) == [130]
    assert 'interrupted; no results written' in process.stderr.read()
    assert not (tmp_path / 'results.csv').exists()


def test_unknown_executor_is_refused():
    result = subprocess.run(
        [sys.executable, '-m', 'direct_str_ros.nodes.plant_node', '--executor', 'multi'],
        capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "invalid choice: 'multi'" in result.stderr


def test_invalid_parameter_stops_a_node_process_with_the_rule():
    result = subprocess.run(
        [sys.executable, '-m', 'direct_str_ros.nodes.controller_node', '--ros-args',
         '-p', 'gamma_y:=-1.0'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "'gamma_y' = -1.0 is invalid: must be > 0" in result.stderr


def test_environment_keeps_dds_on_the_loopback():
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 0 <= int(os.environ['ROS_DOMAIN_ID']) <= 101
    assert 'ROS_STATIC_PEERS' not in os.environ
