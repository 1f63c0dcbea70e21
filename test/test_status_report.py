"""
The ``/diagnostics`` report of a sampled-data node, without a node: fake inputs and counters.

The statuses, keys and messages are those of docs/interface.md ("Diagnostics") and
docs/faults.md; the counts and rates expected are worked out in each test from what it fed.
"""

import math
from typing import NamedTuple

from diagnostic_msgs.msg import DiagnosticStatus
from direct_str_ros.nodes.sampled_input import SampledInput
from direct_str_ros.nodes.status_report import ShellCounts, StatusReporter
import pytest

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
SECOND = 1_000_000_000


class Endpoint(NamedTuple):
    """What the reporter reads of a publisher (rclpy's TopicEndpointInfo has these)."""

    node_namespace: str
    node_name: str


class Logger:
    """Records what the reporter logs."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def error(self, message: str) -> None:
        self.lines.append(('error', message))

    def warning(self, message: str) -> None:
        self.lines.append(('warning', message))

    def info(self, message: str) -> None:
        self.lines.append(('info', message))


class Fixture:
    """A reporter on fake inputs, with the node's faults, counters and publishers as data."""

    def __init__(self, inputs=('plant_output',), lockstep=False, counts=None, faults=None,
                 start_ns=0) -> None:
        self.inputs = [SampledInput(name, lockstep) for name in inputs]
        self.logger = Logger()
        self.publishers = {name: [Endpoint('/', 'producer')] for name in inputs}
        self.counts = {} if counts is None else counts
        self.faults = faults or (lambda: ({}, []))
        self.reporter = StatusReporter(
            'adaptive control', 'adapting', self.inputs, lockstep, [], self.logger,
            lambda name: self.publishers[name], lambda: self.faults(), lambda: self.counts,
            start_ns)

    def report(self, now_ns, ticks, publish=True, **shell):
        """Return ``(task status, tick rate status)`` of a report built (and published)."""
        counts = {'start_ns': 0, 'ticks': ticks, 'rate_hz': 100.0, 'lockstep_overruns': 0,
                  'duplicate_timer_events': 0, 'clock_jumps': 0, 'foreign_times': 0,
                  'last_foreign': (0, 0)}
        counts.update(shell)
        task, rate = self.reporter.report(now_ns, ShellCounts(**counts))
        if publish:
            self.reporter.published()
        return task, rate


def test_a_quiet_report_has_every_key_of_the_interface_in_order():
    fixture = Fixture(inputs=('reference', 'plant_output'),
                      faults=lambda: ({}, [('state', 'adapting')]))
    fixture.inputs[0].offer(1.0, now=0.25)
    for k in range(3):
        fixture.inputs[1].offer(0.5, now=0.5 + k * 0.01)
    task, rate = fixture.report(SECOND, 100)
    assert (task.task, task.level, task.message) == ('adaptive control', OK, 'adapting')
    assert list(task.values) == [
        ('ticks', '100'), ('lockstep', 'false'), ('lockstep_overruns', '0'),
        ('duplicate_timer_events', '0'), ('clock_jumps', '0'), ('foreign_times', '0'),
        ('unreadable_clock_messages', '0'), ('realtime', 'off'),
        ('reference.received', '1'), ('reference.rejected', '0'),
        ('reference.age_s', f'{1.0 - 0.25:.6f}'), ('reference.rate_hz', f'{1 / 1.0:.1f}'),
        ('reference.publishers', '1'),
        ('plant_output.received', '3'), ('plant_output.rejected', '0'),
        ('plant_output.age_s', f'{1.0 - 0.52:.6f}'), ('plant_output.rate_hz', f'{3 / 1.0:.1f}'),
        ('plant_output.publishers', '1'),
        ('state', 'adapting'),
    ]
    assert (rate.task, rate.level, rate.message) == ('tick rate', OK, 'desired tick rate met')
    assert fixture.logger.lines == []


