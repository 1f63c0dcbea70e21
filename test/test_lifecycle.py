"""
The controller as a managed node: every transition through the lifecycle services.

Every service and parameter change is tried in every lifecycle state through real clients:
what a state cannot do is refused with the state named, and nothing kills the node.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.nodes.gain_store import (
    EstimateSettings, GainSettings, load_gains, save_estimate, save_gains)
from direct_str_ros.tools.processes import start_node, stop
from helpers import advance_clock, answered_call, Driver, sim_params, spin_until
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from std_srvs.srv import SetBool, Trigger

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
    tick_while_active(loop, 3)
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


def test_a_transition_the_state_does_not_have_is_refused_and_the_node_goes_on(ros):
    # rclpy's own change_state raises out of the executor on one (the process died of it)
    loop = Managed(ros, autostart=False)

    def refused(**transition):
        future = loop.change.call_async(ChangeState.Request(transition=Transition(**transition)))
        spin_until(loop.executor, future.done, what='change_state')
        return not future.result().success

    assert refused(id=Transition.TRANSITION_ACTIVATE)  # unconfigured: configure only
    assert refused(label='activate') and refused(id=250) and refused(label='no such')
    assert loop.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert refused(id=Transition.TRANSITION_CONFIGURE)  # inactive: not again
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    assert refused(label='cleanup')  # active: deactivate first
    assert loop.state() == State.PRIMARY_STATE_ACTIVE and loop.advance() == 1
    assert not refused(label='deactivate')  # and a label it has is taken
    assert loop.state() == State.PRIMARY_STATE_INACTIVE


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
    # a transition it refuses first (activate while unconfigured: nothing changes), until
    # answered, so that the transitions' responses are not lost to discovery
    refused = answered_call(executor, change, ChangeState.Request(
        transition=Transition(id=Transition.TRANSITION_ACTIVATE)), 'an invalid transition')
    assert not refused.success
    for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
        future = change.call_async(ChangeState.Request(transition=Transition(id=transition)))
        spin_until(executor, future.done, what='the transition')
        assert future.result().success
    spin_until(executor, lambda: len(driver.received['/managed/control']) > 10,
               timeout=60.0, what='the active controller to publish')
    assert stop([process]) == [0]
    output = process.stdout.read()
    assert 'refused transition 3: the controller is unconfigured, whose transitions are ' \
        'configure (1)' in output, output


# -- the services and parameters in every lifecycle state --------------------------------------

def call(loop, service_type, name, request):
    """Call one of the controller's services through a real client; return the response."""
    client = loop.driver.create_client(service_type, f'/controller/{name}')
    spin_until(loop.executor, client.service_is_ready, what=f'the {name} service')
    future = client.call_async(request)
    spin_until(loop.executor, future.done, what=f'the {name} response')
    loop.driver.destroy_client(client)
    return future.result()


def set_parameter(loop, name, value):
    """Set a parameter through ``/controller/set_parameters``; return the result."""
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    (result,) = call(loop, SetParameters, 'set_parameters', request).results
    return result


def services(loop):
    """Call reset, set_adaptation (false, then true) and save_gains; return the responses."""
    return (call(loop, Trigger, 'reset', Trigger.Request()),
            call(loop, SetBool, 'set_adaptation', SetBool.Request(data=False)),
            call(loop, SetBool, 'set_adaptation', SetBool.Request(data=True)),
            call(loop, Trigger, 'save_gains', Trigger.Request()))


def assert_refused(responses, state):
    for response in responses:
        assert not response.success
        assert f'the controller is {state}' in response.message, response.message


