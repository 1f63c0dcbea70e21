"""
Nodes of one process on one grid tick from one timer (``shared_timers``).

What is checked is the structure, not timing: how many timers the nodes hold and whose,
which ticks share a call and in what order, where the timer goes when its node leaves; the
ticks are waited for with bounded spins on wall-clock time.
"""

from direct_str_ros.nodes.shared_timers import SharedTimers
from direct_str_ros.nodes.tick_scheduler import TickScheduler
from direct_str_ros.tools.loop import build_loop
from helpers import spin_until
import pytest
import rclpy
from rclpy.clock import ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

MS = 1_000_000


def tick_timers(nodes) -> dict[str, int]:
    """Return how many tick timers (not a steady-clock report timer) each node holds."""
    return {node.get_name(): sum(timer.clock.clock_type != ClockType.STEADY_TIME
                                 for timer in node.timers) for node in nodes}


class Member:
    """A bare node whose scheduler records ``(name, time)`` in a log every member shares."""

    def __init__(self, ros, name: str, log: list, shared: SharedTimers, sim: bool = False):
        self.node = ros.node(Node(name, context=ros.context, parameter_overrides=[
            Parameter('use_sim_time', value=sim)]))
        self.ticks: list[int] = []

        def tick(now_ns: int) -> None:
            self.ticks.append(now_ns)
            log.append((name, now_ns))
        self.scheduler = TickScheduler(self.node, self.node.get_clock(), tick)
        self.scheduler.shared = shared


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_ticks_on_one_grid_run_in_turn_from_one_timer_with_one_time(ros, kind):
    shared, log = SharedTimers(), []
    a, b, c = (Member(ros, name, log, shared) for name in 'abc')
    members = (a, b, c)
    executor = ros.executor(*(member.node for member in members), kind=kind)
    try:
        a.scheduler.start(10 * MS, 0)
        b.scheduler.start(10 * MS, 10 * MS)  # the same phase, said otherwise
        c.scheduler.start(10 * MS, 3 * MS)
        assert all(member.scheduler.shares_timer for member in members)
        assert [(grid.period_ns, grid.offset_ns) for grid in shared.grids] == [
            (10 * MS, 0), (10 * MS, 3 * MS)]
        assert [grid.members for grid in shared.grids] == [
            [a.scheduler, b.scheduler], [c.scheduler]]
        assert tick_timers(member.node for member in members) == {'a': 1, 'b': 0, 'c': 1}
        spin_until(executor, lambda: min(len(member.ticks) for member in members) >= 6,
                   what='six ticks of each')
        assert a.ticks[:5] == b.ticks[:5]  # one read of the time for both
        on_grid_1 = [name for name, _ in log if name != 'c']
        assert on_grid_1[:10] == ['a', 'b'] * 5  # in the order they joined, every time
        assert not set(c.ticks) & set(a.ticks)  # c's own timer: other calls
        # the timer's node leaves: its timer goes to the next node on the grid, which ticks on
        a.scheduler.stop()
        assert not a.scheduler.started and b.scheduler.shares_timer
        assert shared.grids[0].owner is b.node
        assert tick_timers(member.node for member in members) == {'a': 0, 'b': 1, 'c': 1}
        a_ticks, b_ticks = len(a.ticks), len(b.ticks)
        spin_until(executor, lambda: len(b.ticks) >= b_ticks + 3, what="b's ticks on")
        assert len(a.ticks) == a_ticks
        # the last node leaves: the grid and its timer go
        b.scheduler.stop()
        assert [grid.members for grid in shared.grids] == [[c.scheduler]]
        assert tick_timers(member.node for member in members) == {'a': 0, 'b': 0, 'c': 1}
        # back on: a grid made again by the first to start, a new period a grid of its own
        b.scheduler.start(10 * MS, 0)
        a.scheduler.start(20 * MS, 0)
        assert [(grid.period_ns, grid.members) for grid in shared.grids] == [
            (10 * MS, [c.scheduler]), (10 * MS, [b.scheduler]), (20 * MS, [a.scheduler])]
        assert tick_timers(member.node for member in members) == {'a': 1, 'b': 1, 'c': 1}
    finally:
        for member in members:
            member.scheduler.stop()
    assert shared.grids == []
    assert tick_timers(member.node for member in members) == {'a': 0, 'b': 0, 'c': 0}
    with pytest.raises(KeyError, match='on no shared grid'):
        shared.leave(a.scheduler)


