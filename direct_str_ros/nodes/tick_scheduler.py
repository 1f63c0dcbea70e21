"""
Ticks on a grid: ``k * period + tick_offset`` of the node clock, wherever callbacks run late.

Outside lockstep a node's first tick waits for the next grid point, so nodes in separate
processes tick at the same instants (and a controller can be phased just after the plant).
One rcl timer holds the grid (:meth:`TickScheduler.start`): rcl moves a timer's next call by
exactly a period from the last one's due time, so a late callback delays that tick only,
never the grid; what the grid's phase could still be off by is the moment the timer is made,
checked against :func:`align_tolerance_ns`.

In lockstep the clock itself is the grid (:meth:`TickScheduler.follow`): the tick runs in the
clock's own update, from a jump callback on every advance of simulated time, where a timer
would make rcl's timer machinery wake, queue an event and dispatch it once per tick and node
(a quarter of a lockstep tick's cost, measured for issue 16). The lockstep clock publishes
the ticks one period apart, so a tick runs when the time is exactly the next due instant,
none for a time published again, and any other time (a jump past the due instant, back
before the last tick, or between two ticks) is foreign: another publisher of ``/clock``, a
new lockstep clock or one of another rate, or a node that joined a run under way; it runs no
tick, moves nothing, and is handed to ``on_foreign`` (:func:`foreign_reason` tells which);
the next due instant, when the lockstep clock sends it, runs as if nothing had come between.
A node resumed after a pause goes on from its own last tick (:meth:`TickScheduler.follow`).
It follows ROS time only: while ROS time is off (``use_sim_time`` false, which lockstep
refuses) no tick runs. The arithmetic is in plain functions, unit-tested without ROS.

Nodes of one process on one grid can share one timer instead (:attr:`TickScheduler.shared`,
:mod:`.shared_timers`): on wall-clock time their ticks are then called in turn from the
grid's timer, with its time.
"""

import math
from typing import Any, Callable, Optional

from direct_str_ros.core.sample_period import seconds
from rclpy.clock import Clock, ClockChange, ClockType, JumpHandle, JumpThreshold
from rclpy.constants import S_TO_NS
from rclpy.duration import Duration
from rclpy.node import Node

#: A timer's grid may be made this far past the node's (1% of the period, at least 50 us:
#: a stall while it is made), else it is made again, up to MAX_ALIGN_ATTEMPTS times; so nodes
#: phased against each other keep their phases within that much.
ALIGN_TOLERANCE_NS = 50_000
ALIGN_TOLERANCE = 0.01
MAX_ALIGN_ATTEMPTS = 10
#: What a lockstep node's clock calls it for: every change of its time while ROS time is on,
#: forward or back, and ROS time switched on or off.
ADVANCES = JumpThreshold(min_forward=Duration(nanoseconds=1),
                         min_backward=Duration(nanoseconds=-1), on_clock_change=True)
#: What a jump that is an advance of ROS time (not ROS time switched on or off) says.
NO_CHANGE = ClockChange.ROS_TIME_NO_CHANGE


def guard_clock_messages(node: Node, on_unreadable: Callable[[Any, Exception], None]) -> None:
    """
    Have the node's time source drop a ``/clock`` message it cannot read, instead of failing.

    rclpy's ``TimeSource.clock_callback`` turns ``/clock`` into a ``Time``, which refuses a
    negative time with a ``ValueError``; raised in the executor, it ends the node's process
    (``ros2 topic pub /clock rosgraph_msgs/Clock "{clock: {sec: -5}}"`` did). The node's
    time source reads each message through a guard that hands a message with a negative
    ``sec`` (the one value rclpy cannot read: ``nanosec`` is unsigned, ``sec`` a 32-bit
    integer) and the error rclpy would raise to ``on_unreadable``, and changes no clock.
    The time source's subscription (made when ``use_sim_time`` is true, at the node's start
    or later) calls the guard: the one made already is given it as its callback.

    :param node: the node, its time source attached
    :param on_unreadable: called with the message and what rclpy raised
    """
    source = node._time_source
    read = source.clock_callback  # (rclpy's bound method)

    def guarded(message: Any) -> None:
        if message.clock.sec < 0:  # what rclpy's Time refuses (nanosec is unsigned)
            on_unreadable(message, ValueError('Seconds value must not be negative'))
            return
        read(message)  # (whatever its jump callbacks raise is theirs: not caught here)
    source.clock_callback = guarded  # what the time source subscribes with from now on
    if source._clock_sub is not None:  # subscribed with rclpy's own already: it calls this
        source._clock_sub.callback = guarded  # (every executor reads it at each message)


