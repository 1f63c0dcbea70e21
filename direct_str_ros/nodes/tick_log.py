"""
Per-tick wall-clock timings of a node, kept in preallocated arrays for the benchmark.

Each tick records the monotonic time at which the tick's callback started, the time
at which it had published, the value of one output it published (by default the node's
first: the plant's ``plant_output``, the controller's ``control``) and the input values it
used.
``time.monotonic_ns`` is one clock for every process on the machine, so the logs of nodes in
separate processes can be joined (sensor-to-actuation latency).

The log also keeps the node's **budget**: the wall time of its callbacks split into the
parts of a tick (:data:`PARTS`), each region counted once (a region's nested parts are taken
out of it), the messages the node published and those its subscriptions received (new
samples and repeated ``/clock`` times apart), and the node's own publishers and
subscriptions; :meth:`TickLog.mark_window` takes the snapshot from which a run's steady
ticks are counted. Recording costs a few hundred nanoseconds a tick and is off unless a
node's ``timing_log`` parameter names a file.

The arrays are written through once when the log is made: ``np.zeros`` only reserves the
pages, and the kernel would then map each one at the tick that first writes to it. On this
project's VM such a fault now and then stalled the whole process for 25 to 40 ms, about
every second at 500 Hz (a new page of each 8-byte column every 512 ticks), and made the
benchmark measure its own log: missed ticks in every wall-clock row (issue 16). Mapping a
page costs about 60 us there, so the default capacity, :data:`CAPACITY` ticks, is what the
benchmark's longest logged run needs with room to spare, 2 MiB a column (a controller's log
about 12 MiB, mapped in about 0.2 s when the node starts); later ticks are counted as
``dropped``.
"""

from pathlib import Path
from time import monotonic_ns
from typing import Any, Callable, Optional, Sequence

import numpy as np

#: The parts of a tick, in the order of the benchmark's table: the subscription callbacks
#: of its inputs, the lockstep gate, the node's core call (the clock: the run's rows),
#: publishing, clock handling (``/clock``, and the tick's timer or, in lockstep, its clock
#: callback), diagnostics bookkeeping (the periodic report), and the rest of the shell's
#: tick (taking the inputs, the tick's times, counters, this log).
PARTS = ('receive', 'gate', 'update', 'publish', 'clock', 'diagnostics', 'shell')
RECEIVE, GATE, UPDATE, PUBLISH, CLOCK, DIAGNOSTICS, SHELL = range(len(PARTS))
#: Ticks a log stores by default: 8.7 minutes at 500 Hz (the benchmark's longest logged run,
#: the budget's, is 20,000 ticks).
CAPACITY = 1 << 18
#: The counts kept beside the parts.
COUNTS = ('ticks', 'publications', 'deliveries', 'repeated_deliveries')


