"""
The shell every sampled-data node shares; a node only says what one tick computes.

A :class:`SampledNode` subclass names its input and output topics and implements, like a
ros2_control controller's ``update(time, period)``::

    def update(self, time, period, inputs):   # seconds since start, seconds since last tick,
        return (y,)                           # held input values -> one value per output

plus ``build_config``/``apply_config`` for its parameters and ``faults`` (with ``counters``)
for its report. The shell does the rest with one part per job: the sampling parameters and
their rules (:mod:`.parameters`), the tick grid (:mod:`.tick_scheduler`), the input samples
(:mod:`.sampled_input`), lockstep gating (:mod:`.lockstep_gate`), publishing, the
``/diagnostics`` reports (:mod:`.status_report`, in :mod:`.diagnostics`' conventions) and
the optional timing log (:mod:`.tick_log`). Inputs and outputs are reached by their topic's
name (:meth:`SampledNode.input_topic`, :meth:`SampledNode.output_topic`).

In lockstep mode (``lockstep:=true`` with ``use_sim_time:=true`` and the ``lockstep_clock``)
tick ``k`` uses exactly the inputs of tick ``k - 1`` and waits for them if they are still in
flight, so the result does not depend on callback order; the clock only advances once every
node has published tick ``k``. Tick ``k``'s time is ``k * period``, from the tick count. A
lockstep tick runs in the clock's own update (:meth:`.TickScheduler.follow`), not from a
timer, and a tick at a time that is not later than the previous one is ignored (a timer of
rclpy's EventsExecutor ran twice at the same time now and then; counted as
``duplicate_timer_events``).

Faults that leave the loop wrong are reported on ``/diagnostics`` (wall-clock timed, so a
stalled simulated clock still reports) and logged once when they start and once when they
end: an input silent for ``input_timeout``, more than one publisher on an input, an input
arriving faster than the node ticks, non-finite samples, lockstep overruns.
"""

from pathlib import Path
from time import monotonic_ns, thread_time_ns
from typing import Any, Callable, Mapping, Optional, Sequence

from direct_str_ros.core.sample_period import seconds
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.diagnostics import DiagnosticsPublisher
from direct_str_ros.nodes.executors import publish, subscribed
from direct_str_ros.nodes.failed_construction import destroyed_on_failure
from direct_str_ros.nodes.lockstep_gate import LockstepGate
from direct_str_ros.nodes.parameters import (
    declare_sampling_parameters, parameter_values, sampling_settings, SamplingSettings,
    watch_parameters)
from direct_str_ros.nodes.qos import data_qos, OVERRIDES
from direct_str_ros.nodes.realtime import apply_realtime, RealtimeError
from direct_str_ros.nodes.sampled_input import SampledInput
from direct_str_ros.nodes.status_report import (
    count_since, Faults, ShellCounts, StatusReporter)
from direct_str_ros.nodes.tick_log import (
    CLOCK, DIAGNOSTICS, GATE, RECEIVE, TickLog)
from direct_str_ros.nodes.tick_scheduler import foreign_reason, guard_clock_messages, TickScheduler
from rclpy.clock import Clock, ClockType, JumpThreshold, TimeJump
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy
from rclpy.subscription import Subscription
from rclpy.task import Future
from rclpy.time import Time
from std_msgs.msg import Float64

#: With a trigger input, a timer tick runs once its sample is this many periods old.
TRIGGER_OVERDUE_PERIODS = 1.5


class SampleOutput:
    """
    A publisher of one sample a tick that reuses one message for every sample.

    ``publish`` serializes the message at once, so reusing it is safe, and it saves building
    a message object per topic per tick on the hot path. A volatile publisher (wall-clock
    time: nobody could receive the sample later) does not publish a sample no subscription
    would receive; any other publishes every sample (lockstep's transient-local one: a peer
    that matches late still gets it from the history, and the protocol counts each one; or a
    wall-clock one made transient local by a QoS override).

    Its feeds (:meth:`SampledNode.feed_output`) are called with the message of every sample
    published, right after it is, in the order they were added: what reads the topic in the
    same process without a subscription of its own (a lockstep clock that counts the topic,
    a node's input delivered in its process). They get every sample, serialized or not.

    :param publisher: the rclpy publisher
    :param context: the publisher's context
    :param message: the message every sample is written into (None: set before the first)
    """

    def __init__(self, publisher: Publisher, context: Context, message: Any = None) -> None:
        self.publisher = publisher
        self._context = context
        self._count = publisher.handle.get_subscription_count  # (see subscribed)
        #: the message :meth:`send` publishes, each sample written into it
        self.message = message
        # (what the publisher was given, QoS overrides included, decides)
        self._always = publisher.qos_profile.durability != DurabilityPolicy.VOLATILE
        #: called with the message of each sample published (see above)
        self.feeds: tuple[Callable[[Any], None], ...] = ()

    def publish_when_read(self) -> None:
        """
        From now on publish a sample only while a subscription matches, as on wall-clock time.

        For a lockstep topic nothing in its run counts (no node's input, and a clock fed in
        its process, :meth:`SampledNode.publish_when_read`): an observer that subscribes gets
        the samples from then on, not the history a late reader would otherwise get.
        """
        self._always = False

    def send(self) -> bool:
        """
        Publish :attr:`message`, or skip it if nobody subscribes (see above); feed it either way.

        :return: True if it was published
        """
        message = self.message
        sent = self._always or subscribed(self._count, self._context)
        if sent:
            publish(self.publisher, message, self._context)
        for feed in self.feeds:
            feed(message)
        return sent


