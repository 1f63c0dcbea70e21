"""
A controller one would put on a robot.

It hears any publisher, stays within its limits, can be operated, survives clock jumps, and
keeps what it learned across a restart.
"""

import json
import math
import signal

from diagnostic_msgs.msg import DiagnosticStatus
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.nodes.gain_store import GainSettings, GainStoreError, load_gains, save_gains
from direct_str_ros.tools.processes import read_until, stop
from helpers import (
    advance_all, advance_clock, Driver, four_nodes, LockstepController, RosSession, sim_params,
    spin_until)
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
import scipy.signal
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

INPUTS = ('reference', 'plant_output', 'model_output')


def wall_controller(ros, *extra):
    return ros.node(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter('rate_hz', value=100.0), *extra]))


@pytest.mark.parametrize('profile', [10, qos_profile_sensor_data],
                         ids=['default QoS', 'best effort (sensor data)'])
def test_publishers_with_default_or_best_effort_qos_reach_the_controller(ros, profile):
    controller = wall_controller(ros)
    node = ros.node(Driver(ros.context))
    publishers = {topic: node.create_publisher(Float64, topic, profile) for topic in INPUTS}
    executor = ros.executor(controller, node)

    def publish_all():
        for publisher in publishers.values():
            publisher.publish(Float64(data=0.5))
        return all(sampled.received > 0 for sampled in controller.inputs)

    spin_until(executor, publish_all, what='samples on every input')
    assert [sampled.value for sampled in controller.inputs] == [0.5, 0.5, 0.5]


def test_qos_overrides_from_parameters_apply_to_the_data_endpoints(ros):
    controller = wall_controller(ros, Parameter(
        'qos_overrides./plant_output.subscription.reliability', value='reliable'))
    node = ros.node(Driver(ros.context))
    executor = ros.executor(controller, node)
    spin_until(executor, lambda: node.get_subscriptions_info_by_topic('/plant_output'),
               what='the subscription to be seen')
    (info,) = node.get_subscriptions_info_by_topic('/plant_output')
    assert info.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    (reference,) = node.get_subscriptions_info_by_topic('/reference')
    assert reference.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT


class SteppedController:
    """A controller on manually stepped simulated time, fed by a driver."""

    def __init__(self, ros, **parameters):
        values = {'rate_hz': 100.0, 'input_timeout': 1.0, 'excitation_threshold': 0.0}
        values.update(parameters)
        self.node = ros.node(ControllerNode(context=ros.context,
                                            parameter_overrides=sim_params(**values)))
        outputs = ('control', 'controller/gain_y', 'controller/gain_r',
                   'controller/saturation', 'controller/excitation')
        self.driver = ros.node(Driver(ros.context, publish_to=INPUTS, listen_to=outputs))
        self.executor = ros.executor(self.node, self.driver)
        self.k = 0
        spin_until(self.executor, lambda: all(
            p.get_subscription_count() for p in self.driver.pubs.values()), what='matching')

    def step(self, r=1.0, y=0.5, y_m=0.4, fresh=True):
        before = self.node.inputs[1].received
        self.driver.publish('reference', r)
        self.driver.publish('model_output', y_m)
        if fresh:
            self.driver.publish('plant_output', y)
            spin_until(self.executor, lambda: self.node.inputs[1].received > before, what='y')
        count = len(self.driver.received['control'])
        self.k += 1
        advance_clock(self.executor, self.driver, self.node, self.k * 10_000_000)
        spin_until(self.executor, lambda: all(
            len(values) > count for values in self.driver.received.values()), what='outputs')
        return {topic.split('/')[-1]: values[-1]
                for topic, values in self.driver.received.items()}


def test_published_control_never_leaves_the_limits_and_saturation_is_reported(ros):
    loop = SteppedController(ros, control_max=0.3, control_min=-0.2, control_rate_limit=20.0,
                             initial_gain_r=2.0)
    outputs = [loop.step(r=1.0, y=0.5, y_m=0.4) for _ in range(6)]
    controls = [out['control'] for out in outputs]
    assert all(-0.2 <= u <= 0.3 for u in controls)
    # u = k_r*r = 2 wanted; from safe_control 0 at 20/s: 0.2 at the first tick, then the
    # upper limit; limited every time
    assert controls[0] == pytest.approx(0.2, abs=1e-12)
    assert controls[1:] == [0.3] * 5
    assert all(out['saturation'] == 1.0 for out in outputs)


