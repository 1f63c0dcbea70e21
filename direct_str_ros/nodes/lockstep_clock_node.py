"""
The ``lockstep_clock`` node: drives ``/clock`` one sample at a time for lockstep runs.

It publishes ``t_k = k * period`` on ``/clock`` and advances to ``t_(k+1)`` only once every
topic in ``sync_topics`` has delivered its ``k``-th sample, so each node runs every tick
exactly once and a run goes as fast as the machine allows. The nodes it drives run with
``use_sim_time:=true`` and ``lockstep:=true``; the clock itself runs on wall time and, while
no tick completes, re-publishes the current time every ``retry_period`` wall seconds (a node
that matched ``/clock`` late, or a best-effort ``/clock`` sample that was dropped, then still
gets it; re-publishing the same time runs no tick twice).

Nothing wrong goes unseen: samples carry no stamp, so a second publisher on a sync topic
would desynchronize the run; the clock stops with an error naming the topic and the
publishers. It also listens on ``/clock``: a time it did not publish there (another node
publishing ``/clock``, which every node would follow) stops the run at once, naming the other
publishers of ``/clock`` (one that publishes nothing is only logged). While it waits it logs,
every ``report_period`` wall seconds, which topics it waits for and who publishes them, and
reports on ``/diagnostics`` (wall-clock timed); after ``stall_timeout`` wall seconds without a
tick it gives up (the executable exits with 1). With ``results_file`` it writes the run as
``run_scenario``'s results.csv, byte for byte (with ``results_law: direct_str`` the
self-tuner's columns, named by its estimate's layout); a run that failed keeps the rows
computed so far as ``results_file`` + ``.partial`` (and says so), and a results file that
cannot be written (a full disk) stops the run, is removed, and makes the executable exit
with 3. With ``timing_log`` it keeps its per-tick timings for the benchmark.
"""

from collections import deque
from pathlib import Path
import sys
import time
from time import monotonic_ns
import traceback
from typing import Any, Callable, Collection, Optional, Sequence

from direct_str_ros.core.control_law import LAWS
from direct_str_ros.core.sample_period import (
    MAX_DURATION, MAX_RATE_HZ, MIN_RATE_HZ, period_ns, seconds, tick_count)
from direct_str_ros.core.validation import ParameterError, require_finite, require_positive
from direct_str_ros.nodes.diagnostics import (
    DiagnosticsPublisher, ERROR, OK, Report, WARN)
from direct_str_ros.nodes.estimate_message import estimate_names
from direct_str_ros.nodes.executors import publish, run_node, subscribed
from direct_str_ros.nodes.failed_construction import destroyed_on_failure
from direct_str_ros.nodes.parameter_schema import load_schema
from direct_str_ros.nodes.qos import LOCKSTEP_QOS, OVERRIDES
from direct_str_ros.nodes.tick_log import DIAGNOSTICS, GATE, PUBLISH, RECEIVE, TickLog, UPDATE
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray


#: ``on_sample(topic, index, value)``: the ``index``-th sample (from 0) arrived on ``topic``.
SampleCallback = Callable[[str, int, float], None]

#: Exit code of the executable when the run failed (stalled, or a second publisher).
FAILED = 1
#: Exit code of the executable when ``results_file`` could not be written (a full disk).
WRITE_FAILED = 3
#: Wall seconds a foreign time on /clock may wait for its publisher to appear in the ROS
#: graph (discovery is asynchronous) before the run stops without the name (a node's name
#: took more than 2 s to follow its publisher on the CI machine under load).
NAMING_GRACE = 5.0
#: What rmw calls a node whose name discovery has not delivered yet.
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'
#: How the clock listens on /clock: best effort matches every publisher.
WATCH_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
#: The longest ``stall_timeout`` accepted, wall seconds.
MAX_STALL_TIMEOUT = 3600.0
#: The most ticks whose times one task gives the nodes of the process (each completed by
#: the ticks of the time before, inside the task) before the executor's other work runs.
TICKS_PER_TASK = 10
#: The shortest ``retry_period`` accepted, wall seconds.
MIN_RETRY_PERIOD = 0.001
#: The clock's parameters (``nodes/schema/lockstep_clock.yaml``).
SCHEMA = load_schema('lockstep_clock', {
    'MAX_RATE_HZ': MAX_RATE_HZ, 'MIN_RATE_HZ': MIN_RATE_HZ, 'MAX_DURATION': MAX_DURATION,
    'MAX_STALL_TIMEOUT': MAX_STALL_TIMEOUT, 'MIN_RETRY_PERIOD': MIN_RETRY_PERIOD,
    'LAWS': ', '.join(LAWS)})
