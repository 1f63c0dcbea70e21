"""
Shared helpers for the integration tests: owned ROS resources, bounded spins, a manual /clock.

Everything a test creates through :class:`RosSession` (the ``ros`` fixture) is destroyed in
reverse order when the test ends, whether it passed or failed; every wait is bounded by an
explicit condition and fails the test with what it waited for.
"""

import contextlib
from pathlib import Path
import subprocess
import time
from typing import Callable

from direct_str_ros.nodes.executors import create_executor
from direct_str_ros.nodes.qos import DATA_QOS
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray

#: Wall seconds any single wait may take before a test fails (a hang is a failure).
WAIT = 20.0


class RosSession:
    """A fresh rclpy context and the nodes and executors created on it, cleaned up together."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context, args=[])
        self._owned: list = []

    def node(self, node: Node) -> Node:
        """
        Own a node: it is destroyed when the session closes.

        :param node: the node
        :return: the same node
        """
        self._owned.append(node)
        return node

    def executor(self, *nodes: Node, kind: str = 'single') -> Executor:
        """
        Return an owned executor holding ``nodes``.

        :param nodes: the nodes to add
        :param kind: which executor (``create_executor``'s names: the nodes' ``single`` or
            ``events``)
        :return: the executor
        """
        executor = create_executor(kind, self.context)
        self._owned.append(executor)
        for node in nodes:
            executor.add_node(node)
        return executor

    def close(self) -> None:
        """Shut down executors, destroy nodes (newest first), shut the context down."""
        try:
            for resource in reversed(self._owned):
                if isinstance(resource, Node):
                    resource.destroy_node()
                else:  # an executor (EventsExecutor is not an rclpy Executor's subclass)
                    resource.shutdown()
        finally:
            self._owned.clear()
            self.context.try_shutdown()


def spin_until(executor, condition: Callable[[], bool], timeout: float = WAIT,
               what: str = 'condition') -> None:
    """
    Spin until ``condition()`` holds; fail the test after ``timeout`` wall seconds.

    :param executor: the executor to spin
    :param condition: the explicit condition waited for
    :param timeout: the bound on the wait
    :param what: the condition in words, for the failure message
    """
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')
        executor.spin_once(timeout_sec=0.05)


def answered_call(executor, client, request, what: str, timeout: float = 60.0,
                  attempt: float = 2.0):
    """
    Call a service of another process until a response arrives; return the response.

    For a request a retry cannot harm (it changes nothing, or is refused either way): a
    server may drop a response when it has not yet matched the client's response reader
    (rmw_fastrtps waits only a short while for it), which discovery on a loaded machine can
    exceed, so an answered call also proves the response path of that service.

    :param executor: spins the client's node
    :param client: the service client
    :param request: the request
    :param what: what is asked, for the failure message
    :param timeout: wall seconds for all attempts
    :param attempt: wall seconds one attempt waits
    :return: the response
    """
    deadline = time.monotonic() + timeout
    while True:
        future = client.call_async(request)
        end = min(deadline, time.monotonic() + attempt)
        while not future.done() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        if future.done():
            return future.result()
        client.remove_pending_request(future)
        if time.monotonic() >= deadline:
            raise AssertionError(f'no response to {what} in {timeout:g} s')


def sim_params(**values) -> list[Parameter]:
    """
    Return parameter overrides: simulated time plus ``values``.

    :param values: parameter values by name
    :return: the overrides
    """
    return [Parameter('use_sim_time', value=True)] + [
        Parameter(name, value=value) for name, value in values.items()]


class Driver(Node):
    """
    A test node that publishes /clock and Float64 inputs and records Float64 outputs.

    :param context: the rclpy context
    :param publish_to: topics it can publish on
    :param listen_to: topics it records
    """

    def __init__(self, context: Context, publish_to=(), listen_to=(),
                 listen_durability=DurabilityPolicy.VOLATILE) -> None:
        super().__init__('test_driver', context=context)
        self.clock_pub = self.create_publisher(Clock, '/clock', 10)
        self.pubs = {topic: self.create_publisher(Float64, topic, DATA_QOS)
                     for topic in publish_to}
        self.received: dict[str, list[float]] = {topic: [] for topic in listen_to}
        # Reliable and volatile: matches the nodes' publishers in both modes, loses nothing
        # (transient local: lockstep publishers only, and gets what they sent before a match).
        listen = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                            durability=listen_durability)
        for topic in listen_to:
            self.create_subscription(
                Float64, topic, lambda msg, t=topic: self.received[t].append(msg.data), listen)

    def publish_time(self, nanoseconds: int) -> None:
        """
        Publish a simulated time.

        :param nanoseconds: the time
        """
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(nanoseconds, 10**9)
        self.clock_pub.publish(message)

    def publish(self, topic: str, value: float) -> None:
        """
        Publish one Float64 sample.

        :param topic: one of ``publish_to``
        :param value: the sample
        """
        self.pubs[topic].publish(Float64(data=value))


class LockstepController:
    """
    A controller process in lockstep (``trigger: input``), fed and clocked by the test.

    The test publishes each tick's ``reference``, ``plant_output`` and ``model_output``, then
    the tick's simulated time until every output it listens to has one more sample.

    :param ros: the :class:`RosSession` whose context the driver lives in (a session made
        after any earlier controller process was killed: a participant that knew it keeps its
        endpoints until their lease ends, and would count them as matches)
    :param processes: the ``processes`` fixture's list, which stops the process afterwards
    :param period_ns: the controller's sample period, nanoseconds
    :param arguments: the controller's command-line arguments (``-p``, ``--params-file``)
    :param listen_to: the ``Float64`` outputs to record (``control`` and more)
    :param arrays: the ``Float64MultiArray`` outputs to record, in :attr:`arrays`
    """

    INPUTS = ('reference', 'plant_output', 'model_output')

    def __init__(self, ros, processes, period_ns: int, arguments=(), listen_to=('control',),
                 arrays=()) -> None:
        from direct_str_ros.tools.processes import start_node
        self.process = start_node('controller', *arguments, '-p', 'use_sim_time:=true',
                                  '-p', 'lockstep:=true')
        processes.append(self.process)
        self.period_ns = period_ns
        # A driver of its own: its transient-local publishers hold no sample of a run before.
        # It listens transient local, as the process's lockstep writers publish: a reader
        # matched from its side but not yet from the writer's still gets the samples from the
        # writer's history once that side matches (a volatile one lost the first control of a
        # restarted run).
        durability = DurabilityPolicy.TRANSIENT_LOCAL
        self.driver = ros.node(Driver(ros.context, publish_to=self.INPUTS, listen_to=listen_to,
                                      listen_durability=durability))
        self.received = self.driver.received
        self.arrays: dict[str, list[list[float]]] = {topic: [] for topic in arrays}
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=durability)
        for topic in arrays:
            self.driver.create_subscription(
                Float64MultiArray, topic,
                lambda message, t=topic: self.arrays[t].append(list(message.data)), qos)
        self.executor = ros.executor(self.driver)
        self.tick = 0
        # matched from both ends: the driver's writers found the process's readers and its
        # (volatile) readers found the process's writers, which a graph count cannot tell
        spin_until(self.executor, lambda: all(
            self.driver.pubs[t].get_subscription_count() > 0 for t in self.INPUTS) and all(
            s.get_publisher_count() > 0 for s in self.driver.subscriptions
            if s.topic_name != '/clock'), timeout=60.0, what='the controller process to match')

    def _counts(self) -> list[int]:
        return [len(v) for v in self.received.values()] + [len(v) for v in self.arrays.values()]

    def step(self, r: float, y: float, y_m: float = 0.0) -> float:
        """
        Publish this tick's samples and time; return the control the controller computed.

        :param r: the reference
        :param y: the plant output
        :param y_m: the reference-model output
        :return: the control published at this tick
        """
        before = self._counts()
        for topic, value in zip(self.INPUTS, (r, y, y_m)):
            self.driver.publish(topic, value)
        self.tick += 1
        deadline = time.monotonic() + WAIT

        def done() -> bool:
            return all(now > then for now, then in zip(self._counts(), before))
        while not done():
            assert time.monotonic() < deadline, f'no outputs at tick {self.tick}'
            self.driver.publish_time(self.tick * self.period_ns)
            for _ in range(10):
                self.executor.spin_once(timeout_sec=0.01)
                if done():
                    break
        assert self._counts() == [n + 1 for n in before], 'more than one sample per output'
        return self.received['control'][-1]


def advance_clock(executor, driver: Driver, node, nanoseconds: int) -> None:
    """
    Set simulated time and spin until ``node`` has run its tick at that time.

    The /clock subscription of rclpy is best effort, so the time is re-published while
    waiting (the same time never fires a timer twice).

    :param executor: the executor spinning ``driver`` and ``node``
    :param driver: publishes /clock
    :param node: a :class:`~direct_str_ros.nodes.sampled_node.SampledNode`
    :param nanoseconds: the new time; a multiple of the node's period
    """
    before = node.ticks
    deadline = time.monotonic() + WAIT
    while node.ticks == before:
        if time.monotonic() > deadline:
            raise AssertionError(f'node did not tick at t = {nanoseconds} ns')
        driver.publish_time(nanoseconds)
        for _ in range(20):
            executor.spin_once(timeout_sec=0.01)
            if node.ticks != before:
                break


def four_nodes(ros, **parameters):
    """
    Create the four nodes on simulated time, a driver, and a list of every status reported.

    :param ros: the test's :class:`RosSession`
    :param parameters: parameters of every node (``use_sim_time`` is set)
    :return: ``(nodes, driver, reports, executor)``
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from direct_str_ros.tools.scenario import NODES
    nodes = [ros.node(NODES[name](context=ros.context, parameter_overrides=sim_params(
        **parameters))) for name in NODES]
    driver = ros.node(Driver(ros.context))
    reports: list = []
    driver.create_subscription(DiagnosticArray, '/diagnostics',
                               lambda msg: reports.extend(msg.status), 50)
    return nodes, driver, reports, ros.executor(*nodes, driver)


