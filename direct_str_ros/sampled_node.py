"""
The shell every sampled-data node shares: rate, lockstep, inputs, parameters, diagnostics.

A :class:`SampledNode` runs one timer at ``rate_hz`` on its node clock. At each tick it hands
the values of its input topics to :meth:`SampledNode.on_tick`, which calls the pure core and
publishes. In lockstep mode (``lockstep:=true`` with ``use_sim_time:=true`` and the
``lockstep_clock``), tick ``k`` uses exactly the inputs of tick ``k - 1`` and waits for them
if they are still in flight, so the result does not depend on callback order; the clock only
advances once every node has published tick ``k``.

Parameters are validated by the node's :meth:`SampledNode.build_config`, which builds the pure
core's configuration objects and raises :class:`~direct_str_ros.validation.ParameterError`
naming the broken rule: at start the node stops with that message, at runtime the change is
refused with it as the reason and the node keeps its old values.
"""

import argparse
from pathlib import Path
import sys
import time
from typing import Any, Callable, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from direct_str_ros.executors import (
    create_executor, DEFAULT_EXECUTOR, EXECUTORS, publish, quiet_interrupts, spin)
from direct_str_ros.qos import DATA_QOS
from direct_str_ros.sample_period import MAX_RATE_HZ, period_ns, seconds
from direct_str_ros.sampled_input import SampledInput
from direct_str_ros.tick_log import TickLog
from direct_str_ros.validation import ParameterError, require_finite, require_positive
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.task import Future
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Float64

#: A node's first tick may come this late after its grid point (1% of the period, at least
#: 50 us); a timer that fires later is re-aimed at the next grid point (see ``tick_offset``),
#: so that nodes phased against each other keep their phases within that much.
ALIGN_TOLERANCE_NS = 50_000
ALIGN_TOLERANCE = 0.01

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def describe(description: str, *, read_only: bool = False, constraints: str = '',
             float_range: Optional[tuple[float, float]] = None,
             int_range: Optional[tuple[int, int, int]] = None) -> ParameterDescriptor:
    """
    Build a :class:`ParameterDescriptor` the ros2 CLI shows with ``ros2 param describe``.

    :param description: what the parameter means, with its unit
    :param read_only: True if changing it at runtime makes no sense
    :param constraints: the validation rule, in words
    :param float_range: inclusive ``(from, to)`` for a double parameter
    :param int_range: inclusive ``(from, to, step)`` for an integer parameter
    :return: the descriptor
    """
    descriptor = ParameterDescriptor(
        description=description, read_only=read_only, additional_constraints=constraints)
    if float_range is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float_range[0], to_value=float_range[1], step=0.0)]
    if int_range is not None:
        descriptor.integer_range = [
            IntegerRange(from_value=int_range[0], to_value=int_range[1], step=int_range[2])]
    return descriptor


class Float64Output:
    """
    A Float64 publisher that reuses one message for every sample.

    ``publish`` serializes the message at once, so reusing it is safe, and it saves building
    a message object per topic per tick on the hot path.

    :param publisher: the rclpy publisher
    :param context: the publisher's context
    """

    def __init__(self, publisher: Publisher, context: Context) -> None:
        self.publisher = publisher
        self._context = context
        self._message = Float64()

    def publish(self, value: float) -> None:
        """
        Publish one sample.

        :param value: the sample
        """
        self._message.data = value
        publish(self.publisher, self._message, self._context)