def test_every_service_and_parameter_in_every_lifecycle_state(ros, tmp_path):
    store = tmp_path / 'gains.json'
    loop = Managed(ros, autostart=False, gain_store=str(store))
    # unconfigured, never configured: refused with the reason, the node alive
    assert_refused(services(loop), 'unconfigured')
    assert set_parameter(loop, 'gamma_y', 2.0).successful  # checked at configure
    assert loop.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.node.law_config.gamma_y == 2.0
    # inactive: each service works (the gains are held, no ticks)
    for response in services(loop):
        assert response.success, response.message
    assert load_gains(store, GainSettings(1, 2.0, 1.5, '')) == (0.0, 0.0)
    refused = set_parameter(loop, 'gamma_y', -1.0)
    assert not refused.successful and "'gamma_y' = -1.0 is invalid" in refused.reason
    assert set_parameter(loop, 'gamma_y', 1.5).successful
    # active
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    tick_while_active(loop, 3)
    assert loop.node.gains != (0.0, 0.0)
    responses = services(loop)
    assert all(response.success for response in responses), responses
    assert loop.node.gains == (0.0, 0.0)  # reset (the clock stood still since)
    assert load_gains(store, GainSettings(1, 1.5, 1.5, '')) == (0.0, 0.0)
    assert not set_parameter(loop, 'gamma_r', 0.0).successful
    assert set_parameter(loop, 'gamma_r', 1.5).successful
    # inactive again, then unconfigured after a cleanup
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)
    assert all(response.success for response in services(loop))
    assert loop.transition(Transition.TRANSITION_CLEANUP)
    assert_refused(services(loop), 'unconfigured')
    assert set_parameter(loop, 'gamma_y', 1.5).successful
    # finalized: everything refused with the reason, the gains untouched
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    for _ in range(3):
        loop.advance()
    assert loop.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert loop.state() == State.PRIMARY_STATE_FINALIZED
    gains = loop.node.gains
    saved = store.read_bytes()
    assert_refused(services(loop), 'finalized')
    assert loop.node.gains == gains and store.read_bytes() == saved
    refused = set_parameter(loop, 'gamma_y', 2.0)
    assert not refused.successful and 'finalized' in refused.reason
    assert loop.state() == State.PRIMARY_STATE_FINALIZED


def test_a_controller_shut_down_unconfigured_refuses_its_services(ros):
    loop = Managed(ros, autostart=False)
    assert loop.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    assert loop.state() == State.PRIMARY_STATE_FINALIZED
    assert_refused(services(loop), 'finalized')
    assert not set_parameter(loop, 'gamma_y', 2.0).successful
    assert loop.state() == State.PRIMARY_STATE_FINALIZED


def test_the_operators_freeze_survives_deactivate_and_activate(ros):
    loop = Managed(ros, autostart=False)
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    tick_while_active(loop, 3)
    assert call(loop, SetBool, 'set_adaptation', SetBool.Request(data=False)).success
    frozen = loop.node.gains
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    spin_until(loop.executor, lambda: loop.advance() > 0, what='ticks again')
    for _ in range(3):
        loop.advance()
    assert loop.node.state == 'frozen' and loop.node.gains == frozen
    assert call(loop, SetBool, 'set_adaptation', SetBool.Request(data=True)).success
    for _ in range(3):
        loop.advance()
    assert loop.node.gains != frozen


def test_deactivate_and_activate_keep_the_held_gains(ros, tmp_path):
    store = tmp_path / 'gains.json'
    save_gains(store, 0.5, 0.5, GainSettings(1, 1.5, 1.5, ''))
    loop = Managed(ros, autostart=False, gain_store=str(store), gain_store_period=100.0)
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    assert loop.node.gains == (0.5, 0.5)  # resumed at the first activation
    assert call(loop, Trigger, 'reset', Trigger.Request()).success
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    assert loop.node.gains == (0.0, 0.0)  # the operator's reset holds, nothing resumed


def test_nothing_saved_between_a_configure_and_the_first_activation(ros, tmp_path):
    # Between them the law holds the initial gains and the store is resumed at the
    # activation: a shutdown, a destroy or ~/save_gains then would write the initial gains
    # over what was learned (they did).
    store = tmp_path / 'gains.json'
    save_gains(store, 0.5, 0.5, GainSettings(1, 1.5, 1.5, ''))
    learned = store.read_bytes()
    loop = Managed(ros, autostart=False, gain_store=str(store), gain_store_period=100.0)
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    response = call(loop, Trigger, 'save_gains', Trigger.Request())
    assert not response.success and 'nothing saved: the controller has not been activated ' \
        'since its configure' in response.message and str(store) in response.message
    assert store.read_bytes() == learned
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    assert loop.node.gains == (0.5, 0.5)  # resumed, as if nothing had been asked
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)  # saves (0.5, 0.5) again
    assert loop.transition(Transition.TRANSITION_CLEANUP)
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.node.gains == (0.0, 0.0)  # the initial gains until the activation
    assert loop.transition(Transition.TRANSITION_INACTIVE_SHUTDOWN)
    assert load_gains(store, GainSettings(1, 1.5, 1.5, '')) == (0.5, 0.5)
    # destroyed while inactive before the first activation: the same
    other = ControllerNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, autostart=False, gain_store=str(store)))
    try:
        other.trigger_configure()
        assert other.lifecycle_state == 'inactive'
    finally:
        other.destroy_node()
    assert load_gains(store, GainSettings(1, 1.5, 1.5, '')) == (0.5, 0.5)