def grid_wait_ns(now_ns: int, offset_ns: int, period_ns: int) -> int:
    """
    Return the nanoseconds from ``now_ns`` to the next grid point (0 if on one).

    :param now_ns: the current time
    :param offset_ns: the grid's phase
    :param period_ns: the grid's period
    :return: the wait, in ``[0, period_ns)``
    """
    return (offset_ns - now_ns) % period_ns


def foreign_reason(now_ns: int, due_ns: int, period_ns: int) -> str:
    """
    Say what can have sent a lockstep node a time that is not its next tick's.

    :param now_ns: the time /clock carried
    :param due_ns: the node's next tick then
    :param period_ns: the node's period
    :return: the reason, for the node's log
    """
    if now_ns < due_ns - period_ns:  # before the last tick
        return ('it went back: another publisher of /clock, or a new lockstep_clock (a new run '
                'needs new nodes: these hold the state its last run ended in)')
    if (now_ns - due_ns) % period_ns:
        return (f"it is off this node's grid (a period of {seconds(period_ns):.9g} s): another "
                'publisher of /clock, or a lockstep_clock of another rate_hz')
    ahead = (now_ns - due_ns) // period_ns
    return (f"it is {ahead} tick{'s' if ahead > 1 else ''} ahead: another publisher of /clock, "
            'or this node joined a run already under way (restarted? start the run again)')


def timer_seconds(nanoseconds: int) -> float:
    """
    Return the float seconds rclpy's ``create_timer`` turns into exactly ``nanoseconds``.

    rclpy truncates ``seconds * 1e9`` to an integer, so the nearest float to a duration can
    come out a nanosecond short (4,166,667 ns, 240 Hz, does); the next float up does not.

    :param nanoseconds: the duration
    :return: seconds
    """
    value = seconds(nanoseconds)
    while int(value * S_TO_NS) < nanoseconds:
        value = math.nextafter(value, math.inf)
    return value


def align_tolerance_ns(period_ns: int) -> float:
    """
    Return how far past the node's grid a timer's grid may be made and still count as on it.

    :param period_ns: the period
    :return: nanoseconds
    """
    return max(ALIGN_TOLERANCE_NS, ALIGN_TOLERANCE * period_ns)