def test_rejected_samples_are_reported_once_and_only_after_the_report_is_published():
    fixture = Fixture()
    for value in (math.nan, 1.0, math.inf):
        fixture.inputs[0].offer(value, now=0.1)
    expected = (WARN, 'discarded 2 non-finite input samples since the last report')
    task, _ = fixture.report(SECOND, 100, publish=False)
    assert (task.level, task.message) == expected
    task, _ = fixture.report(SECOND, 100)  # the unpublished report lost no count
    assert (task.level, task.message) == expected
    fixture.inputs[0].offer(-math.inf, now=1.5)
    task, _ = fixture.report(2 * SECOND, 200)
    assert task.message == 'discarded 1 non-finite input samples since the last report'
    task, _ = fixture.report(3 * SECOND, 300)
    assert (task.level, task.message) == (OK, 'adapting')
    # Logged once when it began, once when it ended (the second report's is the same fault).
    assert fixture.logger.lines == [('warning', expected[1]),
                                    ('info', 'cleared: discarded 1 non-finite input samples '
                                     'since the last report')]


def test_failed_ticks_name_their_count_and_the_last_error():
    fixture = Fixture()
    fixture.reporter.tick_failed('ValueError: first')
    fixture.reporter.tick_failed('ZeroDivisionError: second')
    task, _ = fixture.report(SECOND, 100)
    assert (task.level, task.message) == (
        ERROR, '2 ticks failed since the last report, the last with ZeroDivisionError: second')
    assert fixture.report(2 * SECOND, 200)[0].level == OK
    fixture.reporter.tick_failed('KeyError: third')
    assert fixture.report(3 * SECOND, 300)[0].message == \
        '1 ticks failed since the last report, the last with KeyError: third'


@pytest.mark.parametrize('lockstep, level', [(False, WARN), (True, ERROR)])
def test_a_second_publisher_on_an_input(lockstep, level):
    fixture = Fixture(lockstep=lockstep)
    fixture.publishers['plant_output'] = [Endpoint('/', 'plant'), Endpoint('/', 'intruder')]
    task, _ = fixture.report(SECOND, 100)
    assert (task.level, task.message) == (
        level, "2 publishers on 'plant_output' (/intruder, /plant): samples of different "
        'sources are mixed')
    assert dict(task.values)['plant_output.publishers'] == '2'
    assert dict(task.values)['lockstep'] == str(lockstep).lower()
    fixture.inputs[0].given_by = '/plant'  # (plant_output given by call in the process)
    task, _ = fixture.report(2 * SECOND, 200)
    assert (task.level, task.message) == (
        level, "2 publishers on 'plant_output' (/intruder, /plant): only /plant's samples are "
        "read, by call in this process; the others' are not")


@pytest.mark.parametrize('counted, listed, reported', [
    (1, None, '1'),  # one publisher counted: never listed
    (2, ['plant', 'intruder'], '2'),
    (2, ['plant'], '1'),  # one left between the count and the list
])
def test_publishers_are_listed_only_when_counted_more_than_one(counted, listed, reported):
    inputs = [SampledInput('plant_output', False)]
    asked = []

    def publishers(name):
        asked.append(name)
        return [Endpoint('/', node) for node in listed]

    reporter = StatusReporter('adaptive control', 'adapting', inputs, False, [], Logger(),
                              publishers, lambda: ({}, []), lambda: {}, 0,
                              publisher_count=lambda name: counted)
    task, _ = reporter.report(SECOND, ShellCounts(0, 100, 100.0, 0, 0, 0, 0, (0, 0)))
    assert asked == ([] if listed is None else ['plant_output'])
    assert dict(task.values)['plant_output.publishers'] == reported
    assert (task.level == WARN) == (reported == '2')