def test_a_reset_in_place_of_the_resume_still_saves_over_the_controllers_own_store(
        ros, tmp_path):
    # ~/reset before the first activation skips the resume; the saves after it found no
    # record of the file and refused it as another writer's (what was learned then was lost)
    store = tmp_path / 'gains.json'
    save_gains(store, 0.5, 0.5, GainSettings(1, 1.5, 1.5, ''))
    loop = Managed(ros, autostart=False, gain_store=str(store), gain_store_period=100.0)
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert call(loop, Trigger, 'reset', Trigger.Request()).success
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    assert loop.node.gains == (0.0, 0.0)  # the reset holds
    tick_while_active(loop, 3)
    learned = loop.node.gains
    assert learned != (0.0, 0.0)
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)
    assert load_gains(store, GainSettings(1, 1.5, 1.5, '')) == learned
    assert loop.node._gain_store.problem is None


def test_a_lost_store_directory_does_not_block_the_operators_changes(ros, tmp_path):
    # gain_store is read-only: its directory is checked at a configure. Every runtime
    # change re-checked it, so once it was gone ~/set_adaptation false (the freeze) was
    # refused with a reason about gain_store, which nobody had changed.
    import shutil
    directory = tmp_path / 'store'
    directory.mkdir()
    loop = Managed(ros, autostart=False, gain_store=str(directory / 'gains.json'))
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    shutil.rmtree(directory)
    response = call(loop, SetBool, 'set_adaptation', SetBool.Request(data=False))
    assert response.success and not loop.node.adapting, response.message
    assert set_parameter(loop, 'gamma_y', 2.0).successful
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)  # its save fails, said in the log
    assert 'cannot save the gain store' in loop.node._gain_store.problem
    assert loop.transition(Transition.TRANSITION_CLEANUP)
    assert not loop.transition(Transition.TRANSITION_CONFIGURE)  # a configure checks it
    assert loop.state() == State.PRIMARY_STATE_UNCONFIGURED


def task_reports(loop):
    """Return the list the controller's task statuses on /diagnostics are collected into."""
    reports = []
    loop.driver.create_subscription(DiagnosticArray, '/diagnostics', lambda msg: reports.extend(
        s for s in msg.status if s.name == 'controller: adaptive control'), 50)
    return reports


def lifecycle_status(loop, reports, state, since=0):
    """Wait for the controller's task status naming lifecycle ``state``; return it."""
    def found():
        return next((s for s in reports[since:] if {
            p.key: p.value for p in s.values}.get('lifecycle_state') == state), None)
    spin_until(loop.executor, lambda: found() is not None,
               what=f'a status with lifecycle_state {state}')
    return found()


def test_the_status_names_the_lifecycle_state_and_is_not_ok_unless_active(ros):
    loop = Managed(ros, autostart=False, diagnostics_period=0.05)
    reports = task_reports(loop)
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    status = lifecycle_status(loop, reports, 'inactive')
    # nothing was published at a deactivation that has not happened
    assert status.level == DiagnosticStatus.WARN
    assert status.message.startswith('inactive: configured, not ticking yet (activate to '
                                     'run)'), status.message
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    status = lifecycle_status(loop, reports, 'active', since=len(reports))
    assert 'inactive' not in status.message
    assert call(loop, SetBool, 'set_adaptation', SetBool.Request(data=False)).success
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)
    status = lifecycle_status(loop, reports, 'inactive', since=len(reports))
    assert status.level == DiagnosticStatus.WARN
    held = 'inactive: not ticking, the gains held (safe_control was published at deactivation'
    assert status.message.startswith(held), status.message
    assert {p.key: p.value for p in status.values}['state'] == 'held'  # not the last tick's
    assert loop.transition(Transition.TRANSITION_CLEANUP)
    assert loop.transition(Transition.TRANSITION_CONFIGURE)  # configured again: nothing since
    status = lifecycle_status(loop, reports, 'inactive', since=len(reports))
    assert status.message.startswith('inactive: configured, not ticking yet'), status.message
    assert loop.transition(Transition.TRANSITION_CLEANUP)
    status = lifecycle_status(loop, reports, 'unconfigured', since=len(reports))
    assert status.level == DiagnosticStatus.WARN and 'unconfigured' in status.message
    assert loop.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    status = lifecycle_status(loop, reports, 'finalized', since=len(reports))
    assert status.level == DiagnosticStatus.WARN and 'finalized' in status.message


