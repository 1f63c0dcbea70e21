"""The controller as a managed node: every transition through the lifecycle services."""

from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.tools.processes import start_node, stop
from helpers import advance_clock, Driver, sim_params, spin_until
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState

INPUTS = ('reference', 'plant_output', 'model_output')


class Managed:
    """A controller with autostart off, a driver feeding it, and lifecycle clients."""

    def __init__(self, ros, **parameters):
        self.node = ros.node(ControllerNode(context=ros.context, parameter_overrides=sim_params(
            rate_hz=100.0, safe_control=0.25, excitation_threshold=0.0, **parameters)))
        self.driver = ros.node(Driver(ros.context, publish_to=INPUTS, listen_to=('control',)))
        self.executor = ros.executor(self.node, self.driver)
        self.change = self.driver.create_client(ChangeState, '/controller/change_state')
        self.get = self.driver.create_client(GetState, '/controller/get_state')
        spin_until(self.executor, lambda: self.change.service_is_ready() and
                   self.get.service_is_ready(), what='the lifecycle services')
        self.k = 0

    def state(self) -> int:
        future = self.get.call_async(GetState.Request())
        spin_until(self.executor, future.done, what='get_state')
        return future.result().current_state.id

    def transition(self, transition_id: int) -> bool:
        future = self.change.call_async(ChangeState.Request(
            transition=Transition(id=transition_id)))
        spin_until(self.executor, future.done, what='change_state')
        return future.result().success

    def advance(self) -> int:
        """Feed inputs, advance the clock one period; return how many controls arrived."""
        for topic, value in zip(INPUTS, (1.0, 0.7, 0.5)):  # r, y, y_m: an error to adapt on
            self.driver.publish(topic, value)
        before = len(self.driver.received['control'])
        self.k += 1
        for _ in range(30):
            self.driver.publish_time(self.k * 10_000_000)
            self.executor.spin_once(timeout_sec=0.01)
        return len(self.driver.received['control']) - before


def test_autostart_makes_it_active_at_once(ros):
    node = ros.node(ControllerNode(context=ros.context, parameter_overrides=sim_params()))
    driver = ros.node(Driver(ros.context))
    executor = ros.executor(node, driver)
    client = driver.create_client(GetState, '/controller/get_state')
    spin_until(executor, client.service_is_ready, what='get_state')
    future = client.call_async(GetState.Request())
    spin_until(executor, future.done, what='the state')
    assert future.result().current_state.id == State.PRIMARY_STATE_ACTIVE
    advance_clock(executor, driver, node, 10_000_000)
    assert node.ticks == 1


def test_every_transition_through_the_lifecycle_services(ros):
    loop = Managed(ros, autostart=False)
    assert loop.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert loop.advance() == 0  # unconfigured: silent
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.state() == State.PRIMARY_STATE_INACTIVE
    assert loop.advance() == 0  # configured, not active: no ticks
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    assert loop.state() == State.PRIMARY_STATE_ACTIVE
    spin_until(loop.executor, lambda: loop.advance() > 0, what='ticks once active')
    for _ in range(3):
        loop.advance()
    adapted = loop.node.gains
    assert adapted != (0.0, 0.0)
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)
    assert loop.state() == State.PRIMARY_STATE_INACTIVE
    spin_until(loop.executor, lambda: loop.driver.received['control'][-1] == 0.25,
               what='safe_control at deactivation')
    assert loop.advance() == 0 and loop.node.gains == adapted  # held, no ticks
    assert loop.transition(Transition.TRANSITION_CLEANUP)
    assert loop.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert loop.node.gains == (0.0, 0.0)  # back to the initial gains
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    spin_until(loop.executor, lambda: loop.advance() > 0, what='ticks again')
    assert loop.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert loop.state() == State.PRIMARY_STATE_FINALIZED
    assert loop.advance() == 0


def test_a_bad_parameter_fails_the_configure_transition_and_it_stays_unconfigured(ros):
    loop = Managed(ros, autostart=False, gamma_y=-1.0)  # read at configure, not before
    assert not loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert loop.advance() == 0


def test_a_managed_controller_process_waits_unconfigured_and_follows_the_services(
        ros, processes):
    process = start_node('controller', '-p', 'autostart:=false', '-r', '__ns:=/managed')
    processes.append(process)
    driver = ros.node(Driver(ros.context, listen_to=('/managed/control',)))
    executor = ros.executor(driver)
    change = driver.create_client(ChangeState, '/managed/controller/change_state')
    get = driver.create_client(GetState, '/managed/controller/get_state')
    spin_until(executor, lambda: change.service_is_ready() and get.service_is_ready(),
               timeout=60.0, what='the lifecycle services of the process')
    for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
        future = change.call_async(ChangeState.Request(transition=Transition(id=transition)))
        spin_until(executor, future.done, what='the transition')
        assert future.result().success
    spin_until(executor, lambda: len(driver.received['/managed/control']) > 10,
               timeout=60.0, what='the active controller to publish')
    assert stop([process]) == [0], process.stdout.read()
