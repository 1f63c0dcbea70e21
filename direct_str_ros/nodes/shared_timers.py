"""
One timer per grid for the sampled-data nodes of one process, not one timer per node.

Nodes on wall-clock time in one process (``loop``, the benchmark's loops in one process)
that tick with the same period and phase tick at the same instants, yet each has a timer
of its own, and the executor wakes, takes and dispatches one timer event per node and
period: about 35 us each on this project's VM, so 32 bare timers at 500 Hz (eight loops'
nodes) took 0.56 CPU s/s of their process with no work at all (issue 16's fleet control).
With :func:`share_timers` they tick from one timer per grid: at each of its instants the
grid's timer calls the tick of every node on it in turn, with the time read once, in the
order of the nodes' places, which is the order given to :func:`share_timers` (a loop's
reference generator, reference model, plant, controller) whenever each joins or joins
again: so on a grid they share, each node takes what the nodes before it published at
that instant, by call, and a node's place does not depend on its history (a lifecycle
reactivation, a period changed and changed back).

A node joins when its ticks start on wall-clock time and leaves when they stop (a lifecycle
deactivation, a new period, a jump of its clock, the node destroyed), and a node whose clock
runs on ROS time (``use_sim_time``) keeps a timer of its own (a lockstep node's ticks come
from its clock, not from a timer). The grid's timer is made as a node's own is
(:class:`~direct_str_ros.nodes.tick_scheduler.TickScheduler`: on the grid however late its
callbacks run) on the system clock, which is what a ROS clock reads while ROS time is off,
and it belongs to the node of the first tick on the grid (an rclpy timer is a node's); when
that node leaves, the timer is made again on the next one's, on the same grid (as the
nodes are destroyed one by one, until the context is shut down, each time: a few timers
made at the end, which nothing spins).

For nodes that one single-threaded executor spins (the package's two executors are): the
shared ticks then run one at a time, as the nodes' own timer callbacks did. A tick that
raises ends that instant's calls (a sampled-data node's tick catches its own failures).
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
    :param rank: a node's place in the order of the ticks (lower first)
    """

    def __init__(self, period_ns: int, offset_ns: int,
                 rank: Callable[[Node], int]) -> None:
        self.period_ns = period_ns
        self.offset_ns = offset_ns
        self._rank = rank
        self._members: dict[Any, tuple[Node, Tick]] = {}
        self._ticks: tuple[tuple[Any, Tick], ...] = ()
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
        Put a member's tick on the grid, in its node's place (see :class:`SharedTimers`).

        :param member: what leaves it again (a node's scheduler)
        :param node: the member's node (the timer's, if it is the first)
        :param tick: called at each of the grid's instants with its time
        """
        members = self._members
        members[member] = (node, tick)
        self._members = dict(sorted(members.items(), key=lambda item: self._rank(item[1][0])))
        self._ticks = tuple((each, tick) for each, (_, tick) in self._members.items())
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
        self._ticks = tuple((each, tick) for each, (_, tick) in self._members.items())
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
        members = self._members
        for member, tick in self._ticks:
            if member in members:  # (not one that left during this instant's calls)
                tick(now_ns)


class SharedTimers:
    """
    The shared grids of the nodes of one process, one per period and phase.

    The ticks of a grid run in the order of the nodes' places: the order they were given
    to :meth:`place` (:func:`share_timers` gives every node its place first), then, for a
    node never placed, the order it first joined.
    """

    def __init__(self) -> None:
        self._grids: dict[tuple[int, int], SharedGrid] = {}
        self._places: dict[Node, int] = {}

    def place(self, node: Node) -> int:
        """
        Return a node's place in the order of the ticks, giving it the next if it has none.

        :param node: the node
        :return: its place (lower ticks first)
        """
        return self._places.setdefault(node, len(self._places))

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
            grid = self._grids[key] = SharedGrid(period_ns, offset_ns % period_ns, self.place)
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
    for node in nodes:  # (every place first: a node joins as share_timer starts its ticks)
        shared.place(node)
    for node in nodes:
        node.share_timer(shared)
    return shared
