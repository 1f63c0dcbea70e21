"""
A sampled-data node's ``/diagnostics`` report: one report period's bookkeeping and statuses.

:class:`StatusReporter` owns everything a report counts over its period: the window of
ticks the tick-rate check divides by, the input samples received and rejected since the
last report, the ticks that failed, and a snapshot of the node's own cumulative counters
(``SampledNode.counters``), so that the node's ``faults()`` can ask for the counts since
the last report (:meth:`StatusReporter.since_report`) without resetting anything. It builds
the node's two statuses (its task and ``tick rate``, see :mod:`.diagnostics`), logs each
fault once when it starts and once when it ends (:class:`~.diagnostics.Episodes`), and
takes its snapshot only once the report has been published (:meth:`StatusReporter.published`):
a report that was built but not sent loses no count, the next one carries it.

It needs no node: the node hands it its inputs, a logger, how to find an input's publishers
and its ``faults``/``counters`` methods, and at each report the time and the shell's counts
(:class:`ShellCounts`).

The tick rate is judged over at least :data:`RATE_WINDOW_PERIODS` periods, back over as
many earlier reports as that takes (a count of ticks in a window is one off either way, so
over fewer periods than ``1/RATE_TOLERANCE`` an exact rate looks wrong: a 2 Hz node with
one-second reports counted 1, 2 or 3 ticks and flapped between WARNs), and a report period
without a tick is an ERROR unless the node's last tick is less than
:data:`LIVE_PERIODS` periods old (a node ticking slower than it reports).
"""

from collections import deque
from numbers import Integral
from typing import Any, Callable, Mapping, NamedTuple, Optional, Sequence

from direct_str_ros.core.sample_period import seconds
from direct_str_ros.nodes.diagnostics import (
    Episodes, ERROR, OK, RATE_TOLERANCE, Report, tick_rate_report, WARN, worst)
from direct_str_ros.nodes.sampled_input import SampledInput

#: what a node's ``faults()`` returns: ``({fault key: (level, message)}, [(key, value)])``
Faults = tuple[dict[str, tuple[int, str]], list[tuple[str, str]]]
#: The fewest periods the tick rate is judged over: one tick off in 20 is 5%, within the 10%.
RATE_WINDOW_PERIODS = 20
#: How many earlier reports the window may reach back over (a slower node is judged over
#: what they span, its liveness alone while that is under :data:`RATE_WINDOW_PERIODS`).
MAX_RATE_REPORTS = 1000
#: A report period without a tick is fine while the last tick is younger than this many
#: periods (one, and the lateness a tick may have).
LIVE_PERIODS = 2.0


class ShellCounts(NamedTuple):
    """What the node's shell has counted, read at each report."""

    #: the node clock time of the node's start (moved when the clock jumps), nanoseconds
    start_ns: int
    #: the ticks run since the start
    ticks: int
    #: the nominal tick rate in force, Hz
    rate_hz: float
    #: lockstep ticks armed while the previous one still waited for inputs
    lockstep_overruns: int
    #: ticks ignored for not being later than the previous one (a simulated-time timer of
    #: rclpy's EventsExecutor ran twice)
    duplicate_timer_events: int
    #: clock jumps seen
    clock_jumps: int
    #: lockstep: times on /clock that were not the next tick's (they ran no tick)
    foreign_times: int
    #: lockstep: the last of them and the tick then due, nanoseconds
    last_foreign: tuple[int, int]
    #: /clock messages rclpy could not read (a negative time), dropped; and the last one
    unreadable_clock: int = 0
    last_unreadable: str = ''
    #: the node clock time of the last tick, nanoseconds (None: none yet, or not known)
    last_tick_ns: Optional[int] = None


class _Snapshot(NamedTuple):
    """The counts a report saw: the baseline of the next one once it is published."""

    window_start_ns: int
    window_ticks: int
    received: tuple[int, ...]
    rejected: int
    failures: int
    counters: Mapping[str, int]


