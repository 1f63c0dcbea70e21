"""
The parts of the nodes' shell: lockstep gate, tick grid, rate check, rules, counts, names.

The first need no DDS; on a minimal node, the report's counts since the last report, the
inputs and outputs by name, and the output the timing log records.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.diagnostics import RATE_TOLERANCE, tick_rate_report
from direct_str_ros.nodes.lockstep_gate import LockstepGate
from direct_str_ros.nodes.parameters import sampling_settings
from direct_str_ros.nodes.sampled_input import SampledInput
from direct_str_ros.nodes.sampled_node import SampledNode
from direct_str_ros.nodes.tick_scheduler import (
    align_tolerance_ns, foreign_reason, grid_wait_ns, TickScheduler, timer_seconds)
import pytest
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from std_msgs.msg import Float64

SAMPLING = {'rate_hz': 100.0, 'lockstep': True, 'use_sim_time': True,
            'diagnostics_period': 1.0, 'tick_offset': 0.0, 'timing_log': '', 'start_time': 0.0,
            'realtime_priority': 0, 'cpu': -1, 'lock_memory': False}


def test_gate_runs_the_first_tick_at_once_and_later_ones_when_every_input_is_ready():
    inputs = [SampledInput('a', lockstep=True), SampledInput('b', lockstep=True)]
    gate = LockstepGate(inputs)
    assert gate.release(first=True) is None  # nothing armed
    assert not gate.arm(10)
    assert gate.release(first=True) == 10
    assert not gate.arm(20)
    assert gate.release(first=False) is None
    assert gate.waiting_for() == ['a', 'b']
    inputs[0].offer(1.0, 0.0)
    assert gate.release(first=False) is None
    assert gate.waiting_for() == ['b']
    inputs[1].offer(2.0, 0.0)
    assert gate.release(first=False) == 20
    assert not gate.pending


def test_gate_counts_an_overrun_when_a_tick_is_armed_over_a_waiting_one():
    gate = LockstepGate([SampledInput('a', lockstep=True)])
    gate.arm(10)
    gate.release(first=True)
    assert not gate.arm(20)
    assert gate.arm(30)
    assert gate.overruns == 1
    gate.arm(40)
    assert gate.overruns == 2


@pytest.mark.parametrize('now, offset, period, wait', [
    (0, 0, 10, 0), (3, 0, 10, 7), (13, 5, 10, 2), (25, 5, 10, 0),
    (1_000_000_007, 2_500_000, 10_000_000, 2_499_993),
])
def test_grid_arithmetic(now, offset, period, wait):
    assert grid_wait_ns(now, offset, period) == wait
    assert (now + wait - offset) % period == 0


def test_timer_seconds_come_back_from_rclpy_as_the_same_nanoseconds():
    # rclpy.node.Node.create_timer's conversion: int(float(seconds) * 1e9)
    durations = [round(1e9 / rate) for rate in range(1, 20_001)] + list(range(1, 10**6, 997))
    assert any(int(float(n / 1e9) * 1e9) != n for n in durations)  # the plain one is not
    assert all(int(float(timer_seconds(n)) * 1e9) == n for n in durations)


class TimedNode:
    """
    A node on simulated time with a scheduler whose ticks are counted as they run.

    On either executor the nodes run on: EventsExecutor (the default) keeps its own timers'
    next calls (``rcl_timer_get_next_call_time`` after each call, and at each jump of the
    clock), so the grid and the exchanged period are checked there as well as on rclpy's
    wait set.
    """

    def __init__(self, ros, kind: str = 'single'):
        self.node = ros.node(Node('timed', context=ros.context,
                                  parameter_overrides=[Parameter('use_sim_time', value=True)]))
        self.clock = self.node.get_clock()
        self.executor = ros.executor(self.node, kind=kind)
        self.ticks = []
        self.scheduler = TickScheduler(self.node, self.clock, self.ticks.append)

    def at(self, nanoseconds: int) -> list[int]:
        """Set the time, run every callback ready then, and return the ticks' times so far."""
        self.clock.set_ros_time_override(Time(nanoseconds=nanoseconds,
                                              clock_type=ClockType.ROS_TIME))
        # (on rclpy's wait set a ready timer runs in the first; EventsExecutor takes a few
        # events for it: the clock's jump, its timers' update, the call; the rest find none)
        for _ in range(8):
            self.executor.spin_once(timeout_sec=0)
        return list(self.ticks)


