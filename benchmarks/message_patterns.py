"""
What a lockstep tick of the four-node loop costs in rclpy and Fast DDS alone, by message pattern.

Not part of the installed package: a measurement for issue 16's question whether nodes need
``/clock`` every tick or can advance on their inputs. Bare rclpy nodes with the loop's
topology (generator -> r -> model, controller; model -> y_m -> controller; plant -> y ->
controller; controller -> u -> plant) and a clock node that publishes ``/clock`` once the
tick it waits for is complete, each callback doing nothing but publish one ``Float64``: what
the transport costs with no node work at all, in one process and one EventsExecutor, as
``run_scenario`` runs the loop. Patterns:

* ``clock``: today's. Every node is on simulated time and ticks at each ``/clock``; the
  clock waits for r, y_m, y and u (the gate and the results' rows).
* ``inputs``: only the generator takes ``/clock``; the model ticks on r, the controller on r,
  y_m and y, the plant on u; the clock still receives r, y_m, y and u (the results' rows)
  and publishes the next time once the tick is complete.
* ``inputs-bare``: as ``inputs``, the clock receiving u alone (no results).

The patterns run in alternation, ``--repeat`` times each, and the table gives the minimum,
median and maximum microseconds a tick with the deliveries a tick counted::

    python benchmarks/message_patterns.py --ticks 5000 --repeat 3
"""

import argparse
from dataclasses import dataclass, field
import statistics
import sys
import time
from typing import Any, Callable, Optional

from direct_str_ros.nodes.executors import create_executor
from direct_str_ros.nodes.qos import LOCKSTEP_QOS
import rclpy
from rclpy.clock import JumpThreshold
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

PATTERNS = ('clock', 'inputs', 'inputs-bare')
#: /clock's profile as the lockstep clock publishes it (rclpy's default: reliable, volatile,
#: depth 10); the data topics take the nodes' own lockstep profile.
CLOCK_QOS = 10
PERIOD_NS = 2_000_000  # 500 Hz, as the study
#: A tick of a node on simulated time: every change of its time.
ADVANCES = JumpThreshold(min_forward=Duration(nanoseconds=1),
                         min_backward=Duration(nanoseconds=-1), on_clock_change=True)
TOPICS = ('r', 'y_m', 'y', 'u')


@dataclass
class Loop:
    """One pattern's nodes, counts and the way to start and finish it."""

    ticks: int
    nodes: list = field(default_factory=list)
    #: samples delivered to the callbacks here (``/clock`` to rclpy's time sources apart)
    delivered: int = 0
    #: samples of each topic the clock has received
    received: dict = field(default_factory=lambda: dict.fromkeys(TOPICS, 0))
    published_ticks: int = 0
    done: Future = field(default_factory=Future)
    start: Optional[Callable[[], None]] = None
    #: the clock's /clock publisher, and how many readers it matched at the start
    clock_publisher: Any = None
    clock_readers: int = 0

    def count(self, callback: Callable[[Float64], None]) -> Callable[[Float64], None]:
        """Return ``callback`` counting each delivery."""
        def counted(message: Float64) -> None:
            self.delivered += 1
            callback(message)
        return counted


def _node(loop: Loop, context: Context, name: str, on_sim_time: bool) -> Node:
    overrides = [Parameter('use_sim_time', value=True)] if on_sim_time else []
    node = Node(name, context=context, parameter_overrides=overrides)
    loop.nodes.append(node)
    return node


def _ticking(loop: Loop, node: Node, tick: Callable[[], None]) -> None:
    """Run ``tick`` at every change of the node's simulated time."""
    handle = node.get_clock().create_jump_callback(ADVANCES, post_callback=lambda jump: tick())
    loop.nodes.append(handle)  # (kept alive with the nodes; unregistered before they go)