def count_since(counts: Mapping[str, int], reported: Mapping[str, int], name: str) -> int:
    """
    Return how much the counter ``name`` grew from ``reported`` to ``counts``.

    :param counts: the counters now
    :param reported: the counters at the last report (a counter missing there was 0)
    :param name: the counter
    :return: the growth; the count itself if it went down (the node reset it)
    :raises KeyError: if ``counts`` has no such counter
    """
    if name not in counts:
        raise KeyError(f'since_report({name!r}): the node has no such counter; its '
                       f'counters() are {sorted(counts)}')
    current, before = counts[name], reported.get(name, 0)
    return current - before if current >= before else current


class StatusReporter:
    """
    Builds a node's reports, one report period after the other.

    :param task: the node's task, its status ``<node>: <task>``
    :param ok_message: the task status's message when there is no fault
    :param inputs: the node's inputs, in the order their key-values are reported
    :param lockstep: whether the node runs in lockstep (more than one publisher is an ERROR)
    :param realtime: the real-time settings in force, for the ``realtime`` key (empty: off)
    :param logger: the node's logger (each fault logged when it starts and ends)
    :param publishers: the publishers on an input, by the input's name (each with
        ``node_namespace`` and ``node_name``, as rclpy's ``get_publishers_info_by_topic``)
    :param faults: the node's own faults and key-values (called once per report)
    :param counters: the node's cumulative counts by name (called once per report)
    :param start_ns: the node clock time the first report period begins at, nanoseconds
    :param publisher_count: the number of publishers on an input, by the input's name, as
        rclpy's ``count_publishers`` (a tenth of the cost of listing them): ``publishers``
        is then asked only when there is more than one, for their names (None: the length
        of ``publishers``)
    """

    def __init__(self, task: str, ok_message: str, inputs: Sequence[SampledInput],
                 lockstep: bool, realtime: Sequence[str], logger: Any,
                 publishers: Callable[[str], Sequence[Any]], faults: Callable[[], Faults],
                 counters: Callable[[], Mapping[str, int]], start_ns: int,
                 publisher_count: Optional[Callable[[str], int]] = None) -> None:
        self._task = task
        self._ok_message = ok_message
        self._inputs = tuple(inputs)
        self._lockstep = lockstep
        self._realtime = ', '.join(realtime) or 'off'
        self._publishers = publishers
        self._publisher_count = publisher_count or (lambda name: len(publishers(name)))
        self._faults = faults
        self._counters = counters
        self._episodes = Episodes(logger)
        self._reported = _Snapshot(start_ns, 0, (0,) * len(self._inputs), 0, 0, {})
        #: ``(time, ticks)`` of the published reports, newest last: the rate's window
        self._history: deque[tuple[int, int]] = deque([(start_ns, 0)], maxlen=MAX_RATE_REPORTS)
        self._pending: Optional[_Snapshot] = None
        #: the counters as this report reads them, while :meth:`report` calls ``faults``
        self._reading: Optional[Mapping[str, int]] = None
        self._failures = 0
        self._failure: Optional[str] = None

    def tick_failed(self, description: str) -> None:
        """
        Count a tick that failed; the next report says how many and the last one's error.

        :param description: the error, e.g. ``'ValueError: ...'``
        """
        self._failures += 1
        self._failure = description

    def restart_window(self, now_ns: int, ticks: int) -> None:
        """
        Begin the tick-rate window anew: the node clock jumped, the old window means nothing.

        :param now_ns: the node clock time after the jump, nanoseconds
        :param ticks: the ticks run so far
        """
        self._reported = self._reported._replace(window_start_ns=now_ns, window_ticks=ticks)
        self._history.clear()  # (the earlier reports' times are of the clock before the jump)
        self._history.append((now_ns, ticks))
        if self._pending is not None:  # (built, not yet published: it gets the new window)
            self._pending = self._pending._replace(window_start_ns=now_ns, window_ticks=ticks)

    def since_report(self, name: str) -> int:
        """
        Return how much a counter of the node grew since the last published report.

        While :meth:`report` builds a report it is the growth up to that report (the value
        the report publishes); otherwise up to now. A counter that went down (the node reset
        it) counts from zero.

        :param name: a key of the node's ``counters()``
        :return: the count since the last report
        :raises KeyError: if the node counts no such thing
        """
        counts = self._counters() if self._reading is None else self._reading
        return count_since(counts, self._reported.counters, name)

    def report(self, now_ns: int, shell: ShellCounts) -> list[Report]:
        """
        Build this report period's statuses: the node's task, then ``tick rate``.

        Nothing is reset: :meth:`published` makes this report the baseline of the next.

        :param now_ns: the node clock time, nanoseconds
        :param shell: the shell's counts now
        :return: the reports
        :raises ValueError: if ``counters()`` gives a count that is not an integer >= 0
        """
        reported = self._reported
        window = seconds(now_ns - reported.window_start_ns)
        rate_hz = shell.rate_hz
        ticks = shell.ticks - reported.window_ticks
        rate = self._rate_report(now_ns, shell, ticks, window)
        counts = dict(self._counters())
        for name, count in counts.items():
            if not isinstance(count, Integral) or isinstance(count, bool) or count < 0:
                raise ValueError(f'counters()[{name!r}] = {count!r} is invalid: a count must '
                                 'be an integer >= 0')
        self._reading = counts
        try:
            causes, values = self._faults()
        finally:
            self._reading = None
        causes = dict(causes)
        rejected = sum(sampled_input.rejected for sampled_input in self._inputs)
        if rejected > reported.rejected:
            causes['rejected'] = (WARN, f'discarded {rejected - reported.rejected} '
                                  'non-finite input samples since the last report')
        if shell.lockstep_overruns:
            causes['overruns'] = (ERROR, f'{shell.lockstep_overruns} lockstep overruns: a '
                                  'tick was armed while the previous one still waited for '
                                  'inputs')
        if shell.foreign_times:
            foreign_ns, due_ns = shell.last_foreign
            causes['foreign'] = (
                ERROR, f'{shell.foreign_times} '
                f"{'times on /clock were' if shell.foreign_times > 1 else 'time on /clock was'}"
                ' not the next lockstep tick '
                f'(the last t = {seconds(foreign_ns):.9g} s, when t = {seconds(due_ns):.9g} s '
                'was due): no tick ran at them; only the lockstep_clock may publish /clock, to '
                'nodes that were there at the start of its run')
        if shell.unreadable_clock:
            causes['unreadable_clock'] = (
                ERROR, f'{shell.unreadable_clock} /clock '
                f"{'messages' if shell.unreadable_clock > 1 else 'message'} rclpy cannot read "
                f'dropped (the last: {shell.last_unreadable}): another publisher of /clock')
        if now_ns < shell.start_ns:
            wait = seconds(shell.start_ns - now_ns)
            causes['start'] = (OK, f'waiting for start_time, {wait:.1f} s from now')
            rate = Report('tick rate', OK, 'not started yet (start_time)', rate.values)
        failures = self._failures
        if failures > reported.failures:
            causes['failed'] = (ERROR, f'{failures - reported.failures} ticks failed since '
                                f'the last report, the last with {self._failure}')
        now = seconds(now_ns)
        pairs = [
            ('ticks', str(shell.ticks)),
            ('lockstep', str(self._lockstep).lower()),
            ('lockstep_overruns', str(shell.lockstep_overruns)),
            ('duplicate_timer_events', str(shell.duplicate_timer_events)),
            ('clock_jumps', str(shell.clock_jumps)),
            ('foreign_times', str(shell.foreign_times)),
            ('unreadable_clock_messages', str(shell.unreadable_clock)),
            ('realtime', self._realtime),
        ]
        received = []
        for sampled_input, before in zip(self._inputs, reported.received):
            received.append(sampled_input.received)
            arrived = sampled_input.received - before
            input_rate = arrived / window if window > 0.0 else 0.0
            name = sampled_input.name
            count = self._publisher_count(name)
            if count > 1:  # their names; the list decides (one may have left since the count)
                publishers = self._publishers(name)
                count = len(publishers)
                if count > 1:
                    nodes = ', '.join(sorted(f'{p.node_namespace.rstrip("/")}/{p.node_name}'
                                             for p in publishers))
                    given_by = sampled_input.given_by
                    causes[f'publishers.{name}'] = (
                        ERROR if self._lockstep else WARN,
                        f"{count} publishers on '{name}' ({nodes}): samples of different "
                        'sources are mixed' if given_by is None else
                        f"{count} publishers on '{name}' ({nodes}): only {given_by}'s "
                        "samples are read, by call in this process; the others' are not")
            if ticks > 0 and input_rate > rate_hz * (1.0 + RATE_TOLERANCE) and \
                    arrived > ticks + 1:
                causes[f'rate.{name}'] = (
                    WARN, f"'{name}' arrives at {input_rate:.0f} Hz, faster than the node "
                    f'ticks ({rate_hz:g} Hz): samples are being overwritten')
            pairs += [
                (f'{name}.received', str(sampled_input.received)),
                (f'{name}.rejected', str(sampled_input.rejected)),
                (f'{name}.age_s', f'{sampled_input.age(now):.6f}'),
                (f'{name}.rate_hz', f'{input_rate:.1f}'),
                (f'{name}.publishers', str(count)),
            ]
        self._episodes.update(causes)
        level, message = worst(list(causes.values()), self._ok_message)
        self._pending = _Snapshot(now_ns, shell.ticks, tuple(received), rejected, failures,
                                  counts)
        return [Report(self._task, level, message, pairs + list(values)), rate]

    def _rate_report(self, now_ns: int, shell: ShellCounts, ticks: int,
                     window: float) -> Report:
        """
        Judge the tick rate over at least :data:`RATE_WINDOW_PERIODS` periods.

        :param now_ns: the node clock time
        :param shell: the shell's counts
        :param ticks: the ticks of this report period
        :param window: this report period's length, node seconds
        :return: the ``tick rate`` report
        """
        rate_hz = shell.rate_hz
        period = 1.0 / rate_hz
        if ticks == 0:  # none in this period: fine only while the last tick is young
            age = None if shell.last_tick_ns is None else seconds(now_ns - shell.last_tick_ns)
            if window <= 0.0 or age is None or not 0.0 <= age < LIVE_PERIODS * period:
                return tick_rate_report(0, window, rate_hz)
        start_ns, start_ticks = self._history[-1]
        for start_ns, start_ticks in reversed(self._history):  # back far enough
            if seconds(now_ns - start_ns) >= RATE_WINDOW_PERIODS * period:
                break
        span = seconds(now_ns - start_ns)
        if span <= 0.0:  # (the clock went back past every report: this period only)
            return tick_rate_report(ticks, window, rate_hz)
        report = tick_rate_report(shell.ticks - start_ticks, span, rate_hz)
        if span < RATE_WINDOW_PERIODS * period and report.level != OK:
            # too few periods yet to tell a rate within the tolerance: it ticks, that is all
            return Report('tick rate', OK, f'ticking: {shell.ticks - start_ticks} ticks in '
                          f'{span:g} s, too few periods to judge the rate (it is judged over '
                          f'{RATE_WINDOW_PERIODS})', report.values)
        return report

    def published(self) -> None:
        """Make the report just built the baseline: the next one counts from it."""
        if self._pending is not None:
            self._history.append((self._pending.window_start_ns, self._pending.window_ticks))
            self._reported, self._pending = self._pending, None
            if self._failures == self._reported.failures:
                self._failure = None