EXECUTORS = pytest.mark.parametrize('kind', ['single', 'events'])


@EXECUTORS
def test_timer_ticks_keep_their_grid_however_late_each_runs(ros, kind):
    # a start made on a stalled machine: every tick's callback runs 60% of a period late,
    # the first ten too (a grid started from a late callback would keep that lateness)
    timed = TimedNode(ros, kind)
    period, offset, ms = 10**7, 3 * 10**6, 10**6
    timed.at(100 * ms)
    timed.scheduler.start(period, offset)  # the grid: 103, 113, ... ms
    assert timed.scheduler.started
    assert timed.at(102 * ms) == []
    late = [103 * ms + k * period + 6 * ms for k in range(12)]
    for k, now in enumerate(late):
        assert timed.at(now) == late[:k + 1]
    assert timed.at(223 * ms - 1) == late  # not before its grid point
    assert timed.at(223 * ms) == late + [223 * ms]  # at it
    timed.scheduler.stop()
    assert timed.at(233 * ms) == late + [223 * ms]


@EXECUTORS
def test_timer_ticks_at_240_hz_never_come_before_their_grid_point(ros, kind):
    # rclpy makes a timer's period from float seconds: at 240 Hz (4,166,667 ns) that is a
    # nanosecond short, so a first wait made so comes a nanosecond early (and a period made
    # so would make every tick another nanosecond earlier)
    period = round(1e9 / 240)
    assert int(float(period / 1e9) * 1e9) == period - 1  # (the rounding guarded against)
    timed = TimedNode(ros, kind)
    timed.at(0)
    timed.scheduler.start(period, 0)
    for k in range(1, 40):
        assert len(timed.at(k * period - 1)) == k - 1, f'tick {k} a nanosecond early'
        assert timed.at(k * period)[-1] == k * period


@EXECUTORS
def test_a_timer_made_past_its_grid_point_by_a_stall_is_made_again(ros, monkeypatch, kind):
    # the clock moves on between the scheduler's reading it and rcl's making the timer
    # (a stall of 0.5 ms, past the tolerance of 0.1 ms at 100 Hz): the grid would be late
    timed = TimedNode(ros, kind)
    period, ms = 10**7, 10**6
    made = []
    real_create = Node.create_timer

    def stalled_create(node, *args, **kwargs):
        if not made:
            timed.clock.set_ros_time_override(Time(nanoseconds=100 * ms + ms // 2,
                                                   clock_type=ClockType.ROS_TIME))
        made.append(real_create(node, *args, **kwargs))
        return made[-1]
    monkeypatch.setattr(Node, 'create_timer', stalled_create)
    timed.at(100 * ms)
    timed.scheduler.start(period, 0)
    assert len(made) == 2 and list(timed.node.timers) == [made[1]]  # the first destroyed
    assert timed.at(110 * ms - 1) == []
    assert timed.at(110 * ms) == [110 * ms]
    assert timed.at(120 * ms) == [110 * ms, 120 * ms]
    timed.scheduler.stop()


@pytest.mark.parametrize('now, reason', [
    (50, 'it went back: another publisher of /clock, or a new lockstep_clock (a new run '
     'needs new nodes'),
    (125, "it is off this node's grid (a period of 0.01 s): another publisher of /clock, or "
     'a lockstep_clock of another rate_hz'),
    (135, "it is off this node's grid"),
    (1000, 'it is 87 ticks ahead: another publisher of /clock, or this node joined a run '
     'already under way'),
    (140, 'it is 1 tick ahead'),
])
def test_a_foreign_lockstep_time_is_told_by_where_it_lies(now, reason):
    # the last tick at 120 ms, 130 due, a period of 10 ms
    assert foreign_reason(now * 10**6, 130 * 10**6, 10 * 10**6).startswith(reason)