def test_before_its_first_configure_the_controller_reports_that_it_is_not_running(ros):
    # the shell's status reporter starts at the first configure; before it (autostart false)
    # and after a failed configure the node was silent on /diagnostics
    loop = Managed(ros, autostart=False, diagnostics_period=0.05, gamma_y=-1.0)
    reports = task_reports(loop)
    status = lifecycle_status(loop, reports, 'unconfigured')
    assert status.level == DiagnosticStatus.WARN and 'not ticking' in status.message
    assert not loop.transition(Transition.TRANSITION_CONFIGURE)  # gamma_y = -1 breaks a rule
    since = len(reports)
    spin_until(loop.executor, lambda: any(s.level == DiagnosticStatus.ERROR
                                          for s in reports[since:]), what='the ERROR status')
    status = next(s for s in reports[since:] if s.level == DiagnosticStatus.ERROR)
    assert "unconfigured: configure failed: parameter 'gamma_y' = -1.0 is invalid" in \
        status.message, status.message
    assert set_parameter(loop, 'gamma_y', 1.5).successful
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    status = lifecycle_status(loop, reports, 'inactive', since=len(reports))
    assert status.level == DiagnosticStatus.WARN
    since = len(reports)
    for _ in range(5):  # one reporter now: no status of the failure any more
        lifecycle_status(loop, reports, 'inactive', since=len(reports))
    assert all(s.level != DiagnosticStatus.ERROR for s in reports[since:])


def test_an_unconfigured_controller_process_survives_every_service_call(ros, processes):
    process = start_node('controller', '-p', 'autostart:=false', '-r', '__ns:=/idle')
    processes.append(process)
    driver = ros.node(Driver(ros.context))
    executor = ros.executor(driver)
    clients = [(driver.create_client(kind, f'/idle/controller/{name}'), request) for
               kind, name, request in ((Trigger, 'reset', Trigger.Request()),
                                       (SetBool, 'set_adaptation', SetBool.Request(data=False)),
                                       (Trigger, 'save_gains', Trigger.Request()))]
    get = driver.create_client(GetState, '/idle/controller/get_state')
    spin_until(executor, lambda: get.service_is_ready() and all(
        client.service_is_ready() for client, _ in clients), timeout=60.0,
        what='the services of the process')
    for client, request in clients:  # each refused: asking again changes nothing
        response = answered_call(executor, client, request, client.srv_name)
        assert not response.success
        assert response.message.startswith(
            'refused: the controller is unconfigured (configure it first: ros2 lifecycle set '
            '/idle/controller configure)'), response.message
    state = answered_call(executor, get, GetState.Request(), 'get_state after the calls')
    assert state.current_state.id == State.PRIMARY_STATE_UNCONFIGURED
    assert process.poll() is None
    assert stop([process]) == [0], process.stdout.read()


#: A first-order self-tuner for the managed controller.
TUNER = {'law': 'direct_str', 'str_order': 1, 'model_denominator_q': [-0.5],
         'initial_parameters': [1.0, 0.0]}


def tick_while_active(loop, ticks=4):
    """Wait for an active controller's first tick, then advance ``ticks`` periods more."""
    spin_until(loop.executor, lambda: loop.advance() > 0, what='ticks once active')
    for _ in range(ticks):
        loop.advance()


def run_active(loop, ticks=4):
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.transition(Transition.TRANSITION_ACTIVATE)
    tick_while_active(loop, ticks)