class SampledNode(Node):
    """
    Base of the plant, reference generator, reference model and controller nodes.

    A subclass declares its own parameters, then calls :meth:`start`; it implements
    :meth:`build_config`, :meth:`apply_config` and :meth:`on_tick`.

    :param node_name: the node's default name (the executable's name)
    :param inputs: the relative names of the Float64 topics the node subscribes to
    :param kwargs: passed on to :class:`rclpy.node.Node` (context, parameter_overrides, ...)
    """

    def __init__(self, node_name: str, inputs: Sequence[str], **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.declare_parameter('rate_hz', 100.0, describe(
            'Sample rate of the node timer, Hz (node clock: simulated time with '
            'use_sim_time). Can change at runtime only outside lockstep.',
            constraints=f'0 < rate_hz <= {MAX_RATE_HZ:g}', float_range=(0.0, MAX_RATE_HZ)))
        self.declare_parameter('lockstep', False, describe(
            'Run in lockstep with the lockstep_clock: tick k uses exactly the inputs of tick '
            'k - 1 and waits for them. Requires use_sim_time:=true.', read_only=True))
        self.declare_parameter('diagnostics_period', 1.0, describe(
            'Period of the report on /diagnostics, seconds of node time.', read_only=True,
            constraints='> 0'))
        self.declare_parameter('tick_offset', 0.0, describe(
            'Phase of the ticks in the period, s: outside lockstep the node ticks at '
            'k/rate_hz + tick_offset of its clock, so nodes in a chain can be phased (the '
            'controller just after the plant publishes) to shorten the sensor-to-actuation '
            'latency.', read_only=True, constraints='0 <= tick_offset < 1/rate_hz; 0 in lockstep'))
        self.declare_parameter('timing_log', '', describe(
            'File (.npz) the node writes its per-tick wall-clock timings to when it is '
            'destroyed, for the benchmark; empty: no timings are kept.', read_only=True))
        self._input_names = tuple(inputs)
        self._inputs: list[SampledInput] = []
        self._tick_log: Optional[TickLog] = None
        self._checkpoint: Optional[tuple[int, Future]] = None
        self._timer = None
        self._tick = 0
        self._pending_ns: Optional[int] = None
        self._last_tick_ns: Optional[int] = None
        self._overruns = 0
        self._window_ticks = 0
        self._window_start_ns: Optional[int] = None
        self._rejected_reported = 0

    # -- set-up ------------------------------------------------------------------------------

    def start(self) -> None:
        """
        Validate every parameter, then create the subscriptions and timers.

        :raises ParameterError: if a parameter breaks a rule (the node must not run)
        """
        values = self._parameter_values()
        self._check_common(values, values)
        self.apply_config(self.build_config(values))
        self.lockstep = bool(values['lockstep'])
        self._period_ns = period_ns(values['rate_hz'])
        self._node_clock = self.get_clock()
        self._start_ns = self._node_clock.now().nanoseconds
        self._inputs = [SampledInput(name, self.lockstep) for name in self._input_names]
        for sampled_input in self._inputs:
            self.create_subscription(
                Float64, sampled_input.name, self._receiver(sampled_input), DATA_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(values['diagnostics_period'], self._publish_diagnostics)
        self._offset_ns = round(values['tick_offset'] * 1e9)
        if values['timing_log']:
            self._tick_log = TickLog(self._input_names)
        self._schedule_ticks()
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

    def output(self, topic: str) -> 'Float64Output':
        """
        Create a Float64 publisher with the data QoS profile.

        :param topic: the relative topic name
        :return: the publisher, taking plain floats
        """
        return Float64Output(self.create_publisher(Float64, topic, DATA_QOS), self.context)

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

    def on_tick(self, now_ns: int, previous_ns: int, inputs: list[Optional[float]]) -> float:
        """
        Run one sample: compute with the core and publish.

        :param now_ns: this tick's time, node clock nanoseconds
        :param previous_ns: the previous tick's time (the start time at the first tick)
        :param inputs: the held value of each input topic, None before its first good sample
        :return: the main output published (for the timing log)
        """
        raise NotImplementedError

    def status(self) -> tuple[int, str, list[tuple[str, str]]]:
        """
        Return the node's own diagnostic level, message and key-values.

        :return: ``(level, message, [(key, value), ...])``
        """
        return OK, 'running', []

    # -- ticking -----------------------------------------------------------------------------

    @property
    def inputs(self) -> list[SampledInput]:
        """Return the node's input topics, in the order given to the constructor."""
        return self._inputs

    @property
    def period(self) -> float:
        """Return the nominal sample period, seconds."""
        return seconds(self._period_ns)

    @property
    def ticks(self) -> int:
        """Return the number of ticks run so far."""
        return self._tick

    def progress_future(self) -> Future:
        """
        Return a future completed once the node has run about half a second of ticks.

        Spinning until it completes (with a timeout for when the node is idle) lets the
        executor run its loop uninterrupted while the caller still checks for shutdown.

        :return: the future
        """
        future = Future()
        self._checkpoint = (self._tick + max(1, round(0.5e9 / self._period_ns)), future)
        return future

    @property
    def tick_log(self) -> Optional[TickLog]:
        """Return the per-tick timing log, if ``timing_log`` asked for one."""
        return self._tick_log

    def elapsed(self, now_ns: int) -> float:
        """
        Return seconds of node time since the node started.

        :param now_ns: a node clock time in nanoseconds
        :return: ``now - start`` in seconds
        """
        return seconds(now_ns - self._start_ns)

    def _schedule_ticks(self) -> None:
        """Create the tick timer so that ticks fall on ``k * period + tick_offset``."""
        if self._timer is not None:
            self.destroy_timer(self._timer)
        wait_ns = 0
        if not self.lockstep:
            wait_ns = (self._offset_ns - self._node_clock.now().nanoseconds) % self._period_ns
        self._align_attempts = 0
        if wait_ns == 0:
            self._timer = self.create_timer(seconds(self._period_ns), self._on_timer)
        else:
            self._timer = self.create_timer(seconds(wait_ns), self._on_aligned)

    def _on_aligned(self) -> None:
        self.destroy_timer(self._timer)
        late_ns = (self._node_clock.now().nanoseconds - self._offset_ns) % self._period_ns
        self._align_attempts += 1
        tolerance = max(ALIGN_TOLERANCE_NS, ALIGN_TOLERANCE * self._period_ns)
        if late_ns > tolerance and self._align_attempts < 10:
            # Fired late (the executor was busy, or not spinning yet): aim at the next grid
            # point rather than fix a wrong phase for good. Only while (re)aligning: at
            # start and after a change of rate_hz.
            self._timer = self.create_timer(
                seconds(self._period_ns - late_ns), self._on_aligned)
            return
        # On the grid: tick now, and every period from now on.
        self._timer = self.create_timer(seconds(self._period_ns), self._on_timer)
        self._on_timer()

    def _on_timer(self) -> None:
        now_ns = self._node_clock.now().nanoseconds
        if not self.lockstep:
            if self._tick_log is None:
                self._run_tick(now_ns, consume=False)
            else:
                self._run_logged_tick(now_ns)
            return
        if self._pending_ns is not None:
            # The lockstep clock advanced while a tick still waited for inputs: only possible
            # if a node outside the clock's sync topics publishes into this one.
            self._overruns += 1
            self.get_logger().error(
                f'lockstep overrun at t={seconds(now_ns):.6f}: tick still waiting for '
                f'{self._waiting_for()}', throttle_duration_sec=1.0)
        self._pending_ns = now_ns
        self._run_pending()

    def _run_pending(self) -> None:
        if self._pending_ns is None:
            return
        first = self._tick == 0
        if not first and not all(sampled_input.ready() for sampled_input in self._inputs):
            return
        now_ns, self._pending_ns = self._pending_ns, None
        # Tick 1 has no inputs of tick 0: nothing is consumed, held values stay None.
        self._run_tick(now_ns, consume=not first)

    def _run_tick(self, now_ns: int, consume: bool) -> tuple[float, list[Optional[float]]]:
        previous_ns = self._start_ns if self._last_tick_ns is None else self._last_tick_ns
        if consume:
            values = [sampled_input.take() for sampled_input in self._inputs]
        else:
            values = [sampled_input.value for sampled_input in self._inputs]
        output = self.on_tick(now_ns, previous_ns, values)
        self._tick += 1
        self._window_ticks += 1
        self._last_tick_ns = now_ns
        if self._checkpoint is not None and self._tick >= self._checkpoint[0]:
            self._checkpoint[1].set_result(self._tick)
            self._checkpoint = None
        return output, values

    def _run_logged_tick(self, now_ns: int) -> None:
        started, cpu = time.monotonic_ns(), time.thread_time_ns()
        output, values = self._run_tick(now_ns, consume=False)
        self._tick_log.record(started, time.monotonic_ns(), output, values)
        self._tick_log.callback_cpu_ns += time.thread_time_ns() - cpu

    def destroy_node(self) -> None:
        """Write the timing log, if one is kept, then destroy the node."""
        if self._tick_log is not None:
            self._tick_log.save(
                Path(self.get_parameter('timing_log').value), rate_hz=1e9 / self._period_ns,
                tick_offset=self._offset_ns / 1e9)
            self._tick_log = None
        super().destroy_node()

    def _waiting_for(self) -> list[str]:
        return [sampled_input.name for sampled_input in self._inputs if not sampled_input.ready()]

    def _receiver(self, sampled_input: SampledInput) -> Callable[[Float64], None]:
        def receive(message: Float64) -> None:
            if self._tick_log is not None:
                cpu = time.thread_time_ns()
                offer(message)
                self._tick_log.callback_cpu_ns += time.thread_time_ns() - cpu
            else:
                offer(message)

        def offer(message: Float64) -> None:
            now = seconds(self._node_clock.now().nanoseconds)
            if not sampled_input.offer(message.data, now):
                self.get_logger().warning(
                    f"discarded non-finite sample {message.data!r} on '{sampled_input.name}' "
                    f'({sampled_input.rejected} so far); holding the last good value',
                    throttle_duration_sec=1.0)
            if self.lockstep:
                self._run_pending()
        return receive

    # -- parameters --------------------------------------------------------------------------

    def _parameter_values(self) -> dict[str, Any]:
        return {name: parameter.value
                for name, parameter in self.get_parameters_by_prefix('').items()}

    def _check_common(self, values: dict[str, Any], changed: dict[str, Any]) -> None:
        period = seconds(period_ns(values['rate_hz']))
        require_positive('diagnostics_period', values['diagnostics_period'])
        offset = require_finite('tick_offset', values['tick_offset'])
        if not 0.0 <= offset < period:
            raise ParameterError('tick_offset', offset, f'must be in [0, {period:g}) s, one '
                                 f"period at rate_hz = {values['rate_hz']:g}")
        if offset and values['lockstep']:
            raise ParameterError('tick_offset', offset, 'must be 0 in lockstep mode')
        log = values['timing_log']
        if log and not Path(log).parent.is_dir():
            raise ParameterError('timing_log', log, 'its directory must exist')
        if values['lockstep'] and not values['use_sim_time']:
            raise ParameterError(
                'lockstep', True, 'requires use_sim_time:=true (the lockstep_clock drives time)')
        if self._timer is not None and self.lockstep and 'rate_hz' in changed:
            raise ParameterError(
                'rate_hz', changed['rate_hz'],
                'cannot change in lockstep mode (the lockstep_clock fixes the period)')
        if self._timer is not None and self.lockstep and 'use_sim_time' in changed:
            raise ParameterError(
                'use_sim_time', changed['use_sim_time'], 'cannot change in lockstep mode')

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        changed = {parameter.name: parameter.value for parameter in parameters}
        values = self._parameter_values()
        values.update(changed)
        try:
            self._check_common(values, changed)
            self.build_config(values)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        values = self._parameter_values()
        self.apply_config(self.build_config(values))
        new_period = period_ns(values['rate_hz'])
        if new_period != self._period_ns:
            self._period_ns = new_period
            self._schedule_ticks()
        self.get_logger().info(
            'parameters set: ' + ', '.join(f'{p.name}={p.value!r}' for p in parameters))

    # -- diagnostics -------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        achieved = 0.0
        if self._window_start_ns is not None and now_ns > self._window_start_ns:
            achieved = self._window_ticks / seconds(now_ns - self._window_start_ns)
        self._window_start_ns = now_ns
        self._window_ticks = 0
        level, message, values = self.status()
        rejected = sum(sampled_input.rejected for sampled_input in self._inputs)
        if rejected > self._rejected_reported and level < WARN:
            level, message = WARN, f'discarded {rejected - self._rejected_reported} ' \
                'non-finite input samples since the last report'
        self._rejected_reported = rejected
        if self._overruns and level < WARN:
            level, message = WARN, f'{self._overruns} lockstep overruns'
        now = seconds(now_ns)
        pairs = [
            ('rate_hz', f'{1.0 / self.period:g}'),
            ('achieved_rate_hz', f'{achieved:.3f}'),
            ('ticks', str(self._tick)),
            ('lockstep', str(self.lockstep).lower()),
            ('lockstep_overruns', str(self._overruns)),
        ]
        for sampled_input in self._inputs:
            pairs += [
                (f'{sampled_input.name}.received', str(sampled_input.received)),
                (f'{sampled_input.name}.rejected', str(sampled_input.rejected)),
                (f'{sampled_input.name}.age_s', f'{sampled_input.age(now):.6f}'),
            ]
        pairs += values
        status = DiagnosticStatus(
            level=level, name=f'direct_str_ros: {self.get_fully_qualified_name()}',
            message=message, hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=key, value=value) for key, value in pairs])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        publish(self._diagnostics_pub, array, self.context)