def test_lockstep_ticks_run_at_each_due_instant_and_no_foreign_time_moves_them(ros):
    # the ticks of follow() run inside the clock's update: set the time, count them at once
    node = ros.node(Node('follower', context=ros.context,
                         parameter_overrides=[Parameter('use_sim_time', value=True)]))
    clock = node.get_clock()
    ticks, read, foreign = [], [], []
    scheduler = TickScheduler(
        node, clock, lambda now_ns: (ticks.append(now_ns), read.append(clock.now().nanoseconds)),
        on_foreign=lambda now_ns, due_ns: foreign.append((now_ns // 10**6, due_ns // 10**6)))

    def at(milliseconds: float) -> list[int]:
        clock.set_ros_time_override(Time(nanoseconds=round(milliseconds * 1e6),
                                         clock_type=ClockType.ROS_TIME))
        assert ticks == read  # each tick is given the clock's time
        return [tick // 10**6 for tick in ticks]

    at(100)
    scheduler.follow(10 * 10**6)  # a period of 10 ms from t = 100 ms: first due at 110
    assert scheduler.started
    assert at(100) == [] and foreign == []  # the time it began at, published again
    assert at(110) == [110]
    assert at(110) == [110]  # the same time published again: no second tick
    assert at(120) == [110, 120]
    assert foreign == []
    # an outsider's times: past the due instant, between two ticks, back before the last;
    # none runs a tick, none moves the next due instant (130)
    assert scheduler.now_ns() == clock.now().nanoseconds  # followed without a read
    for outsider in (1000, 125, 50):
        assert at(outsider) == [110, 120]
        assert scheduler.now_ns() == 120 * 10**6  # the run's time: the outsider's is not
    assert foreign == [(1000, 130), (125, 130), (50, 130)]
    assert at(120) == [110, 120]  # the lockstep clock's last time again: nothing
    assert at(130) == [110, 120, 130]  # its next: the tick the outsider did not disturb
    assert at(140) == [110, 120, 130, 140]
    assert len(foreign) == 3
    scheduler.stop()
    assert not scheduler.started
    assert at(200) == [110, 120, 130, 140]  # stopped: no tick, nothing foreign
    assert len(foreign) == 3
    scheduler.follow(10 * 10**6)  # again, a period from now
    assert at(205) == [110, 120, 130, 140]
    assert foreign[3:] == [(205, 210)]
    assert at(210) == [110, 120, 130, 140, 210]
    # resumed on its own grid (its last tick at 220) while the clock is at the next, 230,
    # which a lockstep clock publishing it again does not change: that tick runs at once
    scheduler.stop()
    at(230)
    scheduler.follow(10 * 10**6, last_ns=220 * 10**6)
    assert [tick // 10**6 for tick in ticks] == [110, 120, 130, 140, 210, 230]
    assert at(240) == [110, 120, 130, 140, 210, 230, 240]
    # ROS time switched off (use_sim_time false): no tick, the time is the system's
    node.set_parameters([Parameter('use_sim_time', value=False)])
    assert not clock.ros_time_is_active
    assert len(ticks) == 7
    first, second = scheduler.now_ns(), scheduler.now_ns()
    assert 10**18 < first <= second  # (the system clock's epoch, read each time), not 210 ms
    clock.set_ros_time_override(Time(nanoseconds=300 * 10**6, clock_type=ClockType.ROS_TIME))
    node.set_parameters([Parameter('use_sim_time', value=True)])  # on again: at 300 ms
    assert scheduler.now_ns() == clock.now().nanoseconds == 300 * 10**6
    assert at(310)[-2:] == [240, 310]  # the period begins again at the switch
    assert len(foreign) == 4
    scheduler.stop()


def test_lockstep_ticks_given_by_call_run_as_the_clock_s_advances_did(ros):
    # a clock only its caller sets (a lockstep clock in the process): no jump callback, the
    # caller sets the clock and hands the scheduler the time
    node = ros.node(Node('told', context=ros.context,
                         parameter_overrides=[Parameter('use_sim_time', value=True)]))
    clock = node.get_clock()
    ticks, foreign = [], []
    scheduler = TickScheduler(node, clock, ticks.append,
                              on_foreign=lambda now_ns, due_ns: foreign.append(now_ns))

    def set_clock(milliseconds: int) -> None:
        clock.set_ros_time_override(Time(nanoseconds=milliseconds * 10**6,
                                         clock_type=ClockType.ROS_TIME))
    set_clock(100)
    scheduler.follow(10 * 10**6)
    given = scheduler.take_time_by_call()
    set_clock(110)
    assert ticks == []  # the clock's change alone runs nothing now
    given(110 * 10**6)
    assert ticks == [110 * 10**6] and scheduler.now_ns() == 110 * 10**6
    given(110 * 10**6)  # the last tick's time again: nothing
    given(125 * 10**6)  # off the grid: foreign, no tick
    given(125 * 10**6)  # the same time again: no change of the clock, nothing (as a jump)
    assert ticks == [110 * 10**6] and foreign == [125 * 10**6]
    set_clock(120)
    given(120 * 10**6)
    assert ticks == [110 * 10**6, 120 * 10**6]
    scheduler.stop()
    given(130 * 10**6)  # stopped: nothing runs
    assert len(ticks) == 2 and not scheduler.started
    scheduler.follow(10 * 10**6, last_ns=120 * 10**6)  # resumed: still by call
    set_clock(130)
    assert len(ticks) == 2
    given(130 * 10**6)
    assert ticks[-1] == 130 * 10**6 and len(foreign) == 1
    scheduler.stop()


def test_align_tolerance_is_one_percent_of_the_period_at_least_50_us():
    assert align_tolerance_ns(1_000_000) == 50_000
    assert align_tolerance_ns(10_000_000) == 100_000


@pytest.mark.parametrize('ticks, seconds, level, message', [
    (100, 1.0, DiagnosticStatus.OK, 'desired tick rate met'),
    (91, 1.0, DiagnosticStatus.OK, 'desired tick rate met'),
    (89, 1.0, DiagnosticStatus.WARN, 'tick rate too low: 89.0 Hz of 100 Hz'),
    (111, 1.0, DiagnosticStatus.WARN, 'tick rate too high: 111.0 Hz of 100 Hz'),
    (0, 1.0, DiagnosticStatus.ERROR, 'no ticks in the last report period'),
])
def test_tick_rate_check_like_diagnostic_updaters_frequency_status(ticks, seconds, level,
                                                                   message):
    report = tick_rate_report(ticks, seconds, 100.0)
    assert (report.task, report.level, report.message) == ('tick rate', level, message)
    assert dict(report.values)['achieved_rate_hz'] == f'{ticks / seconds:.3f}'
    assert dict(report.values)['tolerance'] == f'{RATE_TOLERANCE:g}'


def test_sampling_settings_and_their_rules():
    settings = sampling_settings(SAMPLING, SAMPLING)
    assert (settings.period_ns, settings.period, settings.lockstep) == (10_000_000, 0.01, True)
    with pytest.raises(ParameterError, match="'rate_hz' = 200.0 is invalid: cannot change"):
        sampling_settings({**SAMPLING, 'rate_hz': 200.0}, {'rate_hz': 200.0},
                          running_lockstep=True)
    with pytest.raises(ParameterError, match='requires use_sim_time'):
        sampling_settings({**SAMPLING, 'use_sim_time': False}, {})
    with pytest.raises(ParameterError, match="'diagnostics_period' = 0.0"):
        sampling_settings({**SAMPLING, 'diagnostics_period': 0.0}, {})
    # a read-only rule of the world outside is checked when its parameter is set, not at
    # every change of another (a timing log's directory gone since the start)
    gone = {**SAMPLING, 'timing_log': '/nonexistent/dir/log.npz', 'lockstep': False}
    assert sampling_settings(gone, {'input_timeout': 0.5}).timing_log == gone['timing_log']
    with pytest.raises(ParameterError, match="'timing_log' = .* its directory must exist"):
        sampling_settings(gone, gone)
    for period in (1e-12, 1e10):  # a flood of reports; a timer rclpy refuses with a TypeError
        with pytest.raises(ParameterError, match=rf"'diagnostics_period' = {period!r} is "
                           r'invalid: must be in \[0.01, 86400\]'):
            sampling_settings({**SAMPLING, 'diagnostics_period': period}, {})


def test_every_node_reports_the_tick_rate_it_runs_at(ros):
    # On simulated time, stepped one tick at a time, each report made after a whole number of
    # ticks (its timer is wall-clock timed: an hour here, so the test makes them): 50 ticks
    # in 0.5 s of node time are the node's 100 Hz exactly, however fast the machine runs.
    from direct_str_ros.tools.scenario import NODES
    from helpers import advance_all, four_nodes, spin_until

    nodes, driver, reports, executor = four_nodes(ros, rate_hz=100.0,
                                                  diagnostics_period=3600.0)

    def rated(name):
        return [s for s in reports if s.name == f'{name}: tick rate']

    k = 0
    for report in range(3):  # the first report's window began at the start
        for _ in range(50):
            k += 1
            advance_all(executor, driver, nodes, k * 10_000_000)
        for node in nodes:
            node._publish_diagnostics()
        spin_until(executor, lambda: all(len(rated(name)) > report for name in NODES),
                   what='the reports')
    for name in NODES:
        for status in rated(name)[1:]:
            achieved = float({p.key: p.value for p in status.values}['achieved_rate_hz'])
            assert (status.message, achieved) == ('desired tick rate met', 100.0), name


class CountingNode(SampledNode):
    """A minimal node: counts its ticks cumulatively and reports them since the last report."""

    def __init__(self, **kwargs) -> None:
        super().__init__('counting', 'counting', inputs=['events_in'],
                         outputs=['events_out', 'events_twice'], **kwargs)
        self.events = 0
        self.start()

    def build_config(self, values):
        return None

    def apply_config(self, config) -> None:
        pass

    def update(self, time, period, inputs):
        self.events += 1
        return float(self.events), 2.0 * self.events

    def counters(self):
        return {'events': self.events}

    def faults(self):
        since = self.since_report('events')
        causes = {'events': (DiagnosticStatus.WARN, f'{since} events since the last report')}
        return causes if since else {}, [('events', str(self.events)),
                                         ('events_since_report', str(since))]


def test_faults_is_a_query_and_counts_since_the_last_report_are_exact(ros):
    # Ticks on simulated time, reports on wall-clock time: however the reports fall between
    # the ticks, each one's count since the last is the growth of the cumulative count from
    # the report before, every tick counted once; and faults() changes nothing.
    from helpers import advance_clock, Driver, sim_params, spin_until

    node = ros.node(CountingNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, diagnostics_period=0.05)))
    driver = ros.node(Driver(ros.context))
    statuses = []
    driver.create_subscription(
        DiagnosticArray, '/diagnostics', lambda message: statuses.extend(
            {'level': s.level, 'message': s.message, **{v.key: v.value for v in s.values}}
            for s in message.status if s.name == 'counting: counting'), 1000)
    executor = ros.executor(node, driver)

    def reported(events):
        return any(status['events'] == str(events) for status in statuses)

    for ticks in (3, 2):
        for _ in range(ticks):
            advance_clock(executor, driver, node, (node.ticks + 1) * 10_000_000)
            assert node.faults() == node.faults()
        events = node.events
        spin_until(executor, lambda: reported(events), what=f'a report of {events} events')
        # Reported and published: nothing since, asked twice or during a report.
        assert node.since_report('events') == 0
        assert node.faults() == node.faults() == (
            {}, [('events', str(events)), ('events_since_report', '0')])
    assert node.events == 5
    previous = 0
    for status in statuses:
        events = int(status['events'])
        since = events - previous
        assert int(status['events_since_report']) == since, (status, previous)
        if since:
            assert (status['level'], status['message']) == (
                DiagnosticStatus.WARN, f'{since} events since the last report')
        else:
            assert (status['level'], status['message']) == (DiagnosticStatus.OK, 'running')
        previous = events
    nonzero = [status for status in statuses if status['events_since_report'] != '0']
    assert len(nonzero) >= 2  # the second phase's ticks came after a report of the first's
    assert sum(int(status['events_since_report']) for status in statuses) == 5
    with pytest.raises(KeyError, match=r"since_report\('event'\): the node has no such "
                       r"counter; its counters\(\) are \['events'\]"):
        node.since_report('event')


def lockstep_counting(ros, make=None):
    """
    Return a lockstep node (``make``, default :class:`CountingNode`), its input's callback, ``at``.

    ``at`` sets the node clock's time (every change runs the clock's callbacks at once, as
    an arriving /clock would) and returns the node's tick count; ``receive(message)``
    delivers a sample on ``events_in`` as the subscription would.
    """
    from helpers import sim_params

    node = ros.node((make or CountingNode)(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, lockstep=True)))
    clock = node.get_clock()
    receive = next(subscription.callback for subscription in node.subscriptions
                   if subscription.topic_name == '/events_in')

    def at(milliseconds: int) -> int:
        clock.set_ros_time_override(Time(nanoseconds=milliseconds * 10**6,
                                         clock_type=ClockType.ROS_TIME))
        return node.events
    return node, receive, at


def test_a_paused_lockstep_node_runs_its_armed_tick_only_once_resumed(ros):
    # Tick 2's time armed the gate; it waits for the input's sample. The node pauses
    # (lifecycle deactivate): the sample arriving then runs nothing. Resumed while the clock
    # still carries tick 2's time (the lockstep clock waits for it), it runs tick 2 at once,
    # then tick 3 at its time: its ticks stay the clock's.
    node, receive, at = lockstep_counting(ros)
    assert at(10) == 1  # the first tick has no inputs to wait for
    assert at(20) == 1  # armed: waits for the sample of tick 1
    node.pause_ticks()
    receive(Float64(data=1.0))
    assert node.events == 1  # paused: the armed tick does not run
    node.resume_ticks()
    assert node.events == 2  # tick 2, at the clock's time
    assert at(25) == 2  # not a time of its grid
    receive(Float64(data=2.0))
    assert at(30) == 3
    assert node.ticks == 3 and node.foreign_times == 1


def test_a_lockstep_sample_arriving_at_an_outsiders_time_is_stamped_with_the_runs(ros):
    # A sample delivered while an outsider's /clock had the node's clock far back would be
    # half a second old at the next tick, and that tick's inputs stale (safe_control)
    node, receive, at = lockstep_counting(ros)
    assert at(10) == 1
    for outsider in (5000, 2):
        at(outsider)
        receive(Float64(data=1.0))  # tick 1's sample, delivered at the outsider's time
        assert node.input_topic('events_in').last_good_time == 0.01  # the run's time
    assert node.events == 1
    assert node.input_topic('events_in').age(0.02) == pytest.approx(0.01)
    assert at(20) == 2


def test_inputs_and_outputs_by_name_and_the_logged_output(ros, tmp_path):
    from helpers import advance_clock, Driver, sim_params
    from direct_str_ros.nodes.tick_log import load

    path = tmp_path / 'counting.npz'

    class Logged(CountingNode):
        logged_output = 'events_twice'

    node = Logged(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, timing_log=str(path)))
    driver = ros.node(Driver(ros.context, publish_to=('events_in',)))
    executor = ros.executor(node, driver)
    try:
        assert node.input_topic('events_in') is node.inputs[0]
        assert node.output_topic('events_twice').publisher.topic_name == '/events_twice'
        with pytest.raises(KeyError, match=r"input 'plant_output': not one of the node's "
                           r"inputs \['events_in'\]"):
            node.input_topic('plant_output')
        with pytest.raises(KeyError, match=r"output 'control': not one of the node's "
                           r"outputs \['events_out', 'events_twice'\]"):
            node.output_topic('control')
        for tick in range(1, 4):
            advance_clock(executor, driver, node, tick * 10_000_000)
    finally:
        executor.remove_node(node)
        node.destroy_node()  # writes the log
    log = load(path)
    assert list(log['output']) == [2.0, 4.0, 6.0]
    assert str(log['output_name']) == 'events_twice'


def test_on_wall_clock_a_sample_nobody_subscribes_to_is_not_published(ros):
    from direct_str_ros.nodes.qos import (
        LOCKSTEP_QOS, WALL_PUBLISHER_QOS, WALL_SUBSCRIPTION_QOS)
    from direct_str_ros.nodes.sampled_node import Float64Output
    from helpers import spin_until
    from rclpy.node import Node
    node = ros.node(Node('shell_outputs', context=ros.context))
    wall = Float64Output(node.create_publisher(Float64, 'wall', WALL_PUBLISHER_QOS),
                         ros.context)
    lockstep = Float64Output(node.create_publisher(Float64, 'kept', LOCKSTEP_QOS),
                             ros.context)
    assert wall.publish(1.0) is False  # nobody listens: nothing serialized, nothing sent
    # transient local (lockstep, or a QoS override): every sample, for a late peer's history
    assert lockstep.publish(1.0) is True
    received = []
    node.create_subscription(Float64, 'wall', lambda m: received.append(m.data),
                             WALL_SUBSCRIPTION_QOS)
    executor = ros.executor(node)
    spin_until(executor, lambda: wall.publisher.get_subscription_count() == 1,
               what='the subscription to match')
    assert wall.publish(2.0) is True
    spin_until(executor, lambda: received == [2.0], what='the sample')


def test_a_timing_log_that_cannot_be_written_still_lets_the_node_go(ros, tmp_path):
    # np.savez raised in destroy_node: the node (and its DDS participant) was never destroyed
    from helpers import sim_params
    from rclpy._rclpy_pybind11 import InvalidHandle
    directory = tmp_path / 'logs'
    directory.mkdir()
    node = CountingNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, timing_log=str(directory / 'counting.npz')))
    errors = []
    node.get_logger().error = lambda message, **kwargs: errors.append(message)
    directory.rmdir()  # gone while the node ran
    node.destroy_node()
    with pytest.raises(InvalidHandle):  # destroyed
        node.get_name()
    assert errors == [f'cannot write the timing log {directory / "counting.npz"}: '
                      'No such file or directory']