def test_the_order_of_the_ticks_is_the_nodes_places_however_often_they_join(ros):
    # a node that stops and starts again (a lifecycle reactivation, a period changed and
    # changed back) keeps its place: which samples a node takes at an instant depends on it
    shared, log = SharedTimers(), []
    members = [Member(ros, name, log, shared) for name in ('first', 'second', 'third')]
    for member in members:
        shared.place(member.node)
    first, second, third = members
    try:
        third.scheduler.start(10 * MS, 0)  # the grid made by the last node placed
        first.scheduler.start(10 * MS, 0)
        second.scheduler.start(10 * MS, 0)
        assert shared.grids[0].members == [m.scheduler for m in members]
        assert shared.grids[0].owner is third.node
        first.scheduler.stop()
        first.scheduler.start(10 * MS, 0)
        assert shared.grids[0].members == [m.scheduler for m in members]
        executor = ros.executor(*(member.node for member in members))
        spin_until(executor, lambda: len(first.ticks) >= 3, what='three ticks of the first')
        names = [name for name, _ in log]
        start = names.index('first')
        assert names[start:start + 6] == ['first', 'second', 'third'] * 2
    finally:
        for member in members:
            member.scheduler.stop()
    # a node never placed goes after the placed ones, in the order it first joined
    late = Member(ros, 'late', log, shared)
    try:
        late.scheduler.start(10 * MS, 0)
        first.scheduler.start(10 * MS, 0)
        assert shared.grids[0].members == [first.scheduler, late.scheduler]
    finally:
        late.scheduler.stop()
        first.scheduler.stop()


def test_ticks_leave_the_grid_they_joined_whatever_shared_says_now(ros):
    shared, other, log = SharedTimers(), SharedTimers(), []
    member = Member(ros, 'moved', log, shared)
    member.scheduler.start(10 * MS, 0)
    member.scheduler.shared = other  # read at the next start: it leaves `shared` then
    member.scheduler.start(10 * MS, 0)
    assert shared.grids == [] and [grid.members for grid in other.grids] == [
        [member.scheduler]]
    member.scheduler.shared = None
    member.scheduler.stop()
    assert other.grids == [] and not member.scheduler.started
    assert tick_timers([member.node]) == {'moved': 0}


def test_the_grid_timer_moves_when_its_node_is_destroyed_and_the_others_tick_on(ros):
    shared, log = SharedTimers(), []
    owner, other = Member(ros, 'owner', log, shared), Member(ros, 'other', log, shared)
    executor = ros.executor(owner.node, other.node)
    try:
        owner.scheduler.start(10 * MS, 0)
        other.scheduler.start(10 * MS, 0)
        owner.scheduler.stop()  # as SampledNode.destroy_node does, then the node goes
        executor.remove_node(owner.node)
        owner.node.destroy_node()
        assert shared.grids[0].owner is other.node
        ticks = len(other.ticks)
        spin_until(executor, lambda: len(other.ticks) >= ticks + 3, what="the other's ticks")
    finally:
        other.scheduler.stop()


