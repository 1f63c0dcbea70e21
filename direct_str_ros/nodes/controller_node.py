"""
The ``controller`` node: the direct adaptive controller, of either law.

Subscribes ``reference`` (r), ``plant_output`` (y) and ``model_output`` (y_m); publishes
``control`` (u) and, every tick, ``~/tracking_error``, ``~/gain_y``, ``~/gain_r``,
``~/excitation`` and ``~/saturation``; reports on ``/diagnostics``. With ``law: mrac`` (the
default) each tick runs the core's controller update (:mod:`~direct_str_ros.core.controller`):
``u = k_y*y + k_r*r`` from the current gains, limited to ``[control_min, control_max]`` and
``control_rate_limit``, then the gains integrated over the measured tick interval (clamped to
two nominal periods) with the law's robust options. With ``law: direct_str`` each tick runs
the direct self-tuner of Astrom and Wittenmark
(:mod:`~direct_str_ros.core.self_tuning_controller`): the estimate of ``R`` and ``S`` by
recursive least squares, then ``R u = T u_c - S y`` within the same limits (the applied
control fed back: RST anti-windup); it publishes its estimate and ``t0`` on
``~/parameters`` (``std_msgs/Float64MultiArray``, labelled ``r0 .. s0 .. t0``) and
``~/prediction_error``, and ``~/gain_y``/``~/gain_r`` carry NaN. Neither law sees the plant's
coefficients. The node names neither: it builds the law through the core's registry
(:data:`~direct_str_ros.core.control_law.CONTROL_LAWS`) and runs it through the law interface
(:mod:`~direct_str_ros.core.law_interface`), so a new law touches no line here.

Safe behaviour: while an input has never arrived (waiting, WARN) or has been silent for
``input_timeout`` seconds (stale, ERROR) the controller freezes its gains and publishes
``safe_control``; it resumes adapting by itself at the first tick with fresh inputs. On
wall-clock time the gains integrate only on a fresh plant sample, never on a held one.
The parameter ``adapt`` (default true) freezes and resumes adaptation by hand: false runs the
controller with fixed gains (the initial or resumed ones from the start, for commissioning
and for comparing fixed and adaptive control; the held ones at runtime) while the control
keeps running, and only ``adapt`` true undoes it; ``~/set_adaptation`` sets ``adapt`` (so
``ros2 param get`` always shows whether the controller adapts). ``~/reset`` restores the
initial gains. With ``gain_store`` set, the gains (with ``law: direct_str`` the estimate and
its covariance) are saved periodically, on ``~/save_gains``, at deactivate and at shutdown,
and resumed at the first activation after a configure (:mod:`.controller_store` does it all;
a resumed self-tuner re-fills its signal history before it estimates again). The store
must be a regular file of bounded size, or not exist yet (anything else is refused at
configure); the periodic saves never overwrite a store this controller did not write (other
settings or law, not a gain store, or changed by another writer since its last save): they
stop with a WARN naming the file, and ``~/save_gains`` overwrites it on the operator's word.

The controller is a managed (lifecycle) node, as ros2_control users expect: configure builds
the law from the parameters, activate starts ticking (and resumes stored gains), deactivate
publishes ``safe_control`` once and stops ticking with the gains held, cleanup returns to
unconfigured (gains back to their initial values; the topics stay advertised, silent), and
shutdown saves the gains and stops. In lockstep deactivate publishes nothing: the plant
does not tick without the controller's sample, so the run pauses (the lockstep clock waits,
and says so, up to its ``stall_timeout``), and activate goes on with the controller's next
tick, the run bit for bit as if it had not paused. With ``autostart`` (the default) it
configures and activates itself at start, so ``ros2 run direct_str_ros controller`` runs at
once. The services act while inactive or active and refuse, naming the state, while unconfigured or
finalized; a finalized controller refuses parameter changes too. The task status names the
lifecycle state (``lifecycle_state``) and is WARN while the controller is not active.
"""

import math
from pathlib import Path
import sys
from typing import Any, Callable, Optional, Sequence