def test_set_adaptation_freezes_the_gains_and_the_control_keeps_running(ros):
    loop = SteppedController(ros)
    for _ in range(3):
        adapted = loop.step()
    client = loop.driver.create_client(SetBool, '/controller/set_adaptation')
    spin_until(loop.executor, client.service_is_ready, what='the service')
    future = client.call_async(SetBool.Request(data=False))
    spin_until(loop.executor, future.done, what='the response')
    assert future.result().success and 'frozen' in future.result().message
    frozen = [loop.step(y=0.5 + 0.1 * k) for k in range(3)]
    assert all((o['gain_y'], o['gain_r']) == (adapted['gain_y'], adapted['gain_r'])
               for o in frozen)
    assert frozen[-1]['control'] == pytest.approx(
        adapted['gain_y'] * 0.7 + adapted['gain_r'] * 1.0, abs=1e-15)
    assert loop.node.state == 'frozen'
    future = client.call_async(SetBool.Request(data=True))
    spin_until(loop.executor, future.done, what='the response')
    resumed = loop.step()
    assert (resumed['gain_y'], resumed['gain_r']) != (adapted['gain_y'], adapted['gain_r'])


def test_a_held_plant_sample_does_not_drive_the_update(ros):
    loop = SteppedController(ros)
    first = loop.step()
    held = loop.step(fresh=False)  # r and y_m arrive, y does not: the control runs, no update
    assert (held['gain_y'], held['gain_r']) == (first['gain_y'], first['gain_r'])
    moved = loop.step()
    assert (moved['gain_y'], moved['gain_r']) != (first['gain_y'], first['gain_r'])


def test_excitation_is_published_every_tick(ros):
    loop = SteppedController(ros, excitation_window=0.05)
    out = [loop.step(r=1.0, y=0.8) for _ in range(8)][-1]
    # a constant regressor: rank one, no excitation
    assert out['excitation'] == pytest.approx(0.0, abs=1e-12)
    out = [loop.step(r=1.0, y=(-1.0) ** k) for k in range(8)][-1]
    # y = +-1 alternating, r = 1 over the window: (1/T) sum phi phi^T -> [[1, ~0], [~0, 1]]
    assert out['excitation'] > 0.5


@pytest.mark.parametrize('jump_to', [2_003_000_000, 53_000_000], ids=['forward', 'backward'])
def test_every_node_survives_a_clock_jump_and_counts_it(ros, jump_to):
    period = 10_000_000
    nodes, driver, reports, executor = four_nodes(ros, rate_hz=100.0, diagnostics_period=0.1)
    for k in range(1, 60):  # 0.59 s, so that the backward jump goes below where they were
        advance_all(executor, driver, nodes, k * period)
    # The jump itself, to a time off the grid (3 ms past a point of it); every node's clock
    # at the jump's time before the next (a /clock is best effort)
    ticks = [node.ticks for node in nodes]
    spin_until(executor, lambda: driver.publish_time(jump_to) or all(
        node.get_clock().now().nanoseconds == jump_to for node in nodes),
        what='every clock at the jump')
    for _ in range(5):
        executor.spin_once(timeout_sec=0)
    # no tick at the jump (rcl would run one overdue since it at once), and the next on the
    # grid (rcl would re-arm a backward jump's timer a period from it, off the grid for good)
    assert [node.ticks for node in nodes] == ticks
    for k in range(1, 6):
        at = (jump_to // period + k) * period
        advance_all(executor, driver, nodes, at)
        assert [node.last_tick_ns for node in nodes] == [at] * 4
        assert [node.ticks for node in nodes] == [count + k for count in ticks]

    def counted():
        latest = {s.name: s for s in reports if s.name.endswith(
            ('plant simulation', 'reference generation', 'reference model', 'adaptive control'))}
        return len(latest) == 4 and all(
            int({p.key: p.value for p in s.values}['clock_jumps']) >= 1
            for s in latest.values())
    spin_until(executor, counted, what='every node to count the jump')
    assert not any('tick failed' in s.message for s in reports)


def lockstep_loop(ros):
    """
    Return the four nodes in lockstep at 100 Hz, clocked by the driver, and their samples.

    :return: ``(nodes, driver, reports, executor, received)``: ``received`` the samples of
        the rows' topics, by topic
    """
    from direct_str_ros.offline.results_file import ROW_TOPICS
    nodes, driver, reports, executor = four_nodes(ros, rate_hz=100.0, lockstep=True,
                                                  diagnostics_period=0.1)
    received = {topic: [] for topic in ROW_TOPICS}
    recorders = [driver.create_subscription(
        Float64, topic, lambda message, t=topic: received[t].append(message.data),
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)) for topic in ROW_TOPICS]
    spin_until(executor, lambda: all(s.get_publisher_count() > 0 for s in recorders),
               what='the recorder to match the four nodes')
    return nodes, driver, reports, executor, received