class TickScheduler:
    """
    Owns a node's ticks and calls ``on_tick(now_ns)`` at every grid point, with the time.

    :param node: the node whose timers it creates
    :param clock: the node clock the grid is on
    :param on_tick: called at each tick with the clock's time then, nanoseconds
    :param on_foreign: while it follows the clock, called with ``(time, due)`` for a time
        that is neither the next due instant nor the last tick's (no tick runs), nanoseconds
    """

    def __init__(self, node: Node, clock: Clock, on_tick: Callable[[int], None],
                 on_foreign: Optional[Callable[[int, int], None]] = None) -> None:
        self._node = node
        self._clock = clock
        self._on_tick = on_tick
        self._on_foreign = on_foreign
        self._timer = None
        self._advances: Any = None  # the jump callback of follow()
        self._following = False  # follow() ticks on the clock's advances
        self._by_call = False  # the advances come by call (take_time_by_call)
        #: while following: the clock's time (kept from each jump's change, which rcl computes
        #: as the new time less the old) and whether ROS time is on (kept from the switches)
        self._clock_ns = 0
        self._ros_time = False
        self._period_ns = 0  # follow()'s
        self._due_ns = self._last_ns = 0
        # the clock's own read, without the rclpy Time that Clock.now builds around it (1.3 us
        # a read instead of 5.4 us, measured; several reads a tick); the clock keeps it alive
        self._get_now = clock.handle.get_now
        #: the timers this scheduler's ticks share with other nodes' on wall-clock time
        #: (:class:`~direct_str_ros.nodes.shared_timers.SharedTimers`; None: a timer of its
        #: own). Read by :meth:`start`: set it before, or start again.
        self.shared: Any = None
        self._joined_to: Any = None  # the shared timers ticking it now (left from there)

    @property
    def started(self) -> bool:
        """Return True once :meth:`start` or :meth:`follow` has been called (until stopped)."""
        return self._timer is not None or self._following or self._joined_to is not None

    @property
    def shares_timer(self) -> bool:
        """Return True while the ticks come from a timer shared with other nodes."""
        return self._joined_to is not None

    def now_ns(self) -> int:
        """
        Return the clock's time, nanoseconds; while it follows the clock, the lockstep time.

        While it follows the clock (:meth:`follow`) and ROS time is on, every change of the
        time comes through its callback, so this returns the last tick's time (or the time
        it began following at) and reads nothing (a read builds an rclpy ``Time``: a few
        microseconds, several times a tick). A foreign time does not move it: a sample
        arriving then is stamped with the run's time, not the outsider's. Otherwise it reads
        the clock (its nanoseconds, no ``Time``).

        :return: the time
        """
        if self._following and self._ros_time:
            return self._last_ns
        return self._get_now().nanoseconds

    def start(self, period_ns: int, offset_ns: int) -> None:
        """
        (Re)start the ticks with a period and phase, from the next point of the grid.

        One periodic timer does it: created with the wait to the next grid point as its
        period, then given the period itself, which rcl applies from that first call on (it
        moves a timer's next call by the period at each call, from the call's due time, not
        from when it ran). So the grid is the instant the timer was made plus the wait, however
        late its callbacks run; a timer made from a callback instead starts its grid at that
        callback's lateness. The one error left, the time between reading the clock and rcl
        making the timer, is checked and the timer made again if a stall put it past
        :func:`align_tolerance_ns` (up to :data:`MAX_ALIGN_ATTEMPTS` times).

        With :attr:`shared` set and the clock on the system's time (not ROS time), the ticks
        join the shared timer of their grid instead, made so by the first node on it.

        :param period_ns: the period
        :param offset_ns: the phase of the grid
        """
        self._cancel()
        if self.shared is not None and self._on_system_time():
            self.shared.join(self, self._node, self._on_tick, period_ns, offset_ns)
            self._joined_to = self.shared
            return
        for attempt in range(1, MAX_ALIGN_ATTEMPTS + 1):
            now_ns = self._read()
            due_ns = now_ns + (grid_wait_ns(now_ns, offset_ns, period_ns) or period_ns)
            timer = self._node.create_timer(timer_seconds(due_ns - now_ns), self._on_timer,
                                            clock=self._clock)
            timer.timer_period_ns = period_ns
            self._timer = timer
            # rcl's due time is its clock's time when asked plus the time until the call: at
            # most the clock read just after plus that (under ROS time, still, exactly)
            until_ns = timer.time_until_next_call()
            error_ns = self._read() + until_ns - due_ns
            if error_ns <= align_tolerance_ns(period_ns):
                return
            if attempt == MAX_ALIGN_ATTEMPTS:
                self._node.get_logger().warning(
                    f'ticks {error_ns / 1e3:.0f} us past their grid point: the machine '
                    f'stalled each of the {MAX_ALIGN_ATTEMPTS} times their timer was made')
                return
            self._cancel()

    def follow(self, period_ns: int, last_ns: Optional[int] = None) -> None:
        """
        (Re)start the ticks on the clock's own advances (lockstep), a period after ``last_ns``.

        ``on_tick`` runs inside the clock's update (rclpy's ``/clock`` callback) when the time
        is the next due instant, the first a period after ``last_ns`` (at once if the clock
        is there already); the last tick's time published again runs nothing. Any other
        time is foreign (the lockstep clock sends no other): it runs no tick and moves no due
        instant, and goes to ``on_foreign``. ROS time switched on or off starts the period
        again from the time then (no tick runs until it is on again).

        :param period_ns: the period
        :param last_ns: the time of the last tick on the node's grid (a node resumed after a
            pause goes on from its own ticks, whatever time /clock carries then); default:
            the clock's time now
        """
        self._cancel()
        self._period_ns = period_ns
        now_ns = self._clock_ns = self._read()
        self._ros_time = self._clock.ros_time_is_active
        self._begin_period(now_ns if last_ns is None else last_ns)
        # A jump callback sees every change of a ROS clock's time (ADVANCES' thresholds) with
        # rcl's own record of it: the change of time, and ROS time switched on or off. Made
        # as rclpy's create_jump_callback makes it, less the shim that turns that record into
        # a TimeJump and a Duration, and the clock read the time would then need, at every
        # tick of every node. (None when the advances come by call.)
        self._following = True
        if not self._by_call:
            self._advances = JumpHandle(clock=self._clock, threshold=ADVANCES,
                                        pre_callback=None, post_callback=self._on_advance)
        if now_ns == self._due_ns and self._ros_time:
            # the clock already carries the next tick's time (a lockstep clock waiting for
            # this node's sample publishes it again, which changes no time): due now
            self._tick_at(now_ns)

    def take_time_by_call(self) -> Callable[[int], None]:
        """
        From now on take the clock's advances from calls instead of a jump callback on it.

        For a clock that only the caller sets (a lockstep clock giving a node of its process
        the time, :meth:`SampledNode.clock_locally`): the caller sets the clock, then calls
        the returned function with the time, which, while the scheduler follows the clock,
        does what the jump callback does for an advance (:meth:`_arrive`): the tick if it is
        the due instant, nothing for the last tick's time, ``on_foreign`` for any other.
        That saves rcl's call back into Python at every change of the clock (2 us a node and
        tick, measured). ROS time is then taken to stay on (lockstep refuses a switch of
        ``use_sim_time``).

        :return: what takes each new time, nanoseconds
        """
        self._by_call = True
        if self._advances is not None:
            self._advances.unregister()
            self._advances = None
        return self._given

    def stop(self) -> None:
        """Stop the ticks (:meth:`start` or :meth:`follow` starts them again)."""
        self._cancel()

    def _given(self, now_ns: int) -> None:
        """Take the clock's new time, given by call (:meth:`take_time_by_call`)."""
        if not self._following or now_ns == self._clock_ns:
            return  # (the same time again: no change of the clock, as for a jump callback)
        self._clock_ns = now_ns
        self._arrive(now_ns)

    def _on_advance(self, jump: dict[str, Any]) -> None:
        if jump['clock_change'] != NO_CHANGE:  # switched on or off: read what the clock says
            now_ns = self._clock_ns = self._read()
            self._ros_time = self._clock.ros_time_is_active
            self._begin_period(now_ns)
            return
        now_ns = self._clock_ns = self._clock_ns + jump['delta']
        if now_ns != self._due_ns and now_ns != self._last_ns:  # (rare: read what it says,
            now_ns = self._clock_ns = self._read()  # in case a jump was never reported)
        self._arrive(now_ns)

    def _arrive(self, now_ns: int) -> None:
        """Act on the clock's new time: the tick if due, nothing if the last, else foreign."""
        if now_ns == self._due_ns:
            self._tick_at(now_ns)
        elif now_ns != self._last_ns and self._on_foreign is not None:
            self._on_foreign(now_ns, self._due_ns)

    def _tick_at(self, now_ns: int) -> None:
        """Run the tick due at ``now_ns``; the next is due a period later."""
        self._begin_period(now_ns)
        self._on_tick(now_ns)

    def _begin_period(self, now_ns: int) -> None:
        """Count a period from ``now_ns``: the next tick is due a period later."""
        self._last_ns, self._due_ns = now_ns, now_ns + self._period_ns

    def _on_timer(self) -> None:
        self._on_tick(self._read())

    def _read(self) -> int:
        return self._get_now().nanoseconds

    def _on_system_time(self) -> bool:
        """Tell whether the clock reads the system's time (a ROS clock while ROS time is off)."""
        clock = self._clock
        return clock.clock_type == ClockType.SYSTEM_TIME or (
            clock.clock_type == ClockType.ROS_TIME and not clock.ros_time_is_active)

    def _cancel(self) -> None:
        joined, self._joined_to = self._joined_to, None
        if joined is not None:  # (where it joined, whatever `shared` says now)
            joined.leave(self)
        timer: Optional[object] = self._timer
        if timer is not None:
            self._node.destroy_timer(timer)
            self._timer = None
        if self._advances is not None:
            self._advances.unregister()
            self._advances = None
        self._following = False