def build(pattern: str, context: Context, loop: Loop) -> None:
    """
    Make a pattern's nodes, the loop's four and its clock, into ``loop``.

    :param pattern: one of :data:`PATTERNS`
    :param context: the rclpy context they live in
    :param loop: takes the nodes as they are made (so that a failure leaves none behind
        that the caller does not destroy); ready to be added to an executor and started
    """
    ticks = loop.ticks
    sample = Float64(data=1.0)
    on_clock = pattern == 'clock'
    publishers = {}
    for name, topic in (('reference_generator', 'r'), ('reference_model', 'y_m'),
                        ('plant', 'y'), ('controller', 'u')):
        node = _node(loop, context, name, on_sim_time=on_clock or topic == 'r')
        publishers[topic] = (node, node.create_publisher(Float64, topic, LOCKSTEP_QOS))

    def publisher(topic: str) -> Callable[[], None]:
        return lambda: publishers[topic][1].publish(sample)

    def subscribe(topic: str, reader: str, callback: Callable[[Float64], None]) -> None:
        publishers[reader][0].create_subscription(Float64, topic, loop.count(callback),
                                                  LOCKSTEP_QOS)
    if on_clock:  # every node ticks on /clock; the loop's edges are only read
        for topic in TOPICS:
            _ticking(loop, publishers[topic][0], publisher(topic))
        for topic, reader in (('r', 'y_m'), ('r', 'u'), ('y_m', 'u'), ('y', 'u'), ('u', 'y')):
            subscribe(topic, reader, lambda message: None)
    else:  # the generator ticks on /clock, the others on their inputs
        _ticking(loop, publishers['r'][0], publisher('r'))
        subscribe('r', 'y_m', lambda message: publisher('y_m')())
        subscribe('u', 'y', lambda message: publisher('y')())
        inputs = dict.fromkeys(('r', 'y_m', 'y'), 0)

        def controller_input(topic: str) -> Callable[[Float64], None]:
            def receive(message: Float64) -> None:
                inputs[topic] += 1
                # tick k: r and y_m of tick k, y of tick k - 1 (y_0 is published at the start)
                if inputs['r'] == inputs['y_m'] == inputs['y']:
                    publisher('u')()
            return receive
        for topic in ('r', 'y_m', 'y'):
            subscribe(topic, 'u', controller_input(topic))
    clock = _node(loop, context, 'lockstep_clock', on_sim_time=False)
    clock_publisher = clock.create_publisher(Clock, '/clock', CLOCK_QOS)
    loop.clock_publisher = clock_publisher
    message = Clock()
    # the tick the clock waits for is complete when it holds these many samples of each
    final = {'r': ticks, 'y_m': ticks, 'u': ticks, 'y': ticks + (0 if on_clock else 1)}
    gated = TOPICS if pattern != 'inputs-bare' else ('u',)

    def publish_time() -> None:
        loop.published_ticks += 1
        message.clock = Time(nanoseconds=loop.published_ticks * PERIOD_NS).to_msg()
        clock_publisher.publish(message)

    def receive(topic: str) -> Callable[[Float64], None]:
        def on_sample(sample: Float64) -> None:
            loop.received[topic] += 1
            k = loop.published_ticks
            if all(loop.received[name] >= k for name in gated):
                if k < ticks:
                    publish_time()
                elif all(loop.received[name] >= final[name] for name in gated) \
                        and not loop.done.done():
                    loop.done.set_result(True)
        return on_sample
    for topic in gated:
        clock.create_subscription(Float64, topic, loop.count(receive(topic)), LOCKSTEP_QOS)

    def start() -> None:
        if not on_clock:
            publishers['y'][1].publish(Float64(data=0.0))  # y_0
        loop.clock_readers = clock_publisher.get_subscription_count()
        publish_time()
    loop.start = start


def run(pattern: str, ticks: int, timeout: float = 300.0) -> tuple[float, float]:
    """
    Run one pattern for ``ticks`` ticks in a context of its own.

    :param pattern: one of :data:`PATTERNS`
    :param ticks: how many ticks
    :param timeout: wall seconds the run may take
    :return: microseconds a tick, and deliveries a tick (``/clock``'s: its readers matched at
        the start, each tick; rclpy's time sources take it, not a callback counted here)
    :raises RuntimeError: if the run did not finish in time
    """
    context = Context()
    rclpy.init(context=context, args=[])
    executor = None
    loop = Loop(ticks)
    try:
        build(pattern, context, loop)
        executor = create_executor('events', context)  # run_scenario's default
        for node in loop.nodes:
            if isinstance(node, Node):
                executor.add_node(node)
        deadline = time.monotonic() + 30.0
        # (discovery: every /clock reader matched to the publisher before the first time goes
        # out, which is volatile)
        wanted = 4 if pattern == 'clock' else 1
        while loop.clock_publisher.get_subscription_count() < wanted:
            if time.monotonic() > deadline:
                raise RuntimeError(f'{pattern}: /clock readers not matched within 30 s')
            executor.spin_once(timeout_sec=0.05)
        started = time.perf_counter()
        loop.start()
        executor.spin_until_future_complete(loop.done, timeout_sec=timeout)
        wall = time.perf_counter() - started
        if not loop.done.done():
            raise RuntimeError(f'{pattern}: {ticks} ticks not done within {timeout:g} s')
        return wall / ticks * 1e6, (loop.delivered + ticks * loop.clock_readers) / ticks
    finally:
        if executor is not None:
            executor.shutdown()
        for item in reversed(loop.nodes):
            if isinstance(item, Node):
                item.destroy_node()
            else:
                item.unregister()
        context.try_shutdown()


def main(args: Optional[list[str]] = None) -> int:
    """Run the patterns in alternation and print the table; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--ticks', type=int, default=5000)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--patterns', default=','.join(PATTERNS))
    parser.add_argument('--timeout', type=float, default=300.0,
                        help='wall seconds one run may take (default 300)')
    options = parser.parse_args(args)
    patterns = options.patterns.split(',')
    unknown = [name for name in patterns if name not in PATTERNS]
    if unknown or options.ticks < 1 or options.repeat < 1 or not options.timeout > 0:
        parser.error(f'--patterns must name {list(PATTERNS)}, --ticks and --repeat be >= 1, '
                     '--timeout > 0')
    times: dict[str, list[float]] = {name: [] for name in patterns}
    deliveries: dict[str, float] = {}
    for index in range(options.repeat):
        for name in patterns:
            microseconds, deliveries[name] = run(name, options.ticks, options.timeout)
            times[name].append(microseconds)
            print(f'[message_patterns] {name} {index + 1}/{options.repeat}: '
                  f'{microseconds:.0f} us a tick ({deliveries[name]:.3g} deliveries a tick)',
                  file=sys.stderr, flush=True)
    print('| pattern | deliveries a tick | us a tick: min | median | max |')
    print('| --- | --- | --- | --- | --- |')
    for name in patterns:
        values = times[name]
        print(f'| {name} | {deliveries[name]:.3g} | {min(values):.0f} | '
              f'{statistics.median(values):.0f} | {max(values):.0f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
