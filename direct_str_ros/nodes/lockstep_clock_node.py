"""
The ``lockstep_clock`` node: drives ``/clock`` one sample at a time for lockstep runs.

It publishes ``t_k = k * period`` on ``/clock`` and advances to ``t_(k+1)`` only once every
topic in ``sync_topics`` has delivered its ``k``-th sample, so each node runs every tick
exactly once and a run goes as fast as the machine allows. The nodes it drives run with
``use_sim_time:=true`` and ``lockstep:=true``; the clock itself runs on wall time and, while
no tick completes, re-publishes the current time every ``retry_period`` wall seconds (a node
that matched ``/clock`` late, or a best-effort ``/clock`` sample that was dropped, then still
gets it; re-publishing the same time fires no timer twice).
"""

import sys
import time
from typing import Any, Callable, Optional

from direct_str_ros.core.sample_period import MAX_RATE_HZ, period_ns, seconds, tick_count
from direct_str_ros.core.validation import ParameterError, require_finite, require_positive
from direct_str_ros.nodes.executors import publish, run_node
from direct_str_ros.nodes.parameters import describe
from direct_str_ros.nodes.qos import DATA_QOS
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

#: The data topics of the four nodes; a lockstep run waits for each of them every tick.
DEFAULT_SYNC_TOPICS = ('reference', 'model_output', 'plant_output', 'control')

#: ``on_sample(topic, index, value)``: the ``index``-th sample (from 0) arrived on ``topic``.
SampleCallback = Callable[[str, int, float], None]


class LockstepClock(Node):
    """
    Publishes simulated time one tick at a time, gated on the nodes' outputs.

    :param on_sample: called with every sample received on a sync topic, in arrival order
    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    def __init__(self, on_sample: Optional[SampleCallback] = None, **kwargs: Any) -> None:
        super().__init__('lockstep_clock', **kwargs)
        self.declare_parameter('rate_hz', 100.0, describe(
            "Tick rate, Hz of simulated time; must equal the nodes' rate_hz.", read_only=True,
            constraints=f'0 < rate_hz <= {MAX_RATE_HZ:g}', float_range=(0.0, MAX_RATE_HZ)))
        self.declare_parameter('sync_topics', list(DEFAULT_SYNC_TOPICS), describe(
            'Topics that must each deliver one sample per tick before time advances.',
            read_only=True, constraints='at least one topic'))
        self.declare_parameter('duration', 0.0, describe(
            'Simulated seconds to run, then stop; 0 runs until shut down.', read_only=True,
            constraints='>= 0'))
        self.declare_parameter('retry_period', 0.1, describe(
            'Wall seconds without progress before the current time is re-published.',
            read_only=True, constraints='> 0'))
        rate = self.get_parameter('rate_hz').value
        self._period_ns = period_ns(rate)
        topics = list(self.get_parameter('sync_topics').value)
        if not topics or any(not topic for topic in topics):
            raise ParameterError('sync_topics', topics, 'must list at least one topic name')
        duration = require_finite('duration', self.get_parameter('duration').value)
        if duration < 0.0:
            raise ParameterError('duration', duration, 'must be >= 0 (0 = no end)')
        self._last_tick = tick_count(duration, rate) if duration > 0.0 else None
        retry = require_positive('retry_period', self.get_parameter('retry_period').value)
        if self.get_parameter('use_sim_time').value:
            raise ParameterError(
                'use_sim_time', True, 'must be false: the lockstep clock defines simulated time')
        self._on_sample = on_sample
        self._counts = dict.fromkeys(topics, 0)
        self._tick = 0
        self._progressed = False
        self.finished = False
        self._checkpoint: Optional[tuple[int, Future]] = None
        #: monotonic seconds when every node had published tick 1, and when the run ended
        self.first_tick_done: Optional[float] = None
        self.finished_at: Optional[float] = None
        self._clock_pub = self.create_publisher(Clock, '/clock', 10)
        self._message = Clock()
        for topic in topics:
            self.create_subscription(Float64, topic, self._receiver(topic), DATA_QOS)
        self.create_timer(retry, self._retry)
        self.add_on_set_parameters_callback(self._refuse_changes)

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

    def checkpoint(self, tick: int) -> Future:
        """
        Return a future completed once tick ``tick`` has been published, or the run is over.

        An executor's ``spin_until_future_complete`` on it returns there even while the run
        keeps it busy (EventsExecutor honours its timeout only when idle).

        :param tick: the tick to wait for
        :return: the future, completed with the tick reached
        """
        future = Future()
        if self._tick >= tick or self.finished:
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

    def waiting_for(self) -> list[str]:
        """
        Return the sync topics that have not delivered the current tick yet.

        :return: topic names
        """
        return [topic for topic, count in self._counts.items() if count < self._tick]

    def _receiver(self, topic: str) -> Callable[[Float64], None]:
        def receive(message: Float64) -> None:
            index = self._counts[topic]
            self._counts[topic] = index + 1
            if self._on_sample is not None:
                self._on_sample(topic, index, message.data)
            self._advance()
        return receive

    def _advance(self) -> None:
        while not self.finished and all(c >= self._tick for c in self._counts.values()):
            if self._tick == 1:
                self.first_tick_done = time.monotonic()
            if self._tick == self._last_tick:
                self.finished = True
                self.finished_at = time.monotonic()
                self._reach_checkpoint()
                self.get_logger().info(f'lockstep run finished at t = {self.time:g} s')
                return
            self._tick += 1
            self._progressed = True
            self._publish_time()
            if self._checkpoint is not None and self._tick >= self._checkpoint[0]:
                self._reach_checkpoint()

    def _reach_checkpoint(self) -> None:
        if self._checkpoint is not None:
            self._checkpoint[1].set_result(self._tick)
            self._checkpoint = None

    def _publish_time(self) -> None:
        stamp = self._message.clock
        stamp.sec, stamp.nanosec = divmod(self._tick * self._period_ns, 10**9)
        publish(self._clock_pub, self._message, self.context)

    def _retry(self) -> None:
        if self.finished:
            return
        if self._tick == 0:
            self._advance()
        elif not self._progressed:
            self._publish_time()
        self._progressed = False

    def _refuse_changes(self, parameters: list[Parameter]) -> SetParametersResult:
        names = ', '.join(parameter.name for parameter in parameters)
        return SetParametersResult(
            successful=False, reason=f'{names}: the lockstep clock is configured at start only')


def main(args: Optional[list[str]] = None) -> int:
    """
    Run the lockstep clock until its duration is over (or forever with duration 0).

    :param args: command-line arguments
    :return: the exit code: 0, or 2 for an invalid parameter
    """
    return run_node(LockstepClock, args, until=lambda clock: clock.finished)


if __name__ == '__main__':
    sys.exit(main())