def test_an_input_faster_than_the_node_ticks():
    fixture = Fixture(start_ns=9 * SECOND // 10)
    for k in range(475):  # in 0.1 s: 4750 Hz
        fixture.inputs[0].offer(1.0, now=0.9 + k * 1e-4)
    task, rate = fixture.report(SECOND, 10)
    assert (task.level, task.message) == (
        WARN, "'plant_output' arrives at 4750 Hz, faster than the node ticks (100 Hz): "
        'samples are being overwritten')
    assert dict(task.values)['plant_output.rate_hz'] == f'{475 / 0.1:.1f}'
    assert rate.message == 'desired tick rate met'  # 10 ticks in 0.1 s
    # As many samples as ticks (and one more) is no fault, whatever the window.
    for k in range(11):
        fixture.inputs[0].offer(1.0, now=1.0)
    assert fixture.report(SECOND + SECOND // 10, 20)[0].level == OK


def test_the_tick_rate_window_is_the_report_period_or_since_a_clock_jump():
    fixture = Fixture(inputs=())
    rate = fixture.report(SECOND, 50)[1]  # 50 ticks in 1 s at 100 Hz
    assert (rate.level, rate.message) == (WARN, 'tick rate too low: 50.0 Hz of 100 Hz')
    assert dict(rate.values)['achieved_rate_hz'] == f'{50 / 1.0:.3f}'
    assert fixture.report(2 * SECOND, 150)[1].message == 'desired tick rate met'  # 100 in 1 s
    fixture.reporter.restart_window(5 * SECOND // 2, 170)  # a jump: 170 ticks so far
    rate = fixture.report(3 * SECOND, 220)[1]  # 50 ticks in 0.5 s
    assert dict(rate.values)['achieved_rate_hz'] == f'{50 / 0.5:.3f}'
    task, rate = fixture.report(4 * SECOND, 220)
    assert (rate.level, rate.message) == (ERROR, 'no ticks in the last report period')
    assert dict(task.values)['ticks'] == '220'


def test_an_unpublished_report_leaves_the_window_open():
    fixture = Fixture(inputs=())
    fixture.report(SECOND, 100, publish=False)
    rate = fixture.report(2 * SECOND, 200)[1]
    assert dict(rate.values)['achieved_rate_hz'] == f'{200 / 2.0:.3f}'


def test_before_start_time_and_lockstep_overruns():
    fixture = Fixture(inputs=())
    task, rate = fixture.report(SECOND, 0, start_ns=7 * SECOND // 2)
    assert (task.level, task.message) == (OK, 'waiting for start_time, 2.5 s from now')
    assert (rate.level, rate.message) == (OK, 'not started yet (start_time)')
    task, _ = fixture.report(5 * SECOND, 150, lockstep_overruns=3, clock_jumps=2,
                             duplicate_timer_events=4)
    assert (task.level, task.message) == (
        ERROR, '3 lockstep overruns: a tick was armed while the previous one still waited '
        'for inputs')
    values = dict(task.values)
    assert (values['lockstep_overruns'], values['clock_jumps'],
            values['duplicate_timer_events']) == ('3', '2', '4')


def test_a_foreign_lockstep_time_is_an_error_that_stays_and_names_both_times():
    fixture = Fixture(inputs=())
    task, _ = fixture.report(SECOND, 100)
    assert task.level == OK
    for now in (2, 3):  # counted since the start: it does not clear at the next report
        task, _ = fixture.report(now * SECOND, 100 * now, foreign_times=3,
                                 last_foreign=(1_000_002_000_000, 1_000_010_000_000))
        assert (task.level, task.message) == (  # (1000.002 and 1000.01 are told apart)
            ERROR, '3 times on /clock were not the next lockstep tick (the last t = 1000.002 '
            's, when t = 1000.01 s was due): no tick ran at them; only the lockstep_clock may '
            'publish /clock, to nodes that were there at the start of its run')
        assert dict(task.values)['foreign_times'] == '3'
    task, _ = Fixture(inputs=()).report(SECOND, 100, foreign_times=1, last_foreign=(0, SECOND))
    assert task.message.startswith('1 time on /clock was not the next lockstep tick (the last '
                                   't = 0 s, when t = 1 s was due)'), task.message


def test_the_worst_level_wins_and_its_messages_are_joined():
    fixture = Fixture(faults=lambda: ({'stale': (ERROR, 'stale inputs'),
                                       'excitation': (WARN, 'low excitation')}, []))
    fixture.reporter.tick_failed('ValueError: x')
    task, _ = fixture.report(SECOND, 100)
    assert (task.level, task.message) == (
        ERROR, 'stale inputs; 1 ticks failed since the last report, the last with ValueError: x')


def test_counts_since_the_last_report_come_from_the_snapshot_of_the_published_one():
    counts = {'discarded_updates': 0}
    seen = []

    def faults():
        first = fixture.reporter.since_report('discarded_updates')
        counts['discarded_updates'] += 1  # an event while the report is built ...
        seen.append((first, fixture.reporter.since_report('discarded_updates')))
        return {}, []

    fixture = Fixture(counts=counts, faults=faults)
    counts['discarded_updates'] = 4
    assert fixture.reporter.since_report('discarded_updates') == 4  # a query, any time
    assert fixture.reporter.since_report('discarded_updates') == 4
    fixture.report(SECOND, 100)
    assert seen == [(4, 4)]  # ... is not in this report's view
    # ... but in the next one: the snapshot is the report's view (4), now 5.
    assert fixture.reporter.since_report('discarded_updates') == 5 - 4
    fixture.report(2 * SECOND, 200, publish=False)
    assert seen[-1] == (1, 1)
    assert fixture.reporter.since_report('discarded_updates') == 6 - 4  # not published
    fixture.report(3 * SECOND, 300)
    assert seen[-1] == (2, 2)
    assert fixture.reporter.since_report('discarded_updates') == 7 - 6
    counts['discarded_updates'] = 3  # the node reset its counter: counted from zero
    assert fixture.reporter.since_report('discarded_updates') == 3


def test_an_unknown_counter_or_a_count_that_is_not_one_is_refused():
    fixture = Fixture(counts={'saturated_ticks': 2})
    with pytest.raises(KeyError, match=r"since_report\('saturated'\): the node has no such "
                       r"counter; its counters\(\) are \['saturated_ticks'\]"):
        fixture.reporter.since_report('saturated')
    for bad in (-1, 1.5, True, None):
        fixture.counts['saturated_ticks'] = bad
        with pytest.raises(ValueError, match=rf"counters\(\)\['saturated_ticks'\] = "
                           rf'{bad!r} is invalid: a count must be an integer >= 0'):
            fixture.report(SECOND, 100)


def test_a_clock_message_rclpy_cannot_read_is_an_error_with_the_message():
    inputs = [SampledInput('plant_output', False)]
    reporter = StatusReporter('adaptive control', 'adapting', inputs, False, [], Logger(),
                              lambda name: [], lambda: ({}, []), lambda: {}, 0,
                              publisher_count=lambda name: 1)
    last = 'sec = -5, nanosec = 0: Seconds value must not be negative'
    task, _ = reporter.report(SECOND, ShellCounts(0, 100, 100.0, 0, 0, 0, 0, (0, 0), 2, last))
    assert (task.level, task.message) == (
        ERROR, f'2 /clock messages rclpy cannot read dropped (the last: {last}): another '
        'publisher of /clock')
    assert dict(task.values)['unreadable_clock_messages'] == '2'


@pytest.mark.parametrize('rate_hz, phase, jitter', [
    (2.0, 0.25, 0.2), (0.5, 0.3, 0.0), (3.0, 0.1, 0.15), (50.0, 0.5, 0.1)])
def test_a_node_slower_than_its_reports_is_judged_over_enough_periods(rate_hz, phase, jitter):
    # Reports about a second apart (a wall-clock timer, late by up to `jitter`) of a node
    # ticking on its grid at 2 Hz counted 1, 2 or 3 ticks and flapped between WARNs; at
    # 0.5 Hz between ERROR (no tick) and WARN (1 Hz of 0.5 Hz).
    fixture = Fixture(inputs=())
    period = 1.0 / rate_hz
    levels, messages = [], []
    for second in range(1, 121):
        now = second + jitter * (second % 2)
        ticks = math.floor(now / period - phase) + 1  # ticks at (phase + k) periods
        last = (phase + ticks - 1) * period
        rate = fixture.report(round(now * SECOND), ticks, rate_hz=rate_hz,
                              last_tick_ns=round(last * SECOND))[1]
        levels.append(rate.level)
        messages.append(rate.message)
    assert set(levels) == {OK}, messages
    assert messages[-1] == 'desired tick rate met'  # judged, once 20 periods are behind
    # the same node stopped: its status says so within LIVE_PERIODS periods
    for second in range(121, 121 + math.ceil(2 * period) + 1):
        rate = fixture.report(second * SECOND, ticks, rate_hz=rate_hz,
                              last_tick_ns=round(last * SECOND))[1]
    assert (rate.level, rate.message) == (ERROR, 'no ticks in the last report period')


def test_a_fast_node_is_judged_on_each_report_period_as_before():
    fixture = Fixture(inputs=())
    assert fixture.report(SECOND, 100, last_tick_ns=SECOND)[1].level == OK
    rate = fixture.report(2 * SECOND, 150, last_tick_ns=2 * SECOND)[1]  # 50 in the period
    assert (rate.level, rate.message) == (WARN, 'tick rate too low: 50.0 Hz of 100 Hz')
    rate = fixture.report(3 * SECOND, 150, last_tick_ns=2 * SECOND)[1]
    assert (rate.level, rate.message) == (ERROR, 'no ticks in the last report period')