def test_cleanup_then_configure_starts_from_the_initial_values_in_force(ros):
    loop = Managed(ros, autostart=False, **TUNER)
    run_active(loop)
    assert list(loop.node.law.parameters) != [1.0, 0.0]
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)
    assert loop.transition(Transition.TRANSITION_CLEANUP)
    # set while unconfigured: in force at the next configure, whatever was learned before
    for name, value in (('initial_parameters', [2.0, 0.5]), ('covariance_initial', 10.0)):
        assert set_parameter(loop, name, value).successful
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert list(loop.node.law.parameters) == [2.0, 0.5]
    assert np.array_equal(loop.node.law.covariance, 10.0 * np.eye(2))


def test_cleanup_then_configure_starts_from_the_initial_gains_in_force(ros):
    loop = Managed(ros, autostart=False)
    run_active(loop)
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)
    assert loop.transition(Transition.TRANSITION_CLEANUP)
    assert set_parameter(loop, 'initial_gain_y', -0.5).successful
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.node.gains == (-0.5, 0.0)


def test_a_self_tuners_store_is_saved_at_deactivate_and_resumed_after_cleanup(ros, tmp_path):
    store = tmp_path / 'estimate.json'
    settings = EstimateSettings(1, 1, 1, (-0.5,), (), '', 0.01)
    loop = Managed(ros, autostart=False, gain_store=str(store), gain_store_period=100.0,
                   **TUNER)
    run_active(loop)
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)  # saves
    learned, covariance = loop.node.law.parameters, loop.node.law.covariance
    theta, p = load_gains(store, settings)
    assert np.array_equal(theta, learned) and np.array_equal(p, covariance)
    assert not np.array_equal(p, 100.0 * np.eye(2))
    assert loop.transition(Transition.TRANSITION_CLEANUP)
    assert list(loop.node.law.parameters) == [1.0, 0.0]
    assert loop.transition(Transition.TRANSITION_CONFIGURE)
    assert loop.transition(Transition.TRANSITION_ACTIVATE)  # resumes the store
    assert np.array_equal(loop.node.law.parameters, learned)
    assert np.array_equal(loop.node.law.covariance, covariance)
    # ~/save_gains writes what it holds now
    assert call(loop, Trigger, 'reset', Trigger.Request()).success
    response = call(loop, Trigger, 'save_gains', Trigger.Request())
    assert response.success and str(store) in response.message
    theta, p = load_gains(store, settings)
    assert list(theta) == [1.0, 0.0] and np.array_equal(p, 100.0 * np.eye(2))


@pytest.mark.parametrize('other', [
    EstimateSettings(1, 1, 1, (-0.8,), (), '', 0.01),  # another desired loop
    EstimateSettings(1, 1, 1, (-0.5,), (), '', 0.05),  # the same, learned at 20 Hz: not 100
], ids=['model', 'period'])
def test_a_self_tuner_leaves_a_store_of_another_desired_loop_alone(ros, tmp_path, other):
    store = tmp_path / 'estimate.json'
    save_estimate(store, [0.3, 0.2], 2.0 * np.eye(2), other)
    before = store.read_bytes()
    loop = Managed(ros, autostart=False, gain_store=str(store), gain_store_period=0.05,
                   diagnostics_period=0.05, **TUNER)
    reports = task_reports(loop)
    run_active(loop)
    assert list(loop.node.law.parameters) != [0.3, 0.2]  # started from the initial ones
    spin_until(loop.executor, lambda: any(
        'not overwritten' in s.message and 'other settings' in s.message for s in reports),
        what='the store WARN')
    assert loop.transition(Transition.TRANSITION_DEACTIVATE)
    assert store.read_bytes() == before
    assert call(loop, Trigger, 'save_gains', Trigger.Request()).success  # the operator's word
    assert np.array_equal(load_gains(store, EstimateSettings(1, 1, 1, (-0.5,), (), '', 0.01))[0],
                          loop.node.law.parameters)


def test_a_controller_shut_down_before_its_first_configure_says_finalized(ros):
    # its status said 'unconfigured: not ticking, ...' with lifecycle_state finalized
    loop = Managed(ros, autostart=False, diagnostics_period=0.05)
    reports = task_reports(loop)
    assert loop.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    status = lifecycle_status(loop, reports, 'finalized', since=len(reports))
    assert status.level == DiagnosticStatus.WARN
    assert status.message.startswith('finalized: shut down, not ticking'), status.message