def advance_all(executor, driver: Driver, nodes, nanoseconds: int) -> None:
    """
    Publish a simulated time until every node in ``nodes`` has ticked at it.

    :param executor: the executor spinning them
    :param driver: publishes /clock
    :param nodes: sampled-data nodes
    :param nanoseconds: the time
    """
    before = [node.ticks for node in nodes]
    deadline = time.monotonic() + WAIT
    while any(node.ticks == count for node, count in zip(nodes, before)):
        if time.monotonic() > deadline:
            raise AssertionError(f'not every node ticked at {nanoseconds} ns')
        driver.publish_time(nanoseconds)
        executor.spin_once(timeout_sec=0.01)


@contextlib.contextmanager
def tmpfs(directory: Path, options: str):
    """
    Mount a tmpfs with ``options`` at ``directory`` for the block (skip if not allowed).

    A test that makes a full or read-only disk real uses it (CI here runs as root).

    :param directory: the mount point to create
    :param options: tmpfs mount options, e.g. ``size=16k`` or ``ro,size=64k``
    :return: the mounted directory, for the block
    """
    directory.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(directory)],
                             capture_output=True, text=True, timeout=30)
    if mounted.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs (root needed): {mounted.stderr.strip()}')
    try:
        yield directory
    finally:
        unmounted = subprocess.run(['umount', str(directory)], capture_output=True, text=True,
                                   timeout=30)
        if unmounted.returncode != 0:  # a file still open on it: detach it all the same
            subprocess.run(['umount', '-l', str(directory)], timeout=30)
            raise AssertionError(f'{directory} was still in use: {unmounted.stderr.strip()}')