#: The data topics of the four nodes; a lockstep run waits for each of them every tick (the
#: default of ``sync_topics``).
DEFAULT_SYNC_TOPICS = SCHEMA['sync_topics'].default


def named_publishers(publishers: Sequence[str], detected: float) -> Optional[list[str]]:
    """
    Return publishers' names to report, or None while discovery may still name one.

    DDS can announce a publisher before its participant's node names arrive: rmw then calls
    it _NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_, which names nobody. A run held for a
    fault waits up to :data:`NAMING_GRACE` for the names; one still unknown then is said so.

    :param publishers: fully qualified node names from the graph
    :param detected: monotonic seconds when the fault was seen
    :return: the names, or None to wait
    """
    if any(UNKNOWN_NODE in name for name in publishers) and \
            time.monotonic() - detected < NAMING_GRACE:
        return None
    return ['a publisher whose node name discovery has not delivered'
            if UNKNOWN_NODE in name else name for name in publishers]


def last_tick(duration: float, rate_hz: float) -> Optional[int]:
    """
    Return the tick a run of ``duration`` seconds ends at (the clock's ``duration``'s rule).

    :param duration: simulated seconds, >= 0 (0: no end)
    :param rate_hz: the sample rate
    :return: the tick count, None for no end
    :raises ParameterError: for a duration that is negative, not finite or too long, or a bad
        rate
    """
    duration = require_finite('duration', duration)
    if duration < 0.0:
        raise ParameterError('duration', duration, 'must be >= 0 (0 = no end)')
    period_ns(rate_hz)  # the rate's rule, for no end too
    return tick_count(duration, rate_hz) if duration > 0.0 else None