from direct_str_ros.core.adaptive_law import (
    AdaptiveLawConfig, clamp_integration_step, MAX_STEP_PERIODS)
from direct_str_ros.core.control_law import (
    CONTROL_LAWS, ControlLawConfig, ignored_by, RULE_CONSTANTS)
from direct_str_ros.core.divergence import diverged, DIVERGENCE_LIMIT
from direct_str_ros.core.law_interface import DISCARDED, LawController
from direct_str_ros.core.validation import MAX_TIMER_PERIOD, ParameterError, require_positive
from direct_str_ros.nodes.controller_store import (
    check_store_parameters, ControllerStore, MIN_STORE_PERIOD)
from direct_str_ros.nodes.diagnostics import DiagnosticsPublisher, ERROR, OK, Report, WARN
from direct_str_ros.nodes.estimate_message import estimate_message
from direct_str_ros.nodes.executors import run_node
from direct_str_ros.nodes.gain_store import MAX_STORE_BYTES, StoreSettings
from direct_str_ros.nodes.parameter_schema import config_from, load_schema
from direct_str_ros.nodes.parameters import parameter_values
from direct_str_ros.nodes.qos import data_qos, OVERRIDES
from direct_str_ros.nodes.sampled_node import Float64Output, SampledNode, SampleOutput
from lifecycle_msgs.srv import ChangeState
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import SetBool, Trigger

#: Input topics, in the order :meth:`ControllerNode.update` receives them.
INPUTS = ('reference', 'plant_output', 'model_output')
#: Output topics, in the order :meth:`ControllerNode.update` returns them.
OUTPUTS = ('control', '~/tracking_error', '~/gain_y', '~/gain_r', '~/excitation',
           '~/saturation')
#: Above this fraction of saturated ticks in a report period, the controller WARNs.
SATURATION_WARN_FRACTION = 0.25
#: The largest ``magnitude_limit`` accepted.
MAX_MAGNITUDE_LIMIT = 1.0e12
#: The controller's parameters (``nodes/schema/controller.yaml``): every one declared with
#: either law; the defaults are those of the core's configurations.
SCHEMA = load_schema('controller', {
    **RULE_CONSTANTS, 'DIVERGENCE_LIMIT': DIVERGENCE_LIMIT,
    'MAX_MAGNITUDE_LIMIT': MAX_MAGNITUDE_LIMIT, 'MAX_STORE_BYTES': MAX_STORE_BYTES,
    'MIN_STORE_PERIOD': MIN_STORE_PERIOD, 'MAX_TIMER_PERIOD': MAX_TIMER_PERIOD})
#: A law's health check's level (core/law_interface.py: 0, 1, 2) as /diagnostics' level.
LEVELS = (OK, WARN, ERROR)
#: The lifecycle states in which the services act (and the gains are worth saving).
SERVING_STATES = ('inactive', 'active')
#: The task status's message while the controller is not active, by lifecycle state.
NOT_ACTIVE = {
    'unconfigured': 'unconfigured: not ticking, the initial gains (configure and activate to '
                    'run)',
    'inactive': 'inactive: not ticking, the gains held (safe_control was published at '
                'deactivation; activate to run)',
    # inactive after a configure, never active since: nothing was published or learned yet
    'configured': 'inactive: configured, not ticking yet (activate to run)',
    # inactive in lockstep: nothing was published, the run waits
    'paused': 'inactive: not ticking, the gains held; a lockstep run cannot tick on without '
              'this controller (activate to go on)',
    'finalized': 'finalized: shut down, not ticking (restart the node to run)',
}