class TickLog:
    """
    Timings of up to ``capacity`` ticks; later ticks are counted but not stored.

    :param inputs: the names of the node's input topics, one column each
    :param capacity: the number of ticks stored
    :param output: the name of the output topic recorded, saved with the log
    """

    def __init__(self, inputs: Sequence[str], capacity: int = CAPACITY,
                 output: str = '') -> None:
        self.inputs = tuple(inputs)
        self.output_name = output
        self.started_ns = np.zeros(capacity, dtype=np.int64)
        self.published_ns = np.zeros(capacity, dtype=np.int64)
        self.output = np.zeros(capacity)
        self.used = np.zeros((capacity, len(self.inputs)))
        for column in (self.started_ns, self.published_ns, self.output, self.used):
            column.fill(0)  # map every page now, not at the tick that first writes to it
        self.count = 0
        self.dropped = 0
        #: CPU time spent in the node's callbacks (thread time), nanoseconds (on wall-clock
        #: time, where the benchmark reads it; in run_scenario's one process a callback's
        #: includes the ticks of the nodes it hands its samples to)
        self.callback_cpu_ns = 0
        #: wall nanoseconds of each part of :data:`PARTS`, cumulative
        self.part_ns = [0] * len(PARTS)
        #: the sum of :attr:`part_ns` and :attr:`foreign_ns` (what an enclosing region takes
        #: out of itself)
        self.accounted_ns = 0
        #: wall nanoseconds the node's ticks spent in another node's code run inside them (a
        #: lockstep clock fed from the node's publications, :meth:`foreign`), cumulative: the
        #: other node's time, in none of this node's parts
        self.foreign_ns = 0
        #: messages published by the ticks (data samples; the clock's ``/clock``)
        self.publications = 0
        #: messages received by the node's subscriptions: new samples
        self.deliveries = 0
        #: messages received that repeat a time already received (a re-published ``/clock``)
        self.repeated_deliveries = 0
        #: the monotonic time at which the latest region ended
        self.last_ns = 0
        #: ``(monotonic ns, part_ns, counts)`` when the steady window began, None before
        self.window: Optional[tuple[int, list[int], list[int]]] = None
        #: the node's publishers and subscriptions, ``(topic, message type)`` each
        self.publishers: list[tuple[str, str]] = []
        self.subscriptions: list[tuple[str, str]] = []
        self._last_clock: Any = None

    def record(self, started_ns: int, published_ns: int, output: float,
               used: Sequence[Optional[float]]) -> None:
        """
        Record one tick.

        :param started_ns: monotonic time at which the tick's callback started
        :param published_ns: monotonic time after the tick's publications
        :param output: the value published on the recorded output
        :param used: the input values used, None for an input not received yet
        """
        index = self.count
        if index >= self.started_ns.size:
            self.dropped += 1
            return
        self.started_ns[index] = started_ns
        self.published_ns[index] = published_ns
        self.output[index] = output
        for column, value in enumerate(used):
            self.used[index, column] = np.nan if value is None else value
        self.count = index + 1

    @property
    def ticks(self) -> int:
        """Return the number of ticks recorded, stored or not."""
        return self.count + self.dropped

    def add(self, part: int, nanoseconds: int) -> None:
        """
        Add wall time to one part of the budget.

        :param part: an index into :data:`PARTS`
        :param nanoseconds: the time
        """
        self.part_ns[part] += nanoseconds
        self.accounted_ns += nanoseconds

    def close(self, part: int, started_ns: int, accounted_ns: int) -> int:
        """
        End a region that began at ``started_ns``: its time less its nested parts to ``part``.

        :param part: an index into :data:`PARTS`
        :param started_ns: the monotonic time at which the region began
        :param accounted_ns: :attr:`accounted_ns` when it began
        :return: the monotonic time at which it ended
        """
        ended = monotonic_ns()
        self.add(part, ended - started_ns - (self.accounted_ns - accounted_ns))
        self.last_ns = ended
        return ended

    def tick_parts(self, started_ns: int, taken_ns: int, updated_ns: int,
                   published_ns: int, publications: int,
                   foreign_ns: tuple[int, int] = (0, 0)) -> int:
        """
        Add one tick's shell, update and publish times; return when the tick ended.

        :param started_ns: when the tick began
        :param taken_ns: when its inputs were taken and its times computed
        :param updated_ns: when the node's core call returned
        :param published_ns: when its publications were done
        :param publications: the messages it published
        :param foreign_ns: the time accounted elsewhere during the update and during the
            publications (another node's code, :meth:`foreign`, and this node's own regions
            nested in it: the growth of :attr:`accounted_ns`), left out of them
        :return: the monotonic time at which it ended (its bookkeeping included)
        """
        ended = monotonic_ns()
        self.add(UPDATE, updated_ns - taken_ns - foreign_ns[0])
        self.add(PUBLISH, published_ns - updated_ns - foreign_ns[1])
        self.add(SHELL, taken_ns - started_ns + ended - published_ns)
        self.publications += publications
        self.last_ns = ended
        return ended

    def counts(self) -> list[int]:
        """Return the counts of :data:`COUNTS`, in order."""
        return [self.ticks, self.publications, self.deliveries, self.repeated_deliveries]

    def mark_window(self) -> None:
        """Begin the steady window now: later parts and counts are the run's steady ticks."""
        self.window = (monotonic_ns(), list(self.part_ns), self.counts())

    def describe_node(self, node: Any) -> None:
        """
        Keep the node's publishers and subscriptions, as ``(topic, message type)``.

        :param node: an rclpy node
        """
        def named(endpoint: Any) -> tuple[str, str]:
            kind = endpoint.msg_type
            return endpoint.topic_name, f"{kind.__module__.split('.')[0]}/{kind.__name__}"
        self.publishers = [named(publisher) for publisher in node.publishers]
        self.subscriptions = [named(subscription) for subscription in node.subscriptions]

    def foreign(self, function: Callable[[Any], None]) -> Callable[[Any], None]:
        """
        Return ``function`` (another node's code this node's ticks call) timed as foreign.

        Its time goes to :attr:`foreign_ns`, not to a part: it is the other node's, which
        times it in its own log (but for this node's own regions nested in it, which go to
        their parts as anywhere).

        :param function: the callable, of one argument
        :return: the timed callable
        """
        def timed(argument: Any) -> None:
            started, accounted = monotonic_ns(), self.accounted_ns
            function(argument)
            # less this node's own regions run inside it (a plant's sample delivered to the
            # controller, whose control, delivered back, the plant receives), in their parts
            took = monotonic_ns() - started - (self.accounted_ns - accounted)
            self.foreign_ns += took
            self.accounted_ns += took
        return timed

    def timed(self, function: Callable[[], None], part: int) -> Callable[[], None]:
        """
        Return ``function`` (a timer's callback) timed as ``part``.

        :param function: the callback
        :param part: an index into :data:`PARTS`
        :return: the timed callback
        """
        def timed() -> None:
            started, accounted = monotonic_ns(), self.accounted_ns
            function()
            self.close(part, started, accounted)
        return timed

    def timed_callback(self, callback: Callable[[Any], None], part: int,
                       time_of: Optional[Callable[[Any], Any]]) -> Callable[[Any], None]:
        """
        Return ``callback`` timed as ``part``, its messages counted as deliveries.

        A message whose ``time_of`` equals the previous one's is a repeated delivery (a
        re-published ``/clock`` time).

        :param callback: a subscription's callback
        :param part: an index into :data:`PARTS`
        :param time_of: what identifies a message's sample (its time); None for a callable
            another node calls in the process (:meth:`SampledNode.clock_locally`), whose
            arguments are no deliveries
        :return: the timed callback
        """
        def timed(message: Any) -> None:
            started, accounted = monotonic_ns(), self.accounted_ns
            if time_of is not None:
                stamp = time_of(message)
                if stamp == self._last_clock:
                    self.repeated_deliveries += 1
                else:
                    self._last_clock = stamp
                    self.deliveries += 1
            callback(message)
            self.close(part, started, accounted)
        return timed

    def time_clock(self, node: Any) -> None:
        """
        Time the node's ``/clock`` subscriptions (rclpy's time source) as clock handling.

        :param node: an rclpy node (one with ``use_sim_time`` has such a subscription)
        """
        for subscription in node.subscriptions:
            if subscription.topic_name == '/clock':
                subscription.callback = self.timed_callback(subscription.callback, CLOCK,
                                                            clock_time)

    def save_from(self, node: Any, path: Path, **metadata: float) -> bool:
        """
        Write the log of ``node`` as it is destroyed (:meth:`describe_node`, :meth:`save`).

        A log that cannot be written (its directory gone, a full disk) is named in the node's
        log, and the node's destruction goes on: the caller destroys the node either way.

        :param node: the rclpy node the log is of
        :param path: the file
        :param metadata: as for :meth:`save`
        :return: True if it was written
        """
        try:
            self.describe_node(node)
            self.save(path, **metadata)
        except OSError as error:
            node.get_logger().error(f'cannot write the timing log {path}: '
                                    f'{error.strerror or error}')
            return False
        return True

    def save(self, path: Path, **metadata: float) -> None:
        """
        Write the recorded ticks, the budget and ``metadata`` to a ``.npz`` file.

        :param path: the file
        :param metadata: scalars stored beside the arrays (rate, offsets, CPU time, ...)
        """
        n = self.count
        window = self.window or (0, [0] * len(PARTS), [0] * len(COUNTS))

        def endpoints(pairs: list[tuple[str, str]]) -> np.ndarray:
            return np.array(pairs, dtype=str).reshape(-1, 2)
        np.savez(path, started_ns=self.started_ns[:n], published_ns=self.published_ns[:n],
                 output=self.output[:n], used=self.used[:n], inputs=np.array(self.inputs),
                 output_name=np.array(self.output_name),
                 dropped=self.dropped, callback_cpu_ns=self.callback_cpu_ns,
                 parts=np.array(PARTS), part_ns=np.array(self.part_ns, dtype=np.int64),
                 counts=np.array(self.counts(), dtype=np.int64),
                 window_ns=np.array([window[0], self.last_ns], dtype=np.int64),
                 window_part_ns=np.array(window[1], dtype=np.int64),
                 window_counts=np.array(window[2], dtype=np.int64),
                 windowed=np.array(self.window is not None),
                 publishers=endpoints(self.publishers),
                 subscriptions=endpoints(self.subscriptions),
                 **{key: np.array(value) for key, value in metadata.items()})


def clock_time(message: Any) -> tuple[int, int]:
    """
    Return the time a ``rosgraph_msgs/Clock`` message carries.

    :param message: the message
    :return: ``(sec, nanosec)``
    """
    return message.clock.sec, message.clock.nanosec


def load(path: Path) -> dict[str, np.ndarray]:
    """
    Read a file written by :meth:`TickLog.save`.

    :param path: the file
    :return: its arrays by name
    """
    with np.load(path) as data:
        return {key: data[key] for key in data.files}