class Float64Output(SampleOutput):
    """
    A Float64 :class:`SampleOutput`.

    :param publisher: the rclpy publisher
    :param context: the publisher's context
    """

    def __init__(self, publisher: Publisher, context: Context) -> None:
        super().__init__(publisher, context, Float64())

    def publish(self, value: float) -> bool:
        """
        Publish one sample, or skip it if nobody subscribes (see above); feed it either way.

        :param value: the sample
        :return: True if it was published
        """
        self.message.data = value
        return self.send()


class SampledNode(Node):
    """
    Base of the plant, reference generator, reference model and controller nodes.

    A subclass declares its own parameters, then calls :meth:`start`.

    ``faults()`` is a query: it resets nothing, and two calls give the same answer. A node
    that reports what happened "since the last report" counts it cumulatively, returns the
    counts from :meth:`counters`, and asks :meth:`since_report` in ``faults()``; the report
    takes its snapshot once it is published, so each event is reported exactly once::

        def counters(self):
            return {'discarded_updates': self._discarded_updates}

        def faults(self):
            discarded = self.since_report('discarded_updates')
            causes = {'discarded': (ERROR, f'{discarded} gain updates discarded since the '
                                    'last report')} if discarded else {}
            return causes, [('discarded_gain_updates', str(self._discarded_updates))]

    A node without such counts keeps the defaults (no counters) and changes nothing.

    :param node_name: the node's default name (the executable's name)
    :param task: what the node does, for its ``/diagnostics`` status ``<node>: <task>``
    :param inputs: the relative names of the Float64 topics the node subscribes to
    :param outputs: the names of the Float64 topics :meth:`update` returns a value for
    :param kwargs: passed on to :class:`rclpy.node.Node` (context, parameter_overrides, ...)
    """

    #: the message of the node's status when nothing is wrong
    ok_message = 'running'
    #: the input whose every new sample runs a tick (wall-clock mode; None: the timer alone).
    #: The timer then runs a tick only when that input's sample is overdue (1.5 periods), so
    #: that the node still acts on time, e.g. on stale inputs; a subclass sets it before start.
    trigger_input: Optional[str] = None
    #: in lockstep, True to run tick ``k`` on the samples of tick ``k`` (not ``k - 1``): the
    #: node acts on what its producers published at the same instant, its first tick
    #: included (a subclass sets it before start; its producers must not wait for it then)
    same_tick: bool = False
    #: the output whose value the timing log records each tick (None: the first output)
    logged_output: Optional[str] = None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Make a subclass's ``__init__`` destroy the node if it raises (see below)."""
        super().__init_subclass__(**kwargs)
        if '__init__' in cls.__dict__:
            cls.__init__ = destroyed_on_failure(cls.__dict__['__init__'])

    @destroyed_on_failure
    def __init__(self, node_name: str, task: str, inputs: Sequence[str],
                 outputs: Sequence[str], **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        declare_sampling_parameters(self, has_inputs=bool(inputs))
        self._task = task
        self._input_names = tuple(inputs)
        self._output_names = tuple(outputs)
        self._inputs: list[SampledInput] = []
        self._outputs: list[Float64Output] = []
        self._inputs_by_name: dict[str, SampledInput] = {}
        #: each input's subscription, by input name (None: delivered in the process instead)
        self._subscriptions_of: dict[str, Optional[Subscription]] = {}
        self._outputs_by_name: dict[str, Float64Output] = {}
        self._logged: Optional[int] = None
        self._status: Optional[StatusReporter] = None
        self._tick_log: Optional[TickLog] = None
        self._checkpoint: Optional[tuple[int, Future]] = None
        self._settings: Optional[SamplingSettings] = None
        self._started = False  # (start() ran to its end)
        self._scheduler: Optional[TickScheduler] = None
        self._shared_timers: Any = None  # (share_timer)
        self._tick = 0
        self._last_tick_ns: Optional[int] = None
        self._last_armed_ns = -1
        self._duplicate_timer_events = 0
        self._clock_jumps = 0
        self._foreign_times = 0
        self._last_foreign = (0, 0)  # (time, the tick then due), nanoseconds
        self._unreadable_clock = 0  # /clock messages rclpy could not read (dropped)
        self._last_unreadable = ''
        guard_clock_messages(self, self._on_unreadable_clock)
        self._jumped = False
        self._tick_clock_s = 0.0
        self._realtime: list[str] = []

    # -- what a subclass provides ------------------------------------------------------------

    def build_config(self, values: dict[str, Any]) -> Any:
        """
        Build the core configuration from parameter values; raise ParameterError if bad.

        :param values: every declared parameter's value, by name
        :return: whatever :meth:`apply_config` takes
        """
        raise NotImplementedError

    def apply_config(self, config: Any) -> None:
        """
        Put a validated configuration into effect.

        :param config: the result of :meth:`build_config`
        """
        raise NotImplementedError

    def update(self, time: float, period: float,
               inputs: Sequence[Optional[float]]) -> Sequence[float]:
        """
        Compute one sample with the core.

        :param time: this tick's time, seconds of node time since the node started
        :param period: seconds since the previous tick (since the start at the first)
        :param inputs: the held value of each input topic, None before its first good sample
        :return: one value for each output topic, in order
        """
        raise NotImplementedError

    def faults(self) -> Faults:
        """
        Return the node's own faults and key-values for its ``/diagnostics`` status.

        A query: it changes nothing (counts since the last report come from
        :meth:`since_report`).

        :return: ``({fault key: (level, message)}, [(key, value), ...])``; the level of the
            status is the highest of the node's and the shell's faults (OK with
            :attr:`ok_message` when there is none)
        """
        return {}, []

    def counters(self) -> Mapping[str, int]:
        """
        Return the node's cumulative counts by name, for :meth:`since_report`.

        Each count is an integer >= 0 that only grows (one that goes down is taken as reset
        to zero then); none by default.

        :return: the counts
        """
        return {}

    # -- set-up ------------------------------------------------------------------------------

    def start(self, ticking: bool = True) -> None:
        """
        Validate every parameter, then create the subscriptions, publishers and timers.

        :param ticking: start the ticks at once (False: :meth:`resume_ticks` starts them)
        :raises ParameterError: if a parameter breaks a rule (the node must not run)
        """
        values = parameter_values(self)
        self._settings = settings = sampling_settings(values, values)
        self.apply_config(self.build_config(values))
        try:
            self._realtime = apply_realtime(settings.realtime_priority, settings.cpu,
                                            settings.lock_memory)
        except RealtimeError as error:
            raise ParameterError(error.name, error.value, error.reason) from None
        if self._realtime:
            self.get_logger().info('real-time: ' + ', '.join(self._realtime))
        self.lockstep = settings.lockstep
        self._clock = self.get_clock()
        self._scheduler = TickScheduler(self, self._clock, self._on_timer,
                                        on_foreign=self._on_foreign_time)
        self._scheduler.shared = self._shared_timers
        # a lockstep run's ticks are k * period from t = 0, whenever the node joins it (a
        # controller configured after the lockstep clock published t_1 waited for t_2)
        self._start_ns = 0 if self.lockstep else \
            settings.start_ns or self._clock.now().nanoseconds
        self._inputs = [SampledInput(name, self.lockstep) for name in self._input_names]
        self._inputs_by_name = {sampled.name: sampled for sampled in self._inputs}
        self._trigger = None if self.lockstep or self.trigger_input is None else \
            self.input_topic(self.trigger_input)
        self._gate = LockstepGate(self._inputs)
        self._subscriptions_of = {sampled_input.name: self.create_subscription(
            Float64, sampled_input.name, self._receiver(sampled_input),
            data_qos(self.lockstep, publisher=False), qos_overriding_options=OVERRIDES)
            for sampled_input in self._inputs}
        self._outputs = [Float64Output(self.create_publisher(
            Float64, name, data_qos(self.lockstep, publisher=True),
            qos_overriding_options=OVERRIDES), self.context) for name in self._output_names]
        self._outputs_by_name = dict(zip(self._output_names, self._outputs))
        logged = self.logged_output or next(iter(self._output_names), '')
        if logged:
            self.output_topic(logged)  # (a name that is not an output is refused here)
            self._logged = self._output_names.index(logged)
        self._diagnostics = DiagnosticsPublisher(self)
        self._status = StatusReporter(
            self._task, self.ok_message, self._inputs, self.lockstep, self._realtime,
            self.get_logger(), self._publishers_of, self.faults, self.counters,
            self._start_ns, publisher_count=self._publisher_count_of)
        # Wall-clock timed: a stalled simulated clock (a lockstep run waiting for a node that
        # is not there) must not silence the reports.
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(settings.diagnostics_period, self._publish_diagnostics,
                          clock=self._wall)
        if settings.timing_log:
            self._tick_log = TickLog(self._input_names, output=logged)
            self._tick_log.time_clock(self)  # rclpy's /clock callback: clock handling
        # (Made before the ticks: a lockstep tick runs from the clock's update too, and a
        # jump is handled before it.)
        self._jump_handle = None
        self._watch_jumps(settings.period_ns)
        if ticking:
            self.resume_ticks()
        watch_parameters(self, self._check_parameters, self._apply_parameters)
        self._started = True

    def _watch_jumps(self, period_ns: int) -> None:
        """
        Watch the clock for jumps: back, a switch of use_sim_time, forward past 10 periods.

        Forward by more than a second and at least 10 periods: a simulator reset, a looping
        bag. Made again when the period changes (a slower node's normal steps are longer).

        :param period_ns: the period in force
        """
        if self._jump_handle is not None:
            self._jump_handle.unregister()
        self._jump_handle = self._clock.create_jump_callback(JumpThreshold(
            min_forward=Duration(nanoseconds=max(10**9, 10 * period_ns)),
            min_backward=Duration(nanoseconds=-1), on_clock_change=True),
            post_callback=self._on_clock_jump)

    def resume_ticks(self) -> None:
        """Start (or restart) the ticks on the grid (in lockstep: on the clock's advances)."""
        if self.lockstep:  # from its own last tick, on the lockstep clock's grid
            self._scheduler.follow(self._settings.period_ns, self._grid_ns(self._tick))
        else:
            self._scheduler.start(self._settings.period_ns, self._settings.offset_ns)

    def pause_ticks(self) -> None:
        """Stop the ticks; the node keeps its state and its topics."""
        self._scheduler.stop()
        # a lockstep tick armed and waiting for an input must not run when the sample
        # comes: the node has stopped (lifecycle inactive); resumed, it runs that tick
        self._gate.disarm()
        if self.lockstep:
            self._last_armed_ns = self._grid_ns(self._tick)

    def _grid_ns(self, tick: int) -> int:
        """Return lockstep tick ``tick``'s time: the lockstep clock publishes exactly these."""
        return self._start_ns + tick * self._settings.period_ns

    # -- what the node offers ----------------------------------------------------------------

    @property
    def inputs(self) -> list[SampledInput]:
        """Return the node's input topics, in the order given to the constructor."""
        return self._inputs

    def input_topic(self, name: str) -> SampledInput:
        """
        Return an input topic by its name, as given to the constructor.

        :param name: the topic's name, e.g. ``'plant_output'``
        :return: the input
        :raises KeyError: if the node has no such input (or has not started)
        """
        return _named(self._inputs_by_name, name, 'input', self._input_names)

    def output_topic(self, name: str) -> Float64Output:
        """
        Return an output topic's publisher by the topic's name, as given to the constructor.

        :param name: the topic's name, e.g. ``'control'``
        :return: the output
        :raises KeyError: if the node has no such output (or has not started)
        """
        return _named(self._outputs_by_name, name, 'output', self._output_names)

    def read_topics(self) -> list[str]:
        """
        Return the topics the node subscribes to for samples, fully qualified (and remapped).

        Its inputs, subscribed to already or once it starts (a controller not configured
        yet), less those delivered in its process (:meth:`deliver_locally`).

        :return: the topics
        """
        return [self.resolve_topic_name(name) for name in self._input_names
                if self._subscriptions_of.get(name, True) is not None]

    def deliver_locally(self, topic: str,
                        source: Optional[str] = None) -> Callable[[Any], None]:
        """
        Take an input's samples from a publisher in the same process instead of a subscription.

        The input's subscription is destroyed; the returned callable is what it called, and
        the publishing node calls it with every sample it publishes
        (:meth:`feed_output`): no serialization, no DDS, no executor (unlike rclcpp's
        intra-process delivery, which queues the message for the executor, the callable runs
        inside the publish). The gate, the hold and the faults are those of a subscription's
        samples. For nodes of one process (``run_scenario``, ``loop``:
        :func:`~direct_str_ros.nodes.in_process.deliver_in_process`): samples from another
        process no longer reach the input (a second publisher on it is still in the graph,
        which a lockstep clock stops the run for).

        :param topic: one of :meth:`read_topics` (a started node's)
        :param source: the publishing node's fully qualified name, for the report of a second
            publisher on the topic (whose samples the input then does not read)
        :return: what takes each sample's message
        :raises KeyError: if ``topic`` is not a subscribed input of the started node
        """
        for name, subscription in self._subscriptions_of.items():
            if subscription is not None and self.resolve_topic_name(name) == topic:
                self.destroy_subscription(subscription)
                self._subscriptions_of[name] = None
                self._inputs_by_name[name].given_by = source
                return self._receiver(self._inputs_by_name[name], delivered=False)
        raise KeyError(f'{topic!r}: not an input {self.get_name()} subscribes to '
                       f'{self.read_topics()}')

    def share_timer(self, shared: Any) -> None:
        """
        Tick from the timer of the node's grid shared with other nodes of the process.

        On wall-clock time the ticks then come from the one timer of every node of ``shared``
        with the same period and phase, in the order of the nodes' places there, instead of a
        timer of the node's own (:mod:`~direct_str_ros.nodes.shared_timers`); ticks under way move
        to it at once, and a node not started yet joins when its ticks start. Lockstep ticks
        come from the clock: nothing changes for them.

        :param shared: the process's
            :class:`~direct_str_ros.nodes.shared_timers.SharedTimers`
        """
        self._shared_timers = shared
        scheduler = self._scheduler
        if scheduler is not None:
            scheduler.shared = shared
            if scheduler.started and not self.lockstep:
                self.resume_ticks()

    @property
    def shares_timer(self) -> bool:
        """Return True while the node's ticks come from a timer shared with other nodes."""
        return self._scheduler is not None and self._scheduler.shares_timer

    @property
    def wall_clock_trigger_topic(self) -> Optional[str]:
        """
        Return the topic of the input that triggers the ticks on wall-clock time, if any.

        Fully qualified; None in lockstep, without ``trigger: input``, or before the start.
        """
        trigger = getattr(self, '_trigger', None)
        return None if trigger is None else self.resolve_topic_name(trigger.name)

    def fail_delivery(self, what: str, error: Exception) -> None:
        """
        Report a sample handed to this node by call that it could not take as a failed tick.

        The node reports ERROR with the error (until a report has said so), as for a tick
        that failed, and on wall-clock time publishes its safe outputs (in lockstep a sample
        outside a tick would be one too many for the clock's count: the tick that waits for
        the sample waits, and the clock reports what it waits for); the publisher that made
        the call is not blamed (:func:`~direct_str_ros.nodes.in_process.guard_in_reader`).

        :param what: the sample, e.g. ``the sample of '/y' could not be given to '/c'``
        :param error: what taking it raised
        """
        failure = RuntimeError(f'{what}: {type(error).__name__}: {error}')
        if self.lockstep:
            self._tick_failed(failure)
        else:
            self._fail_tick(failure)

    def clock_locally(self) -> Callable[[Time], None]:
        """
        Take ``/clock`` from a lockstep clock in the same process instead of a subscription.

        The time source's ``/clock`` subscription is destroyed; the returned callable does
        what rclpy's time source does with a ``/clock`` message, given the time itself: it
        sets the node's ROS clocks to it and keeps it for a clock attached later, then hands
        it to the node's ticks (:meth:`.TickScheduler.take_time_by_call`: the tick runs if
        it is due, without a jump callback on the clock). The clock calls it with each time it
        publishes (:meth:`LockstepClock.deliver_time`), one ``Time`` for all its nodes, which
        it never makes of a time rclpy could not read (no guard, :func:`guard_clock_messages`).
        With a timing log it is timed as clock handling, as the subscription was, and its
        times are no deliveries. ``use_sim_time`` cannot change in lockstep, so the time source
        does not subscribe again.

        :return: what takes each time (a ROS-time ``Time``)
        :raises ValueError: if the node is not a lockstep node subscribed to ``/clock``
        """
        source = self._time_source
        subscription = source._clock_sub
        if not self.lockstep or subscription is None:
            raise ValueError(f'{self.get_name()}: not a lockstep node subscribed to /clock')
        self.destroy_subscription(subscription)
        source._clock_sub = None
        clocks = source._associated_clocks
        advance = self._scheduler.take_time_by_call()  # (no jump callback into Python)

        def receive(time: Time) -> None:
            source._last_time_set = time  # (as rclpy's TimeSource.clock_callback)
            for clock in clocks:
                clock.set_ros_time_override(time)
            advance(time.nanoseconds)  # the tick, if it is due
        log = self._tick_log
        return receive if log is None else log.timed_callback(receive, CLOCK, None)

    def published_topics(self) -> list[str]:
        """
        Return the topics the node publishes its samples on, fully qualified.

        :return: the topics of its outputs (a controller's estimate's too)
        """
        return [output.publisher.topic_name for output in self.sample_outputs()]

    def sample_outputs(self) -> list[SampleOutput]:
        """
        Return every output of the node that publishes one sample a tick.

        :return: the Float64 outputs (a subclass adds others, as the controller its estimate)
        """
        return list(self._outputs)

    def feed_output(self, topic: str, feed: Callable[[Any], None]) -> None:
        """
        Also hand every sample the node publishes on ``topic`` to ``feed``, at once.

        For what reads the topic in the same process (``run_scenario``, ``loop``): a lockstep
        clock, which then counts the samples as they are published instead of subscribing to
        them (its ``local_topics``), or another node's input (:meth:`deliver_locally`); a
        subscription's delivery per sample fewer. Feeds are called in the order they were
        added. With a timing log, ``feed``'s time is the reader's, in none of this node's
        parts.

        :param topic: one of :meth:`published_topics`
        :param feed: called with each sample's message right after it is published
        :raises KeyError: if the node publishes no samples on ``topic``
        """
        output = self._output_on(topic)
        output.feeds = (*output.feeds, self.foreign(feed))

    def publish_when_read(self, topic: str) -> None:
        """
        Serialize the samples of ``topic`` only while a subscription matches it.

        For ``run_scenario``, whose clock is fed in its process: a readout that no node there
        reads then costs no publication a tick while no observer subscribes (an observer
        gets the samples from when it matches; the feed gets all of them).

        :param topic: one of :meth:`published_topics`
        :raises KeyError: if the node publishes no samples on ``topic``
        """
        self._output_on(topic).publish_when_read()

    def _output_on(self, topic: str) -> SampleOutput:
        for output in self.sample_outputs():
            if output.publisher.topic_name == topic:
                return output
        raise KeyError(f'{topic!r}: not one of the topics {self.get_name()} publishes samples '
                       f'on {self.published_topics()}')

    def foreign(self, function: Callable[[Any], None]) -> Callable[[Any], None]:
        """
        Return ``function``, another node's code the ticks call, timed apart with a timing log.

        :param function: the callable, of one argument
        :return: ``function``, or with a timing log the same timed as foreign
        """
        return function if self._tick_log is None else self._tick_log.foreign(function)

    def since_report(self, name: str) -> int:
        """
        Return how much a counter of :meth:`counters` grew since the last ``/diagnostics`` report.

        In ``faults()`` while a report is built: up to that report, which then becomes the
        baseline of the next once it is published; anywhere else: up to now. Before the node
        has started, the whole count.

        :param name: a key of :meth:`counters`
        :return: the count since the last report
        :raises KeyError: if :meth:`counters` has no such key
        """
        if self._status is not None:
            return self._status.since_report(name)
        return count_since(self.counters(), {}, name)

    @property
    def period(self) -> float:
        """Return the nominal sample period, seconds."""
        return self._settings.period

    @property
    def started(self) -> bool:
        """Return True once :meth:`start` has run to its end (a managed controller: configured)."""
        return self._started

    @property
    def ticks(self) -> int:
        """Return the number of ticks run so far."""
        return self._tick

    @property
    def foreign_times(self) -> int:
        """Return how many times on /clock a lockstep node took for no tick of its own."""
        return self._foreign_times

    @property
    def last_tick_ns(self) -> Optional[int]:
        """Return the node clock time of the last tick, None before the first."""
        return self._last_tick_ns

    @property
    def tick_log(self) -> Optional[TickLog]:
        """Return the per-tick timing log, if ``timing_log`` asked for one."""
        return self._tick_log

    def input_ages(self) -> list[float]:
        """
        Return each input's age at the current tick: seconds since its last good sample.

        :return: one age per input (infinite before its first good sample)
        """
        return [sampled.age(self._tick_clock_s) for sampled in self._inputs]

    @property
    def input_timeout(self) -> float:
        """Return the ``input_timeout`` in force, seconds (infinite without inputs)."""
        return self._settings.input_timeout

    def stale_inputs(self, now: Optional[float] = None) -> list[tuple[str, float]]:
        """
        Return the inputs that have had a good sample but none for ``input_timeout``.

        :param now: the node clock time, seconds (default: the current tick's)
        :return: ``(name, age)`` of each stale input
        """
        now = self._tick_clock_s if now is None else now
        return [(sampled.name, sampled.age(now)) for sampled in self._inputs
                if sampled.value is not None and sampled.age(now) > self.input_timeout]

    def progress_future(self) -> Future:
        """
        Return a future completed once the node has run about half a second of ticks.

        Spinning until it completes (with a timeout for when the node is idle) lets the
        executor run its loop uninterrupted while the caller still checks for shutdown.

        :return: the future
        """
        future = Future()
        if self._settings is None:  # not started yet (a managed node, unconfigured)
            return future  # the spin's idle timeout comes back instead
        self._checkpoint = (self._tick + max(1, round(0.5e9 / self._settings.period_ns)),
                            future)
        return future

    def destroy_node(self) -> None:
        """Stop the ticks, write the timing log if one is kept, then destroy the node."""
        try:
            if self._scheduler is not None:  # (a lockstep node's ticks are a clock callback)
                self._scheduler.stop()
            if self._tick_log is not None:
                log, self._tick_log = self._tick_log, None
                log.save_from(self, Path(self._settings.timing_log), rate_hz=1.0 / self.period,
                              tick_offset=self._settings.offset_ns / 1e9)
        finally:  # whatever failed above, the node (and so its participant) goes
            super().destroy_node()

    # -- ticking -----------------------------------------------------------------------------

    def safe_outputs(self) -> Optional[Sequence[float]]:
        """
        Return what to publish when a tick fails (an exception in :meth:`update`).

        :return: one value per output, or None to publish nothing (consumers hold the last)
        """
        return None

    def _on_clock_jump(self, jump: TimeJump) -> None:
        now_ns = self._clock.now().nanoseconds
        self._clock_jumps += 1
        delta = jump.delta.nanoseconds
        if self.lockstep:  # (a foreign time runs no tick: _on_foreign_time says so)
            return
        # Re-anchor: the node's own time goes on from where it was, without the jump, and
        # the next tick integrates nothing across it.
        last_ns = self._start_ns if self._last_tick_ns is None else self._last_tick_ns
        self._start_ns = now_ns - (last_ns - self._start_ns)
        if self._last_tick_ns is not None:
            self._last_tick_ns = now_ns
        self._status.restart_window(now_ns, self._tick)
        for sampled_input in self._inputs:
            sampled_input.shift(delta / 1e9)
        self._jumped = True
        if self._scheduler is not None and self._scheduler.started:
            # back on the grid from the new time (rcl would re-arm the timer a period from
            # the jump, off the grid, or run a tick overdue since the jump at once)
            self.resume_ticks()
        self.get_logger().warning(
            f'the clock jumped by {delta / 1e9:g} s ({jump.clock_change.name}): time '
            're-anchored, nothing adapted across the jump')

    def _on_unreadable_clock(self, message: Any, error: Exception) -> None:
        """Count a /clock message rclpy could not read: dropped, no clock changed."""
        self._unreadable_clock += 1
        stamp = message.clock
        self._last_unreadable = f'sec = {stamp.sec}, nanosec = {stamp.nanosec}: {error}'
        self.get_logger().error(
            f'dropped a /clock message rclpy cannot read ({self._last_unreadable}); only a '
            'simulator or the lockstep_clock may publish /clock', throttle_duration_sec=1.0)

    def _on_foreign_time(self, now_ns: int, due_ns: int) -> None:
        """Count a lockstep time that is not the next tick's: it ran nothing."""
        self._foreign_times += 1
        self._last_foreign = (now_ns, due_ns)
        self.get_logger().error(
            f'/clock carried t = {seconds(now_ns):.9g} s in a lockstep run, not the next tick '
            f'(t = {seconds(due_ns):.9g} s); no tick ran: '
            f'{foreign_reason(now_ns, due_ns, self._settings.period_ns)}',
            throttle_duration_sec=1.0)

    def _on_timer(self, now_ns: int) -> None:
        log = self._tick_log
        if log is not None:
            started, accounted, cpu = monotonic_ns(), log.accounted_ns, thread_time_ns()
        try:
            self._timer_tick(now_ns)
        except Exception as error:  # noqa: B902 (a failed tick must not end the node)
            self._fail_tick(error)
        if log is not None:
            log.close(CLOCK, started, accounted)
            log.callback_cpu_ns += thread_time_ns() - cpu

    def _fail_tick(self, error: Exception) -> None:
        """Report a tick that failed outside :meth:`update`; publish the safe outputs."""
        outputs = self._tick_failed(error)
        if outputs is not None:
            for output, value in zip(self._outputs, outputs):
                output.publish(value)

    def _tick_failed(self, error: Exception) -> Optional[Sequence[float]]:
        """Report a failed tick (ERROR until a report has said so); return the safe outputs."""
        failure = f'{type(error).__name__}: {error}'
        self._status.tick_failed(failure)
        self.get_logger().error(f'tick failed: {failure}', throttle_duration_sec=1.0)
        return self.safe_outputs()

    def _timer_tick(self, now_ns: int) -> None:
        if not self.lockstep:
            if now_ns >= self._start_ns and self._trigger_overdue(now_ns):
                self._run_tick(now_ns, consume=False)  # (nothing before start_time)
            return
        if now_ns <= self._last_armed_ns:
            self._duplicate_timer_events += 1
            return
        self._last_armed_ns = now_ns
        log = self._tick_log
        if log is not None:
            arming = monotonic_ns()
        overrun = self._gate.arm(now_ns)
        if log is not None:
            log.add(GATE, monotonic_ns() - arming)
        if overrun:
            # The lockstep clock advanced while a tick still waited for inputs: only possible
            # if a node outside the clock's sync topics publishes into this one.
            self.get_logger().error(
                f'lockstep overrun at t={seconds(now_ns):.6f}: tick still waiting for '
                f'{self._gate.waiting_for()}', throttle_duration_sec=1.0)
        self._run_released()

    def _trigger_overdue(self, now_ns: int) -> bool:
        """Tell whether a timer tick runs: always, or if the trigger input's sample is late."""
        trigger = self._trigger
        return trigger is None or trigger.last_good_time is None or \
            trigger.age(seconds(now_ns)) > TRIGGER_OVERDUE_PERIODS * self._settings.period

    def _run_released(self) -> None:
        log = self._tick_log
        if log is not None:
            gating = monotonic_ns()
        first = self._tick == 0 and not (self.lockstep and self.same_tick)
        now_ns = self._gate.release(first)
        if log is not None:
            log.add(GATE, monotonic_ns() - gating)
        if now_ns is not None:
            # Tick 1 has no inputs of tick 0: nothing is consumed, held values stay None.
            self._run_tick(now_ns, consume=not first)

    def _run_tick(self, now_ns: int, consume: bool) -> None:
        log = self._tick_log
        if log is not None:
            started, foreign = monotonic_ns(), log.accounted_ns
        if self.lockstep:
            now_ns = self._grid_ns(self._tick + 1)
        previous_ns = self._start_ns if self._last_tick_ns is None else self._last_tick_ns
        if consume:
            values = [sampled_input.take() for sampled_input in self._inputs]
        else:
            values = [sampled_input.value for sampled_input in self._inputs]
        self._tick_clock_s = seconds(now_ns)
        period = 0.0 if self._jumped else seconds(now_ns - previous_ns)
        self._jumped = False
        if log is not None:
            taken = monotonic_ns()
        try:
            outputs = self.update(seconds(now_ns - self._start_ns), period, values)
        except Exception as error:  # noqa: B902 (a failed tick must not end the node)
            # Still a tick: its inputs are consumed and its safe outputs published, so it
            # is counted, or the next would run on this one's time and, in lockstep, every
            # later tick on the samples of the tick before (the clock counts samples).
            outputs = self._tick_failed(error)
        if log is not None:
            updated, foreign_updating = monotonic_ns(), log.accounted_ns
        sent = 0
        for output, value in zip(self._outputs, outputs or ()):
            sent += output.publish(value)
        if log is not None:
            published = monotonic_ns()
        self._tick += 1
        self._last_tick_ns = now_ns
        if self._checkpoint is not None and self._tick >= self._checkpoint[0]:
            self._checkpoint[1].set_result(self._tick)
            self._checkpoint = None
        if log is not None:
            log.record(started, published, 0.0 if self._logged is None or outputs is None
                       else outputs[self._logged], values)
            log.tick_parts(started, taken, updated, published, sent,
                           (foreign_updating - foreign, log.accounted_ns - foreign_updating))
            if self._tick == 1:  # the budget's steady ticks begin after the first
                log.mark_window()

    def _receiver(self, sampled_input: SampledInput,
                  delivered: bool = True) -> Callable[[Float64], None]:
        def receive(message: Float64) -> None:
            log = self._tick_log
            if log is not None:
                cpu, started, accounted = thread_time_ns(), monotonic_ns(), log.accounted_ns
                log.deliveries += delivered  # (a sample delivered in the process is none)
            now_ns = self._scheduler.now_ns()
            now = seconds(now_ns)
            if not sampled_input.offer(message.data, now):
                self.get_logger().warning(
                    f"discarded non-finite sample {message.data!r} on '{sampled_input.name}' "
                    f'({sampled_input.rejected} so far); holding the last good value',
                    throttle_duration_sec=1.0)
            if self.lockstep:
                try:
                    self._run_released()
                except Exception as error:  # noqa: B902 (a failed tick must not end the node)
                    self._fail_tick(error)
            elif sampled_input is self._trigger and self._scheduler.started and \
                    sampled_input.last_good_time == now:
                if now_ns >= self._start_ns:  # (the sample's time: one read for both)
                    try:  # a new sample of the trigger input: tick now
                        self._run_tick(now_ns, consume=False)
                    except Exception as error:  # noqa: B902 (must not end the node)
                        self._fail_tick(error)
            if log is not None:
                log.close(RECEIVE, started, accounted)
                log.callback_cpu_ns += thread_time_ns() - cpu
        return receive

    # -- parameters --------------------------------------------------------------------------

    def _check_parameters(self, values: dict[str, Any], changed: dict[str, Any]) -> None:
        sampling_settings(values, changed, running_lockstep=self.lockstep)
        self.build_config(values)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        values = parameter_values(self)
        self.apply_config(self.build_config(values))
        settings = sampling_settings(values, {})
        new_period = settings.period_ns != self._settings.period_ns
        if new_period:  # (never in lockstep: refused)
            self._watch_jumps(settings.period_ns)
        restart = new_period and self._scheduler.started
        self._settings = settings
        if restart:
            self.resume_ticks()
        self.get_logger().info(
            'parameters set: ' + ', '.join(f'{p.name}={p.value!r}' for p in parameters))

    # -- diagnostics -------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        log = self._tick_log
        if log is not None:
            started, accounted = monotonic_ns(), log.accounted_ns
        reports = self._status.report(self._clock.now().nanoseconds, ShellCounts(
            self._start_ns, self._tick, 1.0 / self.period, self._gate.overruns,
            self._duplicate_timer_events, self._clock_jumps, self._foreign_times,
            self._last_foreign, self._unreadable_clock, self._last_unreadable,
            self._last_tick_ns))
        publish(self._diagnostics.publisher, self._diagnostics.message(reports), self.context)
        self._status.published()
        if log is not None:
            log.close(DIAGNOSTICS, started, accounted)

    def _publishers_of(self, name: str) -> list:
        return self.get_publishers_info_by_topic(self.resolve_topic_name(name))

    def _publisher_count_of(self, name: str) -> int:
        # (rclpy's count does not remap: the name the input subscribes to, resolved)
        return self.count_publishers(self.resolve_topic_name(name))


def _named(items: dict[str, Any], name: str, kind: str, names: Sequence[str]) -> Any:
    """Return ``items[name]``, or raise a KeyError naming the value and the node's names."""
    try:
        return items[name]
    except KeyError:
        started = '' if items or not names else ' (the node has not started yet)'
        raise KeyError(f"{kind} {name!r}: not one of the node's {kind}s "
                       f'{list(names)}{started}') from None
