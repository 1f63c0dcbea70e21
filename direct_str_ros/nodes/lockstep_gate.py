"""
When a lockstep tick may run: its time has come and every input has delivered its sample.

In lockstep mode tick ``k``'s time coming only *arms* the gate; the tick runs once every
input has the producer's tick ``k - 1`` sample queued (:meth:`SampledInput.ready`), which may
be at once or at a later sample's arrival. So the value used at tick ``k`` never depends on
the order in which an executor runs callbacks. No rclpy here: the gate is
plain logic, unit-tested on its own.
"""

from typing import Optional, Sequence

from direct_str_ros.nodes.sampled_input import SampledInput


class LockstepGate:
    """
    Holds an armed tick until its inputs are ready.

    :param inputs: the node's inputs (in lockstep mode, each queues its samples)
    """

    def __init__(self, inputs: Sequence[SampledInput]) -> None:
        self._inputs = tuple(inputs)
        self._pending_ns: Optional[int] = None
        #: ticks armed while the previous one still waited for inputs
        self.overruns = 0

    @property
    def pending(self) -> bool:
        """Return True while an armed tick waits for inputs."""
        return self._pending_ns is not None

    def arm(self, now_ns: int) -> bool:
        """
        Arm the tick at ``now_ns`` (its time has come).

        :param now_ns: the tick's time, node clock nanoseconds
        :return: True if the previous tick was still waiting (an overrun: it is replaced)
        """
        overrun = self._pending_ns is not None
        if overrun:
            self.overruns += 1
        self._pending_ns = now_ns
        return overrun

    def disarm(self) -> None:
        """Drop the armed tick, if any: the node stopped ticking (it runs when next armed)."""
        self._pending_ns = None

    def release(self, first: bool) -> Optional[int]:
        """
        Return the armed tick's time if it may run now, and disarm; else None.

        :param first: True for the node's first tick, which has no inputs of tick 0 to wait for
        :return: the tick's time, or None if nothing is armed or an input is not ready
        """
        if self._pending_ns is None:
            return None
        if not first and not all(sampled.ready() for sampled in self._inputs):
            return None
        now_ns, self._pending_ns = self._pending_ns, None
        return now_ns

    def waiting_for(self) -> list[str]:
        """
        Return the inputs whose sample the armed tick still waits for.

        :return: topic names
        """
        return [sampled.name for sampled in self._inputs if not sampled.ready()]