class FailingNode(CountingNode):
    """A counting node whose update raises at one tick; it records what each tick was given."""

    def __init__(self, failing, **kwargs) -> None:
        self.failing, self.given = failing, []
        super().__init__(**kwargs)

    def update(self, time, period, inputs):
        self.given.append((round(time, 9), inputs[0]))
        if len(self.given) == self.failing:
            raise RuntimeError('injected')
        return super().update(time, period, inputs)


@pytest.mark.parametrize('failing', [1, 2, 4])
def test_a_failed_lockstep_tick_is_still_a_tick(ros, failing):
    # A failed tick went uncounted: the next one ran on its time, and after a failed first
    # tick every later one on the samples of the tick before last (the clock counts samples)
    node, receive, at = lockstep_counting(ros, lambda **kwargs: FailingNode(failing, **kwargs))
    errors = []
    node.get_logger().error = lambda message, **kwargs: errors.append(message)
    for k in range(1, 7):
        at(10 * k)
        receive(Float64(data=float(k)))  # the producer's sample of tick k, used at k + 1
    assert node.given == [(0.01 * k, None if k == 1 else float(k - 1)) for k in range(1, 7)]
    assert node.ticks == 6 and node.events == 5
    assert errors == ['tick failed: RuntimeError: injected']
    assert node.input_topic('events_in').ready()  # tick 6's sample, for tick 7: only it
    at(70)
    assert node.given[-1] == (0.07, 6.0) and not node.input_topic('events_in').ready()