class ControllerNode(SampledNode, LifecycleNode):
    """
    The direct adaptive controller with its safety and diagnostics shell.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    ok_message = 'adapting'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('controller', 'adaptive control', inputs=INPUTS, outputs=OUTPUTS,
                         **kwargs)
        SCHEMA.declare(self)
        #: the law's controller (core/law_interface.py), built through CONTROL_LAWS
        self._law: Optional[LawController] = None
        #: a law's estimate and prediction error, published as the shell's outputs are
        self._parameters_output: Optional[SampleOutput] = None
        self._prediction_output: Optional[Float64Output] = None
        self._state = 'waiting'
        self._stale_events = 0
        # cumulative counts (counters()); the report period's share comes from since_report
        self._discarded_updates = 0
        self._saturated_ticks = 0
        self._law_ticks = 0
        self._last_error = math.nan
        self._last_plant_sample: Optional[float] = None
        self._gain_store: Optional[ControllerStore] = None
        self._resume_pending = False  # resume stored gains at the next activation
        self._active_since_configure = False
        self._configured = False
        self.add_on_set_parameters_callback(self._refuse_when_finalized)
        self.create_service(Trigger, '~/reset', self._reset)
        self.create_service(SetBool, '~/set_adaptation', self._set_adaptation)
        self.create_service(Trigger, '~/save_gains', self._save_gains)
        # rclpy's change_state raises out of the executor on a transition the current state
        # does not have (a raw service call; the process died of it): refused with the reason
        (change_state,) = [service for service in self.services
                           if service.srv_type is ChangeState]
        change_state.callback = self._checked_transition(change_state.callback)
        self._configured_at_start = False
        # Until the first configure starts the shell (its status reporter among the rest), a
        # status of its own says the node is not running its loop, and why not.
        self._configure_failure: Optional[str] = None
        self._unstarted: Optional[tuple[DiagnosticsPublisher, Any]] = None
        if not self.get_parameter('autostart').value:
            period = self.get_parameter('diagnostics_period').value
            if not (isinstance(period, float) and 0.0 < period < math.inf):
                period = 1.0  # (the parameter itself is refused at the configure)
            self._unstarted = (DiagnosticsPublisher(self), self.create_timer(
                period, self._report_unstarted, clock=Clock(clock_type=ClockType.STEADY_TIME)))
        if self.get_parameter('autostart').value:
            self._configure()  # a ParameterError here stops the node, as for every node
            self._configured_at_start = True
            self.trigger_configure()
            self.trigger_activate()

    # -- lifecycle ---------------------------------------------------------------------------

    @property
    def lifecycle_state(self) -> str:
        """Return the lifecycle state: unconfigured, inactive, active, finalized (or between)."""
        return self._state_machine.current_state[1]

    def _configure(self) -> None:
        store = self.get_parameter('gain_store').value
        check_store_parameters(store, self.get_parameter('gain_store_period').value)
        ControllerStore.check_file(self, store)
        if not self._configured:
            if self.get_parameter('trigger').value == 'input':
                self.trigger_input = 'plant_output'  # wall-clock time
                self.same_tick = True  # lockstep
            law = CONTROL_LAWS.get(self.get_parameter('law').value)  # (checked in start)
            if law is not None and law.publishes_estimate and self._parameters_output is None:
                # before start(), whose parameter callbacks would log each QoS override
                qos = data_qos(self.get_parameter('lockstep').value, publisher=True)
                self._parameters_output = SampleOutput(self.create_publisher(
                    Float64MultiArray, '~/parameters', qos, qos_overriding_options=OVERRIDES),
                    self.context)
                self._prediction_output = Float64Output(self.create_publisher(
                    Float64, '~/prediction_error', qos, qos_overriding_options=OVERRIDES),
                    self.context)
            self.start(ticking=False)
            self._stop_unstarted_reports()  # the shell's status reporter takes over
            self._configured = True
        else:  # again, after a cleanup: the parameters as they are now, and a fresh start
            self.apply_config(self.build_config(parameter_values(self)))
            # from the initial gains or estimate and covariance of the parameters in force
            # (those set while unconfigured too), as at the first configure; the store, if
            # any, is resumed at the activation
            self._law.reset()
        self._resume_pending = True
        self._active_since_configure = False
        values = parameter_values(self)
        self._warn_ignored(values, given=False)
        self._warn_advice(values)

    def _report_unstarted(self) -> None:
        """Publish the task's status before the first configure: WARN, ERROR if it failed."""
        if self._unstarted is None:
            return
        failure = self._configure_failure
        state = self.lifecycle_state  # (unconfigured, or finalized from there)
        values = [('lifecycle_state', state)]
        if failure is None:
            report = Report(self._task, WARN, NOT_ACTIVE.get(state, NOT_ACTIVE['unconfigured']),
                            values)
        else:
            report = Report(self._task, ERROR, f'{state}: configure failed: {failure}',
                            values + [('configure_failure', failure)])
        publisher = self._unstarted[0]
        publisher.publisher.publish(publisher.message([report]))

    def _stop_unstarted_reports(self) -> None:
        if self._unstarted is not None:
            publisher, timer = self._unstarted
            self._unstarted = None
            self.destroy_timer(timer)
            self.destroy_publisher(publisher.publisher)

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """
        Build the law from the parameters; refuse (FAILURE) if one breaks a rule.

        :param state: the state transitioned from
        :return: SUCCESS or FAILURE
        """
        if self._configured_at_start:  # autostart has just done it
            self._configured_at_start = False
            return TransitionCallbackReturn.SUCCESS
        try:
            self._configure()
        except ParameterError as error:
            self.get_logger().error(f'configure failed: {error}')
            self._configure_failure = str(error)
            self._report_unstarted()  # at once, not a report period later
            return TransitionCallbackReturn.FAILURE
        self._configure_failure = None
        return TransitionCallbackReturn.SUCCESS

    def _warn_ignored(self, values: dict[str, Any], given: bool) -> None:
        """
        Say which of ``values`` the law in force ignores: another law's parameters.

        :param values: parameter values by name
        :param given: True for values just set (each is named); False for all the values at a
            configure (those away from their defaults are named)
        """
        law = self._choice.law
        ignored = ignored_by(law)
        named = [name for name in ignored if name in values and (
            given or not SCHEMA[name].is_default(values[name]))]
        if named:
            laws = sorted({ignored[name] for name in named})
            self.get_logger().warning(
                f"law {law} does not use {', '.join(f'{n} = {values[n]!r}' for n in named)}: "
                f"{'parameters' if len(named) > 1 else 'a parameter'} of law "
                f"{', '.join(laws)}, no effect here")

    def _warn_advice(self, values: dict[str, Any]) -> None:
        """
        Say what the law in force advises about valid values unlikely to be meant.

        (The self-tuner's: its default ``A_m`` at a rate it was not designed for.)

        :param values: the parameter values in force
        """
        advice = CONTROL_LAWS[self._choice.law].advice(values)
        if advice:
            self.get_logger().warning(advice)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """
        Resume stored gains (first activation after a configure), start the store and ticks.

        The gains held since a deactivation and the operator's ``adapt`` stay.

        :param state: the state transitioned from
        :return: SUCCESS
        """
        store = self._gain_store
        if self._resume_pending:
            self._resume_pending = False
            if store is not None:
                store.resume()
        if store is not None:
            store.start()
        self._active_since_configure = True
        self.resume_ticks()
        self.get_logger().info('active: ticking')
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """
        Stop ticking with the gains held, hand the plant ``safe_control``, save the gains.

        :param state: the state transitioned from
        :return: SUCCESS
        """
        self._halt()
        if self._gain_store is not None:
            self._gain_store.save()
        self.get_logger().info('inactive: nothing published (lockstep: the run cannot tick on '
                               'without this controller), gains held' if self.lockstep else
                               'inactive: safe_control published, gains held')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """
        Return to unconfigured: no ticks, the gains back to their initial values.

        :param state: the state transitioned from
        :return: SUCCESS
        """
        self.pause_ticks()
        self._law.reset()
        self._state = 'waiting'
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """
        Save the gains (with a gain store), publish ``safe_control`` (not in lockstep), stop.

        Unconfigured there is nothing to stop or save, nor inactive before the first
        activation after a configure (:meth:`_learned_is_in_force`): the gains are then the
        initial ones, and saving them would overwrite what was learned.

        :param state: the state transitioned from
        :return: SUCCESS
        """
        if state.label in SERVING_STATES:
            self._halt()
            if self._gain_store is not None and self._learned_is_in_force():
                self._gain_store.save()
        return TransitionCallbackReturn.SUCCESS

    def _learned_is_in_force(self) -> bool:
        """
        Tell whether the law holds what this controller learned or was told to start from.

        Not so between a configure and the first activation: the store is resumed at the
        activation, and until then the law holds the initial values, unless the operator's
        ``~/reset`` chose them.
        """
        return not self._resume_pending

    def _halt(self) -> None:
        self.pause_ticks()
        if self._gain_store is not None:
            self._gain_store.stop()
        if self.lockstep:  # one more sample on a sync topic would be taken for a tick's
            return
        safe_control = self._law.common.safe_control
        self._hold(safe_control)
        self.output_topic('control').publish(safe_control)

    def build_config(self, values: dict[str, Any]) -> tuple[Any, float, ControlLawConfig]:
        """
        Build the controller's configuration from parameter values.

        :param values: every declared parameter's value
        :return: ``(the law's configuration, magnitude_limit, law and trigger)``
        :raises ParameterError: naming the first value that breaks a rule
        """
        choice = config_from(ControlLawConfig, values)
        # every law's parameters are declared with either law; the law checks its own
        config = CONTROL_LAWS[choice.law].configure(
            lambda cls, **given: config_from(cls, values, **given), values)
        magnitude = require_positive('magnitude_limit', values['magnitude_limit'])
        if magnitude > MAX_MAGNITUDE_LIMIT:
            raise ParameterError('magnitude_limit', magnitude,
                                 f'must be <= {MAX_MAGNITUDE_LIMIT:g} (a larger one all but '
                                 'switches off the detection of a diverging loop)')
        # (gain_store and gain_store_period are read-only: checked at every configure)
        return config, magnitude, choice

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        super()._apply_parameters(parameters)
        self._warn_ignored({p.name: p.value for p in parameters}, given=True)

    def _check_parameters(self, values: dict[str, Any], changed: dict[str, Any]) -> None:
        if 'rate_hz' in changed and self._law is not None and \
                CONTROL_LAWS[self._choice.law].learns_at_one_rate:
            rate = self.get_parameter('rate_hz').value
            if changed['rate_hz'] != rate:
                raise ParameterError(
                    'rate_hz', changed['rate_hz'],
                    f'cannot change with law {self._choice.law}: its estimate is a '
                    f'discrete-time model of the sample period it was learned at, 1/{rate:g} '
                    's; start the node with the new rate_hz')
        super()._check_parameters(values, changed)

    def apply_config(self, config: tuple) -> None:
        """
        Use new settings; what the law learned (the gains, the estimate) is kept.

        :param config: the validated configuration (of :meth:`build_config`)
        """
        law, self._magnitude_limit, self._choice = config
        period = 1.0 / self.get_parameter('rate_hz').value
        if self._law is None:  # law is read-only: one law for good
            self._law = CONTROL_LAWS[self._choice.law].create(law, period)
        else:
            self._law.reconfigure(law, period)
        store = self.get_parameter('gain_store').value  # read-only: one store for good
        if store and self._gain_store is None:
            self._gain_store = ControllerStore(
                self, Path(store), self.get_parameter('gain_store_period').value,
                self._store_settings, self._law.learned, self._law.resume)

    @property
    def law(self) -> LawController:
        """Return the law's controller (the law interface of core/law_interface.py)."""
        return self._law

    @property
    def gains(self) -> tuple[float, float]:
        """Return the current gains ``(k_y, k_r)``; NaN for a law without them."""
        return self._law.gains

    @property
    def law_config(self) -> AdaptiveLawConfig:
        """Return the adaptive law's configuration in force (declared with either law)."""
        return self._law.common.law

    @property
    def adapting(self) -> bool:
        """Return the parameter ``adapt``: False while adaptation is frozen by the operator."""
        return self._law.common.law.adapt

    @property
    def state(self) -> str:
        """Return ``'waiting'``, ``'stale'``, ``'frozen'`` or ``'adapting'`` (last tick)."""
        return self._state

    def update(self, time: float, period: float, inputs: Sequence[Optional[float]]) -> tuple:
        """
        Compute the control, then adapt the gains if every input is fresh.

        :param time: this tick's time (unused: staleness is judged by the inputs' ages)
        :param period: seconds since the previous tick: the gains integrate over it, clamped
        :param inputs: ``[r, y, y_m]``, None for an input that has not arrived yet
        :return: ``(u, e, k_y, k_r, excitation, saturation)`` for the output topics
        """
        r, y, y_m = inputs
        law = self._law
        saturation = 0
        if r is None or y is None or y_m is None:
            state, control, error = 'waiting', law.common.safe_control, math.nan
            self._hold(control)
        elif self.stale_inputs():
            state, control, error = 'stale', law.common.safe_control, y - y_m
            self._hold(control)
        else:
            # A held plant sample (no new one since the last tick) must not drive updates.
            plant_output = self.input_topic('plant_output')
            sample_time = plant_output.last_good_time
            fresh = self.lockstep or sample_time != self._last_plant_sample
            self._last_plant_sample = sample_time
            # the self-tuner estimates only on a good sample of this tick (a NaN keeps its
            # place in lockstep: its law goes on from the last good one, no estimation)
            new_sample = plant_output.took_good if self.lockstep else fresh
            dt = clamp_integration_step(period, self.period)
            control, saturation, adaptation, _ = law.tick(y, r, y_m, dt, fresh, new_sample)
            error = y - y_m
            state = 'adapting' if self.adapting else 'frozen'
            if adaptation == DISCARDED:
                self._discarded_updates += 1
        self._log_transition(state)
        self._state = state
        self._last_error = error
        self._law_ticks += 1
        self._saturated_ticks += saturation != 0
        gain_y, gain_r = self.gains
        self._publish_estimate()
        return control, error, gain_y, gain_r, law.excitation, float(saturation)

    def _hold(self, control: float) -> None:
        """Record a control published without the law (safe control)."""
        self._law.hold(control)

    def _publish_estimate(self) -> None:
        """Publish the law's estimate and its prediction error (a law that has one)."""
        output = self._parameters_output
        if output is None:
            return
        law = self._law
        if output.message is None:  # the layout is fixed at start (the law is read-only)
            output.message = estimate_message(law.estimate_names)
        output.message.data = law.estimate_values()
        output.send()
        self._prediction_output.publish(law.prediction_error)

    def sample_outputs(self) -> list[SampleOutput]:
        """
        Return every output that publishes one sample a tick: the estimate's too, if any.

        :return: the outputs
        """
        estimate = [output for output in (self._parameters_output, self._prediction_output)
                    if output is not None]
        return super().sample_outputs() + estimate

    def safe_outputs(self) -> tuple:
        """
        Return what a failed tick publishes: ``safe_control``, and the held gains.

        :return: the outputs
        """
        control = self._law.common.safe_control
        self._hold(control)  # what the plant gets: the law's last control and history know it
        gain_y, gain_r = self.gains
        self._publish_estimate()
        return (control, math.nan, gain_y, gain_r, self._law.excitation, 0.0)

    def _log_transition(self, state: str) -> None:
        if state == self._state:
            return
        if state == 'stale':
            self._stale_events += 1
            self.get_logger().error(
                f'inputs stale for more than {self.input_timeout:g} s ({self._stale_text()})'
                f': adaptation frozen, control = safe_control = '
                f'{self._law.common.safe_control:g}')
        elif state == 'adapting':
            self.get_logger().info('inputs fresh: adapting')

    def _stale_text(self) -> str:
        return ', '.join(f'{name} {age:.3f} s old' for name, age in self.stale_inputs())

    # -- services and the gain store ---------------------------------------------------------

    def _refusal(self) -> Optional[str]:
        """Return why a service cannot act in the current lifecycle state, None if it can."""
        state = self.lifecycle_state
        if state in SERVING_STATES:
            return None
        if state == 'unconfigured':
            hint = f'configure it first: ros2 lifecycle set {self.get_fully_qualified_name()} ' \
                'configure'
        elif state == 'finalized':
            hint = 'it has shut down; restart the node'
        else:
            hint = 'try again once the transition is done'
        return f'refused: the controller is {state} ({hint})'

    def _refused(self, response: Any) -> bool:
        """Answer ``success: false`` with the reason if no service may act now; say if so."""
        refusal = self._refusal()
        if refusal is not None:
            response.success, response.message = False, refusal
        return refusal is not None

    def _checked_transition(self, change_state: Callable[[Any, Any], Any]) -> Callable:
        """Return the change_state callback that refuses a transition the state does not have."""
        def callback(request: ChangeState.Request,
                     response: ChangeState.Response) -> ChangeState.Response:
            available = self._state_machine.available_transitions
            transition = request.transition
            wanted = transition.label or str(transition.id)
            if not any(transition.label == label if transition.label else transition.id == id_
                       for id_, label, *_ in available):
                names = ', '.join(f'{label} ({id_})' for id_, label, *_ in available)
                self.get_logger().warning(
                    f'refused transition {wanted}: the controller is {self.lifecycle_state}, '
                    f'whose transitions are {names or "none"}')
                response.success = False
                return response
            return change_state(request, response)
        return callback

    def _refuse_when_finalized(self, parameters: list) -> SetParametersResult:
        if self.lifecycle_state == 'finalized':
            return SetParametersResult(successful=False, reason=(
                'the controller is finalized (shut down): its parameters no longer change; '
                'restart the node'))
        return SetParametersResult(successful=True)

    def _reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._refused(response):
            return response
        response.message = self._law.reset()
        if self._resume_pending and self._gain_store is not None:
            # the operator's reset wins over the stored gains; the store still learns whose
            # the file is, so that the saves to come replace a file of ours (none of another)
            self._gain_store.resume(restore=False)
        self._resume_pending = False
        response.success = True
        self.get_logger().info(response.message)
        return response

    def _set_adaptation(self, request: SetBool.Request,
                        response: SetBool.Response) -> SetBool.Response:
        if self._refused(response):
            return response
        # The parameter is the one flag: its checks and its callbacks apply, as for ros2 param.
        (result,) = self.set_parameters([Parameter('adapt', value=bool(request.data))])
        if not result.successful:
            response.success, response.message = False, f'refused: {result.reason}'
            return response
        response.success = True
        response.message = 'adaptation resumed' if self.adapting else \
            f'adaptation frozen at {self._law.frozen_at()}'
        self.get_logger().info(response.message)
        return response

    def _save_gains(self, request: Trigger.Request,
                    response: Trigger.Response) -> Trigger.Response:
        if self._refused(response):
            return response
        if self._gain_store is None:
            response.success, response.message = False, 'no gain_store is set'
            return response
        if not self._learned_is_in_force():
            response.success, response.message = False, (
                'nothing saved: the controller has not been activated since its configure, '
                f'so it holds the initial values, and {self._gain_store.path} is resumed at '
                'the activation; activate first, or ~/reset to start from the initial values '
                'and then save them')
            return response
        return self._gain_store.save_on_request(response)

    # what the gain store keeps of the law: its settings, what is learned, how it resumes

    def _store_settings(self) -> StoreSettings:
        return self._law.store_settings(self.get_parameter('gain_store_key').value)

    def destroy_node(self) -> None:
        """Save the gains (with a gain store, while inactive or active), then destroy the node."""
        if self._gain_store is not None and self.lifecycle_state in SERVING_STATES and \
                self._learned_is_in_force():
            self._gain_store.save()
        super().destroy_node()

    # -- diagnostics -------------------------------------------------------------------------

    def counters(self) -> dict[str, int]:
        """
        Return the cumulative counts whose report period's share :meth:`faults` reports.

        :return: discarded updates, ticks with a saturated control, ticks the law ran
        """
        return {'discarded_updates': self._discarded_updates,
                'saturated_ticks': int(self._saturated_ticks), 'law_ticks': self._law_ticks}

    def faults(self) -> tuple[dict[str, tuple[int, str]], list[tuple[str, str]]]:
        """
        Report the lifecycle and adaptation states, divergence, saturation, excitation, counters.

        :return: faults and key-values
        """
        law = self._law
        control = law.last_control
        lifecycle = self.lifecycle_state
        active = lifecycle == 'active'
        causes = {}
        if not active:
            state = lifecycle
            if lifecycle == 'inactive':
                state = 'paused' if self.lockstep and self._active_since_configure else \
                    'inactive' if self._active_since_configure else 'configured'
            causes['lifecycle'] = (WARN, NOT_ACTIVE.get(state, f'{lifecycle}: not ticking'))
        elif self._state == 'waiting':
            missing = [sampled.name for sampled in self.inputs if sampled.value is None]
            causes['waiting'] = (WARN, f"waiting for inputs: {', '.join(missing)}")
        elif self._state == 'stale':
            causes['stale'] = (ERROR, f'stale inputs ({self._stale_text()}): adaptation frozen')
        elif self._state == 'frozen':
            causes['frozen'] = (OK, 'holding the gains: adaptation frozen (adapt: false, set '
                                'by parameter or ~/set_adaptation)')
        checks = law.health(active, active and self._state in ('adapting', 'frozen'),
                            self._last_error, self.period)
        # the law's checks that explain a divergence come before it, the others after the
        # shell's own
        explaining = [check for check in checks if check.explains_divergence]
        for check in explaining:
            causes[check.key] = (LEVELS[check.level], check.message)
        limit = self._magnitude_limit
        beyond = [f'{name} = {value:.6g}' for name, value in (*law.watched(), ('u', control))
                  if diverged(value, limit)]
        if beyond:
            notes = ''.join(f' ({check.message})' for check in explaining)
            causes['diverging'] = (ERROR, f"diverging: {', '.join(beyond)} beyond "
                                   f'magnitude_limit {limit:g}' + notes)
        discarded = self.since_report('discarded_updates')
        if discarded:
            causes['discarded'] = (ERROR, f'{discarded} gain updates discarded since the last '
                                   'report (they would have made a gain non-finite)')
        ticks = self.since_report('law_ticks')
        fraction = self.since_report('saturated_ticks') / ticks if ticks else 0.0
        if fraction > SATURATION_WARN_FRACTION:
            causes['saturated'] = (WARN, f'control saturated in {100 * fraction:.0f}% of the '
                                   'ticks of the last report period')
        for check in checks:
            if not check.explains_divergence:
                causes[check.key] = (LEVELS[check.level], check.message)
        if self._gain_store is not None and self._gain_store.problem is not None:
            causes['store'] = (WARN, self._gain_store.problem)
        values = [
            ('lifecycle_state', lifecycle),
            ('state', self._state if active else 'held'),  # (the last tick's while active)
            ('trigger', 'each plant_output sample' if self.trigger_input else 'timer'),
            ('adaptation', 'on' if self.adapting else 'frozen (adapt: false)'),
            ('law', self._choice.law),
            *law.key_values(),
            ('tracking_error', f'{self._last_error:.6g}'),
            ('control', f'{control:.6g}'),
            ('excitation', f'{law.excitation:.6g}'),
            ('saturated_fraction', f'{fraction:.3f}'),
            ('stale_events', str(self._stale_events)),
            ('discarded_gain_updates', str(self._discarded_updates)),
            ('max_integration_step_s', f'{MAX_STEP_PERIODS * self.period:g}'),
        ]
        return causes, values


def main(args: Optional[list[str]] = None) -> int:
    """
    Run the controller node.

    :param args: command-line arguments
    :return: the exit code
    """
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