def run_node(node_class: Callable[[], Node], args: Optional[list[str]] = None,
             until: Optional[Callable[[Any], bool]] = None) -> int:
    """
    Run one node the Jazzy way: init, spin, stop on Ctrl-C or shutdown, clean up.

    Besides ``--ros-args ...`` the command line takes ``--executor {events,single}``.

    :param node_class: builds the node (called after ``rclpy.init``)
    :param args: command-line arguments (``sys.argv`` when None), ``--ros-args`` included
    :param until: stop spinning once this returns True for the node (None: spin forever)
    :return: the process exit code: 0, or 2 for an invalid parameter or option
    """
    argv = sys.argv if args is None else ['node', *args]
    parser = argparse.ArgumentParser(
        prog=Path(argv[0]).name, description='Run the node; ROS arguments follow --ros-args.')
    parser.add_argument('--executor', choices=EXECUTORS, default=DEFAULT_EXECUTOR,
                        help=f'rclpy executor (default: {DEFAULT_EXECUTOR})')
    options = parser.parse_args(remove_ros_args(argv)[1:])
    # The default context: rclpy then installs its SIGINT/SIGTERM handlers, which shut the
    # context down, and the spin loop ends with ExternalShutdownException.
    quiet_interrupts()
    rclpy.init(args=argv)
    context = rclpy.get_default_context()
    node = executor = None
    try:
        node = node_class(context=context)
        executor = create_executor(options.executor, context)
        executor.add_node(node)
        spin(executor, context, node.progress_future,
             None if until is None else lambda: until(node))
    except (ParameterError, ParameterException) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
    return 0