def assert_the_undisturbed_run(executor, received, ticks: int) -> None:
    """Check every topic's samples against the offline loop's run of ``ticks`` ticks."""
    from direct_str_ros.offline.results_file import ROW_TOPICS
    from direct_str_ros.offline.sampled_loop import Scenario, simulate
    spin_until(executor, lambda: all(len(v) >= ticks for v in received.values()),
               what=f'the {ticks} samples of every topic')
    expected = simulate(Scenario(rate_hz=100.0, duration=ticks / 100.0))
    for topic, column in ROW_TOPICS.items():
        assert received[topic] == list(expected[column]), topic


def test_an_outsiders_times_on_clock_run_no_lockstep_tick_and_leave_the_run_as_it_was(ros):
    # Every node follows every /clock publisher: a time the lockstep clock did not send
    # (ahead, back, between two ticks) reached a node before the lockstep clock, which then
    # kept a row the outsider's time had computed (CI, issue 13 fault 4's test)
    nodes, driver, reports, executor, received = lockstep_loop(ros)
    period_ns = 10_000_000
    for k in range(1, 41):
        advance_all(executor, driver, nodes, k * period_ns)
    ticks = [node.ticks for node in nodes]
    for outsider_ns in (1000 * 10**9, 500_000_000, 405_000_000, 420_000_000):
        spin_until(executor, lambda: driver.publish_time(outsider_ns) or all(
            node.get_clock().now().nanoseconds == outsider_ns for node in nodes),
            what=f"every clock at the outsider's t = {outsider_ns / 1e9:g} s")
    assert [node.ticks for node in nodes] == ticks  # none of those times ran a tick
    for k in range(41, 61):  # the lockstep clock's next times: ticks as if nobody had come
        advance_all(executor, driver, nodes, k * period_ns)
    assert_the_undisturbed_run(executor, received, 60)

    def reported():
        latest = {s.name: s for s in reports if s.name.endswith(
            ('plant simulation', 'reference generation', 'reference model', 'adaptive control'))}
        return len(latest) == 4 and all(
            int({p.key: p.value for p in s.values}['foreign_times']) == 4 for s in latest.values())
    spin_until(executor, reported, what='every node to report the 4 foreign times')
    latest = {s.name: s for s in reports}
    for name in ('plant: plant simulation', 'controller: adaptive control'):
        status = latest[name]
        assert status.level == DiagnosticStatus.ERROR, (name, status.message)
        assert '4 times on /clock were not the next lockstep tick (the last t = 0.42 s, when ' \
            't = 0.41 s was due)' in status.message, status.message