@EXECUTORS
def test_a_clock_message_rclpy_cannot_read_is_dropped_and_the_node_ticks_on(ros, kind):
    # rclpy's time source raised ValueError on a negative time, out of the executor: the
    # node's process ended (`ros2 topic pub /clock ... "{clock: {sec: -5}}"`)
    from helpers import advance_clock, Driver, sim_params, spin_until
    from rosgraph_msgs.msg import Clock
    node = ros.node(CountingNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0)))
    driver = ros.node(Driver(ros.context))
    executor = ros.executor(node, driver, kind=kind)
    errors = []
    node.get_logger().error = lambda message, **kwargs: errors.append(message)
    negative = Clock()
    negative.clock.sec = -5

    def dropped():
        driver.clock_pub.publish(negative)
        return bool(errors)
    spin_until(executor, dropped, what='the negative time dropped')
    assert errors[0] == ('dropped a /clock message rclpy cannot read (sec = -5, nanosec = 0: '
                         'Seconds value must not be negative); only a simulator or the '
                         'lockstep_clock may publish /clock')
    assert node.get_clock().now().nanoseconds == 0  # no clock changed
    for k in (1, 2):
        advance_clock(executor, driver, node, k * 10_000_000)  # ticks on, on the real clock
    assert node.ticks == 2 and node._unreadable_clock >= 1


def test_the_jump_threshold_follows_a_change_of_rate(ros):
    # it was made once at the start (max(1 s, 10 periods) of 100 Hz): after a change to
    # 0.25 Hz the clock's ordinary steps of a few seconds counted as jumps
    from helpers import sim_params
    node = ros.node(CountingNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0)))
    clock = node.get_clock()

    def at(seconds):
        clock.set_ros_time_override(Time(nanoseconds=round(seconds * 1e9),
                                         clock_type=ClockType.ROS_TIME))
        return node._clock_jumps
    assert at(0.5) == 0  # from 0: half a second, no jump
    assert at(3.0) == 1  # 2.5 s: past the 1 s of 100 Hz
    assert node.set_parameters_atomically([Parameter('rate_hz', value=0.25),
                                           Parameter('input_timeout', value=9.0)]).successful
    assert at(8.0) == 1  # 5 s: less than 10 periods (40 s) of 0.25 Hz
    assert at(60.0) == 2  # 52 s: a jump