def test_a_node_on_ros_time_keeps_a_timer_of_its_own(ros):
    # its clock is not the system's (use_sim_time: the time of /clock), so no shared timer
    shared, log = SharedTimers(), []
    wall, sim = Member(ros, 'wall', log, shared), Member(ros, 'sim', log, shared, sim=True)
    try:
        wall.scheduler.start(10 * MS, 0)
        sim.scheduler.start(10 * MS, 0)
        assert wall.scheduler.shares_timer and not sim.scheduler.shares_timer
        assert sim.scheduler.started
        assert [grid.members for grid in shared.grids] == [[wall.scheduler]]
        assert tick_timers([wall.node, sim.node]) == {'wall': 1, 'sim': 1}
    finally:
        wall.scheduler.stop()
        sim.scheduler.stop()


def loop_context(*parameters: str) -> Context:
    """Return a context initialized with ``-p`` parameters, as ``loop``'s command line gives."""
    context = Context()
    arguments = ['--ros-args', '-p', 'rate_hz:=100.0']
    for parameter in parameters:
        arguments += ['-p', parameter]
    rclpy.init(context=context, args=arguments)
    return context


def test_a_loop_process_ticks_from_two_timers_and_a_managed_controller_joins_when_active():
    context = loop_context('controller:autostart:=false', 'controller:tick_offset:=0.0025')
    nodes: dict = {}
    executor = None
    try:
        build_loop(context, nodes)
        from direct_str_ros.nodes.executors import create_executor
        executor = create_executor('events', context)
        for node in nodes.values():
            executor.add_node(node)
        controller = nodes['controller']
        first = nodes['reference_generator']
        shared = first._shared_timers
        # the generator, the model and the plant on one grid, in their data flow's order
        assert [node.shares_timer for node in nodes.values()] == [True, True, True, False]
        assert len(shared.grids) == 1 and shared.grids[0].owner is first
        assert tick_timers(nodes.values()) == {
            'reference_generator': 1, 'reference_model': 0, 'plant': 0, 'controller': 0}
        spin_until(executor, lambda: nodes['plant'].ticks >= 10, what='ten plant ticks')
        assert nodes['reference_generator'].ticks >= 10 and \
            nodes['reference_model'].ticks >= 10
        assert controller.ticks == 0  # unconfigured: no ticks, no timer
        controller.trigger_configure()
        controller.trigger_activate()
        assert controller.shares_timer  # its phase's grid, of its own
        assert [grid.offset_ns for grid in shared.grids] == [0, 2_500_000]
        assert shared.grids[1].owner is controller
        spin_until(executor, lambda: controller.ticks >= 10, what='ten controller ticks')

        # use_sim_time switched on: the node's clock is no longer the system's, so the
        # controller leaves the shared grid for a timer of its own; off again, it comes back
        def tick_clocks():
            return [timer.clock.clock_type for timer in controller.timers
                    if timer.clock.clock_type != ClockType.STEADY_TIME]
        controller.set_parameters([Parameter('use_sim_time', value=True)])
        assert not controller.shares_timer and len(shared.grids) == 1
        assert tick_clocks() == [ClockType.ROS_TIME]  # its own, on the node clock
        controller.set_parameters([Parameter('use_sim_time', value=False)])
        assert controller.shares_timer and shared.grids[1].owner is controller
        assert tick_clocks() == [ClockType.SYSTEM_TIME]  # the grid's, none of its own
        controller.trigger_deactivate()
        assert not controller.shares_timer and len(shared.grids) == 1
        assert tick_timers([controller]) == {'controller': 0}
        # a new period: the plant leaves its grid for one of its own, the others tick on
        nodes['plant'].set_parameters([Parameter('rate_hz', value=50.0)])
        assert [grid.period_ns for grid in shared.grids] == [10_000_000, 20_000_000]
        assert [grid.members for grid in shared.grids][1] == [nodes['plant']._scheduler]
        ticks = nodes['reference_model'].ticks
        spin_until(executor, lambda: nodes['reference_model'].ticks >= ticks + 5,
                   what="the model's ticks on")
    finally:
        if executor is not None:
            executor.shutdown()
        for node in reversed(list(nodes.values())):
            node.destroy_node()
        context.try_shutdown()
    assert shared.grids == []  # every node left as it was destroyed