def test_a_lockstep_run_pauses_while_its_controller_is_inactive_and_goes_on_bit_for_bit(ros):
    # Deactivated, the controller published safe_control: one more sample on a sync topic,
    # which the plant took for the next tick's control; and activated again it waited for a
    # time after the one the clock was waiting at, so the run stalled for good.
    nodes, driver, reports, executor, received = lockstep_loop(ros)
    controller = next(node for node in nodes if isinstance(node, ControllerNode))
    others = [node for node in nodes if node is not controller]
    period_ns = 10_000_000
    for k in range(1, 21):
        advance_all(executor, driver, nodes, k * period_ns)
    controller.trigger_deactivate()
    assert controller.lifecycle_state == 'inactive'
    advance_all(executor, driver, others, 21 * period_ns)  # they have the control of tick 20
    spin_until(executor, lambda: all(len(received[t]) == 21 for t in (
        'reference', 'model_output', 'plant_output')), what="the others' samples of tick 21")

    def paused():
        return next((s for s in reversed(reports) if s.name == 'controller: adaptive control'
                     and {p.key: p.value for p in s.values}.get(
                         'lifecycle_state') == 'inactive'), None)
    spin_until(executor, lambda: driver.publish_time(21 * period_ns) or paused() is not None,
               what='the paused status')
    assert paused().message.startswith('inactive: not ticking, the gains held; a lockstep run '
                                       'cannot tick on without this controller'), paused().message
    assert {p.key: p.value for p in paused().values}['state'] == 'held'
    assert controller.ticks == 20 and len(received['control']) == 20  # no safe_control
    assert [node.ticks for node in others] == [21, 21, 21]  # nothing ran ahead
    controller.trigger_activate()  # at t_21: its tick 21 runs at once
    assert controller.lifecycle_state == 'active'
    assert controller.ticks == 21
    for k in range(22, 61):
        advance_all(executor, driver, nodes, k * period_ns)
    assert_the_undisturbed_run(executor, received, 60)


def test_a_lockstep_controller_configured_after_the_run_began_joins_it_at_tick_1(ros):
    # autostart false, configured and activated while the clock already carried t_1 (the
    # lockstep clock publishes it whoever is there): it counted from t_1 and waited for t_2,
    # the clock for its sample of t_1, for good
    from direct_str_ros.tools.scenario import NODES
    others = [ros.node(NODES[name](context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, lockstep=True))) for name in NODES if name != 'controller']
    controller = ros.node(ControllerNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, lockstep=True, autostart=False)))
    driver = ros.node(Driver(ros.context))
    executor = ros.executor(*others, controller, driver)
    period_ns = 10_000_000
    advance_all(executor, driver, others, period_ns)  # tick 1 needs no inputs
    spin_until(executor, lambda: driver.publish_time(period_ns) or
               controller.get_clock().now().nanoseconds == period_ns,
               what="the controller's clock at t_1")
    controller.trigger_configure()
    controller.trigger_activate()
    assert controller.lifecycle_state == 'active'
    assert controller.ticks == 1 and controller.foreign_times == 0  # at once, at t_1
    for k in range(2, 6):
        advance_all(executor, driver, [*others, controller], k * period_ns)