def observer_form(numerator, denominator):
    """
    Return ``(A, B, C, D)`` of the observer canonical form, written from the textbook formula.

    For ``(c_1 s^(n-1) + ... + c_n) / (s^n + d_1 s^(n-1) + ... + d_n)``: ``-d`` in the first
    column of ``A``, ones on its superdiagonal, ``B = c``, ``y = x_1``. The tests' oracle,
    independent of the package's realization.
    """
    n = len(denominator)
    a = np.zeros((n, n))
    for i in range(n):
        a[i, 0] = -denominator[i]
        if i + 1 < n:
            a[i, i + 1] = 1.0
    c = np.zeros((1, n))
    c[0, 0] = 1.0
    return a, np.array(numerator, dtype=float).reshape(n, 1), c, np.zeros((1, 1))


def refill_oracle(config, tolerance=1e-6):
    """
    Return a self-tuner's re-fill after a restart, computed with scipy.

    The regressor's oldest sample past the tail of the filter 1/(A_o* A_m*) that holds
    ``tolerance`` of its l1 norm.

    :param config: the :class:`~direct_str_ros.core.direct_str.DirectStrConfig`
    :param tolerance: the fraction of the impulse response the restart may cut off
    :return: the ticks with the estimation off
    """
    import scipy.signal
    denominator = np.convolve([1.0, *config.observer_q], [1.0, *config.model_denominator_q])
    h = np.abs(scipy.signal.lfilter([1.0], denominator, np.r_[1.0, np.zeros(20000)]))
    tail = np.cumsum(h[::-1])[::-1]  # tail[m] = sum of |h_j| for j >= m
    settle = int(np.argmax(tail <= tolerance * h.sum()))
    return settle + config.str_order + config.str_delay - 2
