"""
One timer per grid for the sampled-data nodes of one process, not one timer per node.

Nodes on wall-clock time in one process (``loop``, the benchmark's loops in one process)
that tick with the same period and phase tick at the same instants, yet each has a timer
of its own, and the executor wakes, takes and dispatches one timer event per node and
period: about 35 us each on this project's VM, so 32 bare timers at 500 Hz (eight loops'
nodes) took 0.56 CPU s/s of their process with no work at all (issue 16's fleet control).
With :func:`share_timers` they tick from one timer per grid: at each of its instants the
grid's timer calls the tick of every node on it in turn, in the order they joined, with the
time read once (so a loop's reference generator, reference model and plant tick in that
order at the same instant, and its controller from the timer of its own phase).

A node joins when its ticks start on wall-clock time and leaves when they stop (a lifecycle
deactivation, a new period, a jump of its clock, the node destroyed), and a node whose clock
runs on ROS time (``use_sim_time``) keeps a timer of its own (a lockstep node's ticks come
from its clock, not from a timer). The grid's timer is made as a node's own is
(:class:`~direct_str_ros.nodes.tick_scheduler.TickScheduler`: on the grid however late its
callbacks run) on the system clock, which is what a ROS clock reads while ROS time is off,
and it belongs to the node of the first tick on the grid (an rclpy timer is a node's); when
that node leaves, the timer is made again on the next one's, on the same grid.

For nodes that one single-threaded executor spins (the package's two executors are): the
shared ticks then run one at a time, as the nodes' own timer callbacks did.
"""

from typing import Any, Callable, Optional, Sequence

from direct_str_ros.nodes.tick_scheduler import TickScheduler
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

#: What a node's tick is called with: the grid's time, nanoseconds.
Tick = Callable[[int], None]


class SharedGrid:
    """
    The ticks of the nodes on one grid, called in turn from one timer.

    :param period_ns: the grid's period
    :param offset_ns: the grid's phase
    """

    def __init__(self, period_ns: int, offset_ns: int) -> None:
        self.period_ns = period_ns
        self.offset_ns = offset_ns
        self._members: dict[Any, tuple[Node, Tick]] = {}
        self._ticks: tuple[Tick, ...] = ()
        self._owner: Any = None
        self._timer: Any = None
        self._clock = Clock(clock_type=ClockType.SYSTEM_TIME)

    @property
    def members(self) -> list[Any]:
        """Return the grid's members, in the order their ticks run."""
        return list(self._members)

    @property
    def owner(self) -> Optional[Node]:
        """Return the node the grid's timer belongs to (None once the grid is empty)."""
        return None if self._owner is None else self._members[self._owner][0]

    def add(self, member: Any, node: Node, tick: Tick) -> None:
        """
        Put a member's tick on the grid, after those already on it.

        :param member: what leaves it again (a node's scheduler)
        :param node: the member's node (the timer's, if it is the first)
        :param tick: called at each of the grid's instants with its time
        """
        self._members[member] = (node, tick)
        self._ticks = tuple(tick for _, tick in self._members.values())
        if self._timer is None:
            self._start(member)

    def remove(self, member: Any) -> None:
        """
        Take a member's tick off the grid (its timer moves if it was its node's).

        Once the context is shut down (the nodes destroyed one by one) the timer goes with
        its node and no other is made.

        :param member: as given to :meth:`add`
        """
        del self._members[member]
        self._ticks = tuple(tick for _, tick in self._members.values())
        if member is self._owner:
            self._timer.stop()
            self._timer = self._owner = None
            following = next(iter(self._members), None)
            # (not once the context is shut down: the nodes are being destroyed, nothing spins)
            if following is not None and self._members[following][0].context.ok():
                self._start(following)

    def _start(self, member: Any) -> None:
        self._owner = member
        self._timer = TickScheduler(self._members[member][0], self._clock, self._run)
        self._timer.start(self.period_ns, self.offset_ns)

    def _run(self, now_ns: int) -> None:
        for tick in self._ticks:  # (the members' ticks catch their own failures)
            tick(now_ns)


class SharedTimers:
    """The shared grids of the nodes of one process, one per period and phase."""

    def __init__(self) -> None:
        self._grids: dict[tuple[int, int], SharedGrid] = {}

    @property
    def grids(self) -> list[SharedGrid]:
        """Return the grids with a member, in the order they were made."""
        return list(self._grids.values())

    def join(self, member: Any, node: Node, tick: Tick, period_ns: int,
             offset_ns: int) -> None:
        """
        Put a member's ticks on the shared grid of a period and phase (made if there is none).

        :param member: what leaves it again (a node's scheduler)
        :param node: the member's node
        :param tick: called at each of the grid's instants with its time
        :param period_ns: the period
        :param offset_ns: the phase
        """
        key = (period_ns, offset_ns % period_ns)
        grid = self._grids.get(key)
        if grid is None:
            grid = self._grids[key] = SharedGrid(period_ns, offset_ns % period_ns)
        grid.add(member, node, tick)

    def leave(self, member: Any) -> None:
        """
        Take a member's ticks off its grid (a grid left empty goes with its timer).

        :param member: as given to :meth:`join`
        :raises KeyError: if it is on no grid
        """
        for key, grid in self._grids.items():
            if member in grid.members:
                grid.remove(member)
                if not grid.members:
                    del self._grids[key]
                return
        raise KeyError(f'{member!r}: on no shared grid')


def share_timers(nodes: Sequence[Any]) -> SharedTimers:
    """
    Have the wall-clock ticks of ``nodes`` come from one timer per grid (see above).

    Call it once the nodes are made, before they spin, with nodes that one executor will
    spin; a node not started yet (a managed controller) joins when its ticks start.

    :param nodes: sampled-data nodes of this process
        (:meth:`~direct_str_ros.nodes.sampled_node.SampledNode.share_timer`), in the order
        their ticks are to run at an instant they share
    :return: the shared timers
    """
    shared = SharedTimers()
    for node in nodes:
        node.share_timer(shared)
    return shared