def test_gain_store_round_trip_and_refusals(tmp_path):
    settings = GainSettings(1, 1.5, 1.5, 'a_m=-1.5 b_m=1.5')
    path = tmp_path / 'gains.json'
    with pytest.raises(GainStoreError, match='no stored gains yet'):
        load_gains(path, settings)
    save_gains(path, -0.25, 1.125, settings)
    assert load_gains(path, settings) == (-0.25, 1.125)
    assert not list(tmp_path.glob('.gains.json.*'))  # no temporary file left
    with pytest.raises(GainStoreError, match='learned with other settings'):
        load_gains(path, GainSettings(1, 3.0, 1.5, 'a_m=-1.5 b_m=1.5'))
    text = path.read_text()
    path.write_text(text[:len(text) // 2])
    with pytest.raises(GainStoreError, match='truncated or corrupt'):
        load_gains(path, settings)
    path.write_text(json.dumps({'format': 'direct_str_ros controller gains', 'version': 1,
                                'gain_y': math.inf, 'gain_r': 1.0, 'settings': {}}))
    with pytest.raises(GainStoreError, match='not finite'):
        load_gains(path, settings)


class SampledFirstOrder:
    """``dx/dt = a x + b w`` sampled with a zero-order hold at 10 ms (scipy's c2d)."""

    def __init__(self, a, b):
        self.a, self.b, _, _, _ = scipy.signal.cont2discrete(
            tuple(np.array([[v]]) for v in (a, b, 1.0, 0.0)), 0.01, 'zoh')
        self.x = 0.0

    def step(self, w):
        """Hold ``w`` over one period; return the state at its end."""
        self.x = float(self.a[0, 0] * self.x + self.b[0, 0] * w)
        return self.x


def lesson_gains(gains, y, r, y_m, h=0.01, gamma=1.5):
    """Return the lesson's gains after one Euler step: ``k - Gamma h phi e``, ``sgn(b) = 1``."""
    e = y - y_m
    return gains[0] - gamma * h * y * e, gains[1] - gamma * h * r * e


def lockstep_controller(ros, processes, store):
    """
    Start the lesson's controller on ``store``, in lockstep at 100 Hz.

    ``trigger: input``: tick ``k`` acts on the samples of tick ``k`` (the ones the test
    published before the tick's time), not on those of tick ``k - 1``.
    """
    return LockstepController(ros, processes, 10_000_000, (
        '-p', 'trigger:=input', '-p', f'gain_store:={store}', '-p', 'gain_store_period:=0.05'),
        listen_to=('control', 'controller/gain_y', 'controller/gain_r'))


def closed_loop(run, plant, model, ticks, first):
    """Run ``ticks`` ticks from tick ``first``; return ``(y, r, y_m, u)`` of each."""
    rows = []
    for k in range(first, first + ticks):
        r = 1.0 + 0.35 * math.sin(0.6 * k * 0.01)
        y, y_m = plant.x, model.x
        u = run.step(r, y, y_m)
        rows.append((y, r, y_m, u))
        plant.step(u)
        model.step(r)
    return rows


@pytest.mark.slow
def test_a_killed_controller_resumes_the_gains_it_had(processes, tmp_path):
    """
    A real controller process, SIGKILLed once its store holds its last gains, resumes them.

    In lockstep, the test plays clock, command, reference model and plant (the lesson's
    first-order plant and model sampled by scipy): the store must hold exactly the gains
    published at the last tick, and the restarted process must compute its first control
    from them and adapt on from them as the lesson's Euler step written here does.
    """
    store = tmp_path / 'gains.json'
    plant, model = SampledFirstOrder(-0.6, 2.0), SampledFirstOrder(-1.5, 1.5)
    session = RosSession()  # the first run's driver, closed before the restart
    try:
        first = lockstep_controller(session, processes, store)
        rows = closed_loop(first, plant, model, 300, 0)
        published = list(zip(first.received['controller/gain_y'],
                             first.received['controller/gain_r']))
        # the clock stands still: wait for a periodic save of the last tick's gains
        settings = GainSettings(1, 1.5, 1.5, '')
        spin_until(first.executor, lambda: store.exists() and
                   load_gains(store, settings) == published[-1], what='a save of the last gains')
        first.process.send_signal(signal.SIGKILL)
        first.process.wait(timeout=10)
    finally:
        session.close()
    gains = (0.0, 0.0)
    for (y, r, y_m, u), sent in zip(rows, published):  # the oracle: the lesson's Euler step
        assert u == pytest.approx(gains[0] * y + gains[1] * r, rel=1e-12, abs=1e-15)
        gains = lesson_gains(gains, y, r, y_m, h=0.01)
        assert sent == pytest.approx(gains, rel=1e-12, abs=1e-15)
    stored_y, stored_r = load_gains(store, settings)
    assert abs(stored_r) > 0.1  # it learned something to resume
    session = RosSession()  # made after the kill: it knows none of the killed endpoints
    try:
        second = lockstep_controller(session, processes, store)
        lines = read_until(second.process.stdout, lambda line: 'resumed' in line, timeout=60.0)
        assert f'resumed k_y = {stored_y:.9g}, k_r = {stored_r:.9g}' in lines[-1]
        rows = closed_loop(second, plant, model, 20, 300)
        gains = (stored_y, stored_r)
        for (y, r, y_m, u), sent in zip(rows, zip(second.received['controller/gain_y'],
                                                  second.received['controller/gain_r'])):
            assert u == pytest.approx(gains[0] * y + gains[1] * r, rel=1e-12, abs=1e-15)
            gains = lesson_gains(gains, y, r, y_m, h=0.01)
            assert sent == pytest.approx(gains, rel=1e-12, abs=1e-15)
        assert stop([second.process]) == [0]
    finally:
        session.close()
    # stopped cleanly, it saved once more at shutdown: the gains of its last tick
    assert load_gains(store, settings) == pytest.approx(gains, rel=1e-12, abs=1e-15)


def test_a_mismatched_store_is_reported_and_ignored(ros, tmp_path):
    store = tmp_path / 'gains.json'
    save_gains(store, 0.5, 0.5, GainSettings(1, 99.0, 1.5, ''))
    node = wall_controller(ros, Parameter('gain_store', value=str(store)))
    assert node.gains == (0.0, 0.0)  # the initial gains, not the other settings' ones
