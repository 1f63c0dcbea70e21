"""
One input topic of a sampled-data node: sample validation, hold, staleness, lockstep order.

A non-finite sample is discarded and counted; the last good value stays in use. In lockstep
mode every received sample (good or not) is queued, and the node takes exactly one per tick,
so the value used at tick ``k`` is always the producer's tick ``k - 1`` sample whatever the
order in which an executor delivers messages and runs timers. Outside lockstep the latest
good sample is used.
"""

from collections import deque
import math
from typing import Optional


class SampledInput:
    """
    Samples received on one topic.

    :param name: the topic name, for reports
    :param lockstep: queue every sample and hand out one per :meth:`take`
    """

    def __init__(self, name: str, lockstep: bool) -> None:
        self.name = name
        self.lockstep = lockstep
        #: samples received, good or not
        self.received = 0
        #: non-finite samples discarded
        self.rejected = 0
        #: the last rejected value, for reports
        self.last_rejected: Optional[float] = None
        #: arrival time (seconds) of the last good sample, None before the first
        self.last_good_time: Optional[float] = None
        self._current: Optional[float] = None
        self._queue: deque[Optional[float]] = deque()
        #: lockstep: whether the sample the last :meth:`take` consumed was good (not NaN)
        self.took_good = False
        #: the node that gives the samples by call in this process (fully qualified), None
        #: while a subscription takes them (``SampledNode.deliver_locally``)
        self.given_by: Optional[str] = None

    @property
    def value(self) -> Optional[float]:
        """Return the value in use: the last good sample taken, None before the first."""
        return self._current

    def offer(self, value: float, now: float) -> bool:
        """
        Receive a sample; return False if it was discarded as non-finite.

        :param value: the sample
        :param now: its arrival time in seconds
        :return: True if the sample is good
        """
        self.received += 1
        good = math.isfinite(value)
        if good:
            self.last_good_time = now
        else:
            self.rejected += 1
            self.last_rejected = value
        if self.lockstep:
            # A rejected sample keeps its place in the sequence: it is this tick's sample,
            # and taking it keeps the last good value.
            self._queue.append(value if good else None)
        elif good:
            self._current = value
        return good

    def ready(self) -> bool:
        """Return True if :meth:`take` has this tick's sample (always, outside lockstep)."""
        return not self.lockstep or bool(self._queue)

    def take(self) -> Optional[float]:
        """
        Return the value to use this tick (lockstep: consume the next queued sample).

        :return: the value, or None if no good sample has arrived yet
        """
        if self.lockstep and self._queue:
            sample = self._queue.popleft()
            self.took_good = sample is not None
            if sample is not None:
                self._current = sample
        return self._current

    def shift(self, seconds: float) -> None:
        """
        Move the arrival time by ``seconds``: the node's clock jumped by that much.

        :param seconds: the jump
        """
        if self.last_good_time is not None:
            self.last_good_time += seconds

    def age(self, now: float) -> float:
        """
        Return seconds since the last good sample arrived (infinite before the first).

        :param now: the current time in seconds
        :return: the age of the held value
        """
        if self.last_good_time is None:
            return math.inf
        return now - self.last_good_time