class LockstepClock(Node):
    """
    Publishes simulated time one tick at a time, gated on the nodes' outputs.

    A program that runs the clock and the nodes in one process (``run_scenario``) names the
    topics its nodes publish in ``local_topics``: the clock counts those sync topics' samples
    from :meth:`feed`, which the program has each node call as it publishes one
    (:meth:`SampledNode.feed_output`), instead of subscribing to them; the nodes' own gates
    still wait for their inputs' deliveries, so a run is the same, sample for sample, with
    a delivery per sample fewer. A second publisher on a fed topic is found in the graph,
    as on any sync topic.

    :param on_sample: called with every sample received on a sync topic, in arrival order
    :param local_topics: fully qualified topics published in this process whose samples
        come from :meth:`feed` (a sync topic not among them is subscribed to)
    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    @destroyed_on_failure
    def __init__(self, on_sample: Optional[SampleCallback] = None,
                 local_topics: Collection[str] = (), **kwargs: Any) -> None:
        super().__init__('lockstep_clock', **kwargs)
        SCHEMA.declare(self)
        self._tick_log: Optional[TickLog] = None
        self._settings()
        self._on_sample = on_sample
        self._tick = 0
        self._progressed = False
        self._last_progress = time.monotonic()
        self._last_report = self._last_progress
        self.finished = False
        #: why the run failed (stalled, a second publisher), None while it has not
        self.failure: Optional[str] = None
        #: why ``results_file`` could not be written, None while it could
        self.write_error: Optional[OSError] = None
        #: (monotonic seconds, nanoseconds) of a time on /clock the clock did not publish
        self._intrusion: Optional[tuple[float, int]] = None
        #: (monotonic seconds, topic, its publishers) of a second publisher on a sync topic
        self._second_source: Optional[tuple[float, str, list[str]]] = None
        self._sent: deque[int] = deque(maxlen=10000)  # published, not yet heard back
        self._clock_others: list[str] = []
        self._checkpoint: Optional[tuple[int, Future]] = None
        #: monotonic seconds when every node had published tick 1, and when the run ended
        self.first_tick_done: Optional[float] = None
        self.finished_at: Optional[float] = None
        self._clock_pub = self.create_publisher(Clock, '/clock', 10)
        self._clock_count = self._clock_pub.handle.get_subscription_count  # (see subscribed)
        self._message = Clock()
        #: (node name, callable) of each node in the process given its time by
        #: :meth:`deliver_time`
        self._local_clocks: list[tuple[str, Callable[[Time], None]]] = []
        self._delivering = self._deliver_again = False  # (in _deliver_time; a time came)
        self.create_subscription(Clock, '/clock', self._watch_clock, WATCH_QOS)
        if self._tick_log is not None:
            self._tick_log.time_clock(self)  # the /clock watch: clock handling
        #: the sync topics fed in this process (:meth:`feed`), each with its callable
        self._feeds: dict[str, Callable[[Any], None]] = {}
        local = frozenset(local_topics)
        for topic in self._counts:
            if self.resolve_topic_name(topic) in local:
                self._feeds[topic] = self._fed(topic)
                continue
            # a self-tuner's estimate comes as one array per tick on its parameters topic
            kind = Float64MultiArray if topic.rsplit('/', 1)[-1] == 'parameters' else Float64
            self.create_subscription(kind, topic, self._receiver(topic), LOCKSTEP_QOS,
                                     qos_overriding_options=OVERRIDES)
        self._diagnostics = DiagnosticsPublisher(self)
        self._diagnostics_pub = self._diagnostics.publisher
        self._started = time.monotonic()
        retry, report = self._retry, self._publish_diagnostics
        if self._tick_log is not None:  # the watchdog and the report: diagnostics
            retry, report = (self._tick_log.timed(timer, DIAGNOSTICS) for timer in (retry, report))
        self.create_timer(self._retry_period, retry)
        self.create_timer(1.0, report)
        self.add_on_set_parameters_callback(self._refuse_changes)

    def _settings(self) -> None:
        get = self.get_parameter
        rate = get('rate_hz').value
        self._period_ns = period_ns(rate)
        topics = list(get('sync_topics').value)
        if not topics or any(not topic for topic in topics):
            raise ParameterError('sync_topics', topics, 'must list at least one topic name')
        if len(set(topics)) != len(topics):
            raise ParameterError('sync_topics', topics, 'must not list a topic twice')
        self._last_tick = last_tick(get('duration').value, rate)
        self._stall_timeout = require_positive('stall_timeout', get('stall_timeout').value)
        if self._stall_timeout > MAX_STALL_TIMEOUT:
            raise ParameterError('stall_timeout', self._stall_timeout,
                                 f'must be <= {MAX_STALL_TIMEOUT:g} s (a longer one all but '
                                 'switches off the detection of a stalled run)')
        self._retry_period = require_positive('retry_period', get('retry_period').value)
        if self._retry_period < MIN_RETRY_PERIOD:  # (each retry asks the ROS graph)
            raise ParameterError('retry_period', self._retry_period,
                                 f'must be >= {MIN_RETRY_PERIOD:g} s (each retry queries the '
                                 'ROS graph: a shorter period is a busy loop)')
        if self._retry_period > self._stall_timeout:
            raise ParameterError('retry_period', self._retry_period,
                                 f'must be <= stall_timeout ({self._stall_timeout:g} s)')
        self._report_period = require_positive('report_period', get('report_period').value)
        if get('use_sim_time').value:
            raise ParameterError(
                'use_sim_time', True, 'must be false: the lockstep clock defines simulated time')
        law = get('results_law').value
        if law not in LAWS:
            raise ParameterError('results_law', law, f'must be one of {list(LAWS)}')
        self._results = self._rows = None
        self._results_path = path = get('results_file').value
        #: a self-tuner's samples that came before its first estimate (which names columns)
        self._early: Optional[list[tuple[str, int, Any]]] = None
        timing_log = get('timing_log').value
        if timing_log and not Path(timing_log).parent.is_dir():
            raise ParameterError('timing_log', timing_log, 'its directory must exist')
        if path:  # (the last check: nothing after it may leave the file open)
            from direct_str_ros.offline.results_file import (
                law_row_topics, PARAMETERS_TOPIC, ResultsStream)
            try:
                # (opened now: a file that cannot be written is refused before the run)
                self._results = ResultsStream(path, rms_from=0.0)
            except OSError as error:
                raise ParameterError('results_file', path, f'cannot be written: '
                                     f'{error.strerror}') from None
            row = law_row_topics(law)
            if PARAMETERS_TOPIC in row:
                self._early = []  # the columns follow the estimate's layout
            else:
                self._start_rows(self._results.columns)
            topics += [topic for topic in row if topic not in topics]
        self._counts = dict.fromkeys(topics, 0)
        #: sync topics that have not delivered the current tick's sample (none at tick 0)
        self._behind = 0
        if timing_log:
            self._tick_log = TickLog((), output='/clock')

    @property
    def tick(self) -> int:
        """Return the index of the tick whose time was last published (0 before the start)."""
        return self._tick

    @property
    def time(self) -> float:
        """Return the simulated time last published, seconds."""
        return seconds(self._tick * self._period_ns)

    @property
    def last_tick(self) -> Optional[int]:
        """Return the tick at which the run ends, None for no end."""
        return self._last_tick

    @property
    def done(self) -> bool:
        """Return True once the run is over: finished, or failed."""
        return self.finished or self.failure is not None

    def checkpoint(self, tick: int) -> Future:
        """
        Return a future completed once tick ``tick`` has been published, or the run is over.

        An executor's ``spin_until_future_complete`` on it returns there even while the run
        keeps it busy (EventsExecutor honours its timeout only when idle).

        :param tick: the tick to wait for
        :return: the future, completed with the tick reached
        """
        future = Future()
        if self._tick >= tick or self.done:
            future.set_result(self._tick)
        else:
            self._checkpoint = (tick, future)
        return future

    def progress_future(self) -> Future:
        """
        Return a future completed after about half a second of simulated time, or the end.

        :return: the future
        """
        return self.checkpoint(self._tick + max(1, round(0.5e9 / self._period_ns)))

    @property
    def fed_topics(self) -> list[str]:
        """Return the sync topics whose samples come from :meth:`feed`, not a subscription."""
        return list(self._feeds)

    def feed(self, topic: str) -> Callable[[Any], None]:
        """
        Return what takes the samples of a fed sync topic: call it with each sample's message.

        :param topic: one of :attr:`fed_topics`, as the clock names it (relative)
        :return: the callable, as a subscription's callback would be
        :raises KeyError: if the topic is not fed
        """
        try:
            return self._feeds[topic]
        except KeyError:
            raise KeyError(f'{topic!r}: not a fed sync topic of the lockstep clock (fed: '
                           f'{self.fed_topics}; the others are subscribed to)') from None

    def deliver_time(self, node: str, receive: Callable[[Time], None]) -> None:
        """
        Give each time to a node in this process by a call instead of a ``/clock`` message.

        ``receive`` sets the node's clocks as its ``/clock`` subscription did
        (:meth:`SampledNode.clock_locally`). It is called with every time the clock
        publishes (one ``Time`` of ROS time, made once for all the nodes), from a task of the
        clock's executor (``create_task``), never from inside the node's tick that completed
        the last one: a time whose tick completes during the task is given once every node
        has been given the time before, so the stack stays flat, and after
        :data:`TICKS_PER_TASK` times the next is left to a new task, so that the executor's
        other work (services, timers, an observer's messages) takes its turn. A time
        published while the clock is in no executor is given by the retry once it spins.
        Once a node is given its time so, ``/clock`` is published only while a subscription
        other than the clock's own watch (for intruders) matches it: an observer, a bag, a
        node in another process. An error raised in ``receive`` stops the run (logged with
        its traceback), naming the node.

        :param node: the node's name, for errors
        :param receive: called with each time
        """
        if self._tick_log is not None:  # the node's ticks, run inside: in its own log
            receive = self._tick_log.foreign(receive)
        self._local_clocks.append((node, receive))

    def waiting_for(self) -> list[str]:
        """
        Return the sync topics that have not delivered the current tick yet.

        :return: topic names
        """
        return [topic for topic, count in self._counts.items() if count < self._tick]

    def publishers_of(self, topic: str) -> list[str]:
        """
        Return the nodes publishing on a topic (graph API).

        :param topic: the topic, relative to the clock's namespace
        :return: fully qualified node names
        """
        infos = self.get_publishers_info_by_topic(self.resolve_topic_name(topic))
        return sorted(f"{info.node_namespace.rstrip('/')}/{info.node_name}" for info in infos)

    def waiting_text(self) -> str:
        """
        Describe what the run waits for: each missing topic and who publishes it.

        :return: the description
        """
        parts = []
        for topic in self.waiting_for():
            publishers = self.publishers_of(topic)
            parts.append(f"'{topic}' (published by {', '.join(publishers)})" if publishers
                         else f"'{topic}' (no publisher: is its node running?)")
        return ', '.join(parts) or 'nothing'

    def clock_publishers(self) -> list[str]:
        """
        Return the nodes other than this clock that publish on /clock (graph API).

        :return: fully qualified node names
        """
        publishers = self.publishers_of('/clock')
        own = f"{self.get_namespace().rstrip('/')}/{self.get_name()}"
        if own in publishers:
            publishers.remove(own)
        return publishers

    def abort(self, reason: str) -> None:
        """
        Stop the run at once, as failed (for a tool that runs the clock in its process).

        Nothing is logged: the caller reports ``reason``.

        :param reason: why, for :attr:`failure`
        """
        if not self.done:
            self._fail(f'lockstep run stopped at t = {self.time:g} s: {reason}', log=False)

    def finish_results(self) -> None:
        """
        Close the results file: renamed into place if the run finished; kept as partial.

        A run that failed keeps its rows as ``results_file`` + ``.partial`` (logged); one
        that did neither (shut down) removes the file.
        """
        results, self._results = self._results, None
        if results is None:
            return
        if self._early is not None:  # no estimate came, so no row: nothing to keep
            from direct_str_ros.offline.results_file import PARAMETERS_TOPIC
            results.discard()
            self.get_logger().warning(f'no estimate arrived on {PARAMETERS_TOPIC}: no row, '
                                      f'{results.path} not written')
            return
        try:
            if self.finished:
                results.finish()
                self.get_logger().info(f'wrote {results.path}')
            elif self.failure is not None:
                partial = results.keep_partial()
                self.get_logger().warning(
                    f'kept the rows computed so far in {partial} ({results.rows} rows): a '
                    'partial run, not a result')
            else:
                results.discard()
        except OSError as error:
            self._write_failed(error)

    def destroy_node(self) -> None:
        """Close the results file, write the timing log if one is kept, destroy the node."""
        try:
            self.finish_results()
            if self._tick_log is not None:
                log, self._tick_log = self._tick_log, None
                log.save_from(self, Path(self.get_parameter('timing_log').value),
                              rate_hz=1e9 / self._period_ns)
        finally:  # whatever failed above, the node (and so its participant) goes
            super().destroy_node()

    def _receiver(self, topic: str, delivered: bool = True) -> Callable[[Any], None]:
        def receive(message: Any) -> None:
            log = self._tick_log
            if log is not None:
                started, accounted = monotonic_ns(), log.accounted_ns
                log.deliveries += delivered  # (a fed sample is no delivery)
            index = self._counts[topic]
            self._counts[topic] = index + 1
            if index + 1 == self._tick:  # it had not delivered this tick's sample: now it has
                self._behind -= 1
            data = message.data if isinstance(message, Float64) else tuple(message.data)
            if log is not None:
                recording = monotonic_ns()
            if self._on_sample is not None:
                self._on_sample(topic, index, data)
            if self._results is not None:
                try:
                    self._offer(topic, index, data, message)
                except OSError as error:  # a full disk: the file is already removed
                    self._results = None
                    self._write_failed(error)
                    return
            if log is not None:
                log.add(UPDATE, monotonic_ns() - recording)
            if not self._behind:  # (else no tick can complete: nothing to decide)
                self._advance()
            if log is not None:
                log.close(RECEIVE, started, accounted)
        return receive

    def _fed(self, topic: str) -> Callable[[Any], None]:
        """Return the feed of a sync topic: what fails in it stops the run, not the node."""
        return self.stopping_on_error(self._receiver(topic, delivered=False),
                                      f"the sample of '{topic}' could not be taken")

    def stopping_on_error(self, function: Callable[[Any], None],
                          what: str) -> Callable[[Any], None]:
        """
        Return ``function``, which another node calls, guarded: what it raises stops the run.

        What a feed or a sample handed to a node raises would otherwise land in the tick of
        the node that published it, count as that node's failed tick (its safe outputs one
        sample too many) and leave the run out of step: the run stops instead, the error
        and its traceback logged. Nothing is stopped for an error under a shut-down context
        (Ctrl-C: the publisher's calls fail then).

        :param function: the callable, of one argument
        :param what: what failed, for the failure (``the sample of 'y' could not be taken``)
        :return: the guarded callable
        """
        def guarded(argument: Any) -> None:
            try:
                function(argument)
            except Exception as error:  # noqa: B902 (see above)
                self._stop_for(what, error)
        return guarded

    def _stop_for(self, what: str, error: Exception) -> None:
        """Stop the run for ``error`` in ``what`` (logged with its traceback), unless shut down."""
        if not self.done and self.context.ok():
            self._fail(f'lockstep run stopped at t = {self.time:g} s: {what}: '
                       f'{type(error).__name__}: {error}')
            self.get_logger().error(''.join(traceback.format_exception(error)))

    def _start_rows(self, columns: Sequence[str]) -> None:
        from direct_str_ros.offline.results_file import RowAssembler
        self._rows = RowAssembler(self._period_ns, self._results.add, columns)

    def _offer(self, topic: str, index: int, data: Any, message: Any) -> None:
        """Give a sample to the rows; a self-tuner's wait for its estimate's names."""
        if self._rows is None:
            from direct_str_ros.offline.results_file import PARAMETERS_TOPIC, ResultsStream
            self._early.append((topic, index, data))
            if topic != PARAMETERS_TOPIC:
                return
            from direct_str_ros.offline.sampled_loop import BASE_COLUMNS
            try:
                names = estimate_names(message)
            except ValueError as error:
                self._results.discard()
                self._results = self._early = None
                self._fail(f'lockstep run stopped at t = {self.time:g} s: {topic}: {error}; '
                           'no results file written')
                return
            self._results.discard()  # reopened with the columns the estimate names
            self._results = ResultsStream(self._results_path, rms_from=0.0,
                                          columns=(*BASE_COLUMNS, *names))
            self._start_rows(self._results.columns)
            early, self._early = self._early, None
            for sample in early:
                self._rows.offer(*sample)
            return
        self._rows.offer(topic, index, data)

    def _write_failed(self, error: OSError) -> None:
        self.write_error = error
        reason = f'cannot write the results: {error}; removed it'
        if self.failure is None:
            self._fail(f'lockstep run stopped at t = {self.time:g} s: {reason}')
        else:
            self.get_logger().error(reason)

    def _watch_clock(self, message: Clock) -> None:
        stamp = message.clock
        now_ns = stamp.sec * 10**9 + stamp.nanosec
        sent = self._sent
        if now_ns in sent:  # one of ours (those before it were lost: best effort)
            while sent.popleft() != now_ns:
                pass
        elif self._intrusion is None and not self.done:
            self._intrusion = (time.monotonic(), now_ns)
            self._stop_intrusion()

    def _stop_intrusion(self) -> None:
        """Stop the intruded run once the graph names the other publishers (or after grace)."""
        detected, now_ns = self._intrusion
        names = named_publishers(self.clock_publishers(), detected)
        if names is None:
            return
        listed = ', '.join(names) or 'no other publisher in the ROS graph'
        self._fail(f'lockstep run stopped at t = {self.time:g} s: /clock carried t = '
                   f'{seconds(now_ns):g} s, a time the lockstep clock did not publish; other '
                   f'publishers on /clock: {listed}. Only the lockstep clock may publish /clock '
                   'in a lockstep run: every node follows it')

    def _stop_second_source(self) -> None:
        """Stop the run with a second publisher on a sync topic, once the graph names both."""
        detected, topic, seen = self._second_source
        publishers = self.publishers_of(topic)
        if len(publishers) < len(seen):  # one left meanwhile: those that were there
            publishers = seen
        self._second_source = (detected, topic, publishers)
        names = named_publishers(publishers, detected)
        if names is None:
            return
        self._fail(f'lockstep run stopped at t = {self.time:g} s: {len(names)} publishers on '
                   f"sync topic '{topic}' ({', '.join(names)}); samples carry no stamp, so a "
                   'second source would silently desynchronize the run')

    def _advance(self) -> None:
        log = self._tick_log
        if log is not None:
            started, accounted = monotonic_ns(), log.accounted_ns
        while not self._behind and not self.done and self._intrusion is None and \
                self._second_source is None:
            if self._tick == 1:
                self.first_tick_done = time.monotonic()
                if log is not None:  # the budget's steady ticks begin after the first
                    log.mark_window()
            if self._tick == self._last_tick:
                if log is not None:
                    log.close(GATE, started, accounted)
                    log = None
                self.finished = True
                self.finished_at = time.monotonic()
                self._reach_checkpoint()
                self.get_logger().info(f'lockstep run finished at t = {self.time:g} s')
                self.finish_results()
                return
            self._tick += 1
            tick = self._tick
            self._behind = sum(count < tick for count in self._counts.values())
            self._progressed = True
            if log is not None:
                publishing = monotonic_ns()
            sent = self._publish_time()
            if log is not None:
                published = monotonic_ns()
                log.add(PUBLISH, published - publishing)
                log.publications += sent
                log.record(publishing, published, self.time, ())
            if self._checkpoint is not None and self._tick >= self._checkpoint[0]:
                self._reach_checkpoint()
        if log is not None:
            log.close(GATE, started, accounted)

    def _reach_checkpoint(self) -> None:
        if self._checkpoint is not None:
            self._checkpoint[1].set_result(self._tick)
            self._checkpoint = None

    def _publish_time(self) -> bool:
        """Publish the tick's time, and have it delivered in the process; True if published."""
        stamp = self._message.clock
        now_ns = self._tick * self._period_ns
        stamp.sec, stamp.nanosec = divmod(now_ns, 10**9)
        local = bool(self._local_clocks)
        # (with nodes given their time in the process, one match is the clock's own watch)
        sent = not local or subscribed(self._clock_count, self.context, own=1)
        if sent:
            self._sent.append(now_ns)
            publish(self._clock_pub, self._message, self.context)
        if local:
            executor = self.executor
            if self._delivering:  # the tick just completed inside a delivery: it goes on
                self._deliver_again = True
            elif executor is not None:  # (in no executor, the retry gives it once spun)
                executor.create_task(self._deliver_time)  # (see deliver_time)
        return sent

    def _deliver_time(self) -> None:
        """Give the time last published to the nodes of :meth:`deliver_time`."""
        context = self.context
        if not context.ok():  # shut down (Ctrl-C) after the task was made: nothing runs
            return
        log = self._tick_log
        if log is not None:
            started, accounted = monotonic_ns(), log.accounted_ns
        stamp = self._message.clock
        self._delivering = True
        executor, rounds = self.executor, 0
        # rclpy's Context.ok less its lock and use count: 0.3 us instead of 1.7 us, measured,
        # once per node and time (the context outlives the run)
        running = context.handle.ok
        try:
            while True:
                rounds += 1
                self._deliver_again = False
                # (made now: a tick completed in a call below publishes the next time)
                now = Time(seconds=stamp.sec, nanoseconds=stamp.nanosec,
                           clock_type=ClockType.ROS_TIME)
                for node, receive in self._local_clocks:
                    if self.done or not running():  # (Ctrl-C: nothing more runs)
                        return
                    try:
                        receive(now)
                    except Exception as error:  # noqa: B902 (raised in the executor, it
                        # would end the process with the run half done, no word of which node)
                        self._stop_for(f't = {seconds(now.nanoseconds):g} s could not be '
                                       f"given to '{node}'", error)
                if not self._deliver_again:
                    break
                if executor is not None and rounds == TICKS_PER_TASK:
                    # the executor's other work's turn; the next time in a task of its own
                    executor.create_task(self._deliver_time)
                    break
        finally:
            self._delivering = False
            if log is not None:
                log.close(PUBLISH, started, accounted)

    def _fail(self, message: str, log: bool = True) -> None:
        self.failure = message
        if log:
            self.get_logger().error(message)
        self.finish_results()
        self._reach_checkpoint()

    def _retry(self) -> None:
        if self.done:
            return
        if self._intrusion is not None:
            self._stop_intrusion()
            return
        if self._second_source is not None:
            self._stop_second_source()
            return
        now = time.monotonic()
        others = self.clock_publishers()
        if others and others != self._clock_others:
            self.get_logger().warning(
                f"other publishers on /clock: {', '.join(others)}; the run stops if one "
                'publishes a time the lockstep clock did not')
        self._clock_others = others
        for topic in self._counts:
            publishers = self.publishers_of(topic)
            if len(publishers) > 1:
                self._second_source = (now, topic, publishers)  # no tick advances from here
                self._stop_second_source()
                return
        if self._progressed:
            self._last_progress = self._last_report = now
        elif self._tick == 0:
            self._advance()
        else:
            self._publish_time()
        self._progressed = False
        waited = now - self._last_progress
        if waited > self._stall_timeout:
            self._fail(f'lockstep run stalled at t = {self.time:g} s: no tick completed for '
                       f'{self._stall_timeout:g} s (stall_timeout), waiting for '
                       f'{self.waiting_text()}')
        elif now - self._last_report >= self._report_period:
            self._last_report = now
            self.get_logger().warning(
                f'waiting {waited:.0f} s for tick {max(self._tick, 1)} (t = '
                f'{seconds(max(self._tick, 1) * self._period_ns):g} s): {self.waiting_text()}')

    def _publish_diagnostics(self) -> None:
        waited = time.monotonic() - self._last_progress
        values = [('tick', str(self._tick)), ('time', f'{self.time:.6f}'),
                  ('wall_seconds', f'{time.monotonic() - self._started:.1f}'),
                  ('seconds_without_progress', f'{waited:.1f}')]
        if self.failure is not None:
            level, message = ERROR, self.failure
        elif self.finished:
            level, message = OK, f'finished at t = {self.time:g} s'
        elif waited > max(1.0, 10 * self._retry_period):
            level, message = WARN, f'waiting for {self.waiting_text()}'
        else:
            level, message = OK, f'running at t = {self.time:g} s'
        report = Report('simulated time', level, message, values)
        publish(self._diagnostics_pub, self._diagnostics.message([report]), self.context)

    def _refuse_changes(self, parameters: list[Parameter]) -> SetParametersResult:
        names = ', '.join(parameter.name for parameter in parameters)
        return SetParametersResult(
            successful=False, reason=f'{names}: the lockstep clock is configured at start only')


def main(args: Optional[list[str]] = None) -> int:
    """
    Run the lockstep clock until its duration is over (or forever with duration 0).

    :param args: command-line arguments
    :return: the exit code: 0, 1 if the run failed, 2 for an invalid parameter, 3 if
        ``results_file`` could not be written
    """
    def outcome(clock: LockstepClock) -> int:
        if clock.write_error is not None:
            return WRITE_FAILED
        return FAILED if clock.failure is not None else 0

    return run_node(LockstepClock, args, until=lambda clock: clock.done, outcome=outcome)


if __name__ == '__main__':
    sys.exit(main())
