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
coefficients.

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
shutdown saves the gains and stops. With ``autostart`` (the default) it configures and
activates itself at start, so ``ros2 run direct_str_ros controller`` runs at once. The
services act while inactive or active and refuse, naming the state, while unconfigured or
finalized; a finalized controller refuses parameter changes too. The task status names the
lifecycle state (``lifecycle_state``) and is WARN while the controller is not active.
"""

import math
from pathlib import Path
import sys
from typing import Any, Optional, Sequence

from direct_str_ros.core.adaptive_law import (
    AdaptiveLawConfig, ANTI_WINDUPS, clamp_integration_step, EULER_LEAKAGE_LIMIT, LEAKAGES,
    MAX_STEP_PERIODS, require_stable_leakage)
from direct_str_ros.core.control_law import ControlLawConfig, LAWS, TRIGGERS
from direct_str_ros.core.control_limits import ControlLimitsConfig
from direct_str_ros.core.controller import (
    AdaptiveController, ControllerConfig, DISCARDED, ExcitationConfig, FROZEN)
from direct_str_ros.core.direct_str import DirectStrConfig
from direct_str_ros.core.divergence import diverged, DIVERGENCE_LIMIT
from direct_str_ros.core.self_tuning_controller import SelfTuningController
from direct_str_ros.core.validation import ParameterError, require_positive
from direct_str_ros.nodes.controller_store import check_store_parameters, ControllerStore
from direct_str_ros.nodes.diagnostics import ERROR, OK, WARN
from direct_str_ros.nodes.executors import publish, run_node
from direct_str_ros.nodes.gain_store import (
    EstimateSettings, GainSettings, MAX_STORE_BYTES, StoreSettings)
from direct_str_ros.nodes.parameters import describe, parameter_values
from direct_str_ros.nodes.qos import data_qos, OVERRIDES
from direct_str_ros.nodes.sampled_node import SampledNode
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool, Trigger

#: Input topics, in the order :meth:`ControllerNode.update` receives them.
INPUTS = ('reference', 'plant_output', 'model_output')
#: Output topics, in the order :meth:`ControllerNode.update` returns them.
OUTPUTS = ('control', '~/tracking_error', '~/gain_y', '~/gain_r', '~/excitation',
           '~/saturation')
#: Above this fraction of saturated ticks in a report period, the controller WARNs.
SATURATION_WARN_FRACTION = 0.25
#: A covariance whose trace is within this fraction of its bound sits at the bound (the
#: scaling makes it equal to rounding).
COVARIANCE_BOUND_TOLERANCE = 1.0e-9
#: The largest ``magnitude_limit`` accepted.
MAX_MAGNITUDE_LIMIT = 1.0e12
#: The lifecycle states in which the services act (and the gains are worth saving).
SERVING_STATES = ('inactive', 'active')
#: The task status's message while the controller is not active, by lifecycle state.
NOT_ACTIVE = {
    'unconfigured': 'unconfigured: not ticking, the initial gains (configure and activate to '
                    'run)',
    'inactive': 'inactive: not ticking, the gains held (safe_control was published at '
                'deactivation; activate to run)',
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
        self._declare_parameters()
        self._controller: Optional[AdaptiveController] = None
        #: the self-tuner (law direct_str), None with the lesson's law
        self._tuner: Optional[SelfTuningController] = None
        self._parameters_output = self._prediction_output = None
        # reused every tick, as the shell's Float64 outputs are (publish serializes at once)
        self._estimate_message: Optional[Float64MultiArray] = None
        self._prediction_message = Float64()
        self._last_prediction_error = math.nan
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
        self._configured = False
        self.add_on_set_parameters_callback(self._refuse_when_finalized)
        self.create_service(Trigger, '~/reset', self._reset)
        self.create_service(SetBool, '~/set_adaptation', self._set_adaptation)
        self.create_service(Trigger, '~/save_gains', self._save_gains)
        self._configured_at_start = False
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
        ControllerStore.check_file(self, self.get_parameter('gain_store').value)
        if not self._configured:
            if self.get_parameter('trigger').value == 'input':
                self.trigger_input = 'plant_output'  # wall-clock time
                self.same_tick = True  # lockstep
            if self.get_parameter('law').value == 'direct_str' and \
                    self._parameters_output is None:
                # before start(), whose parameter callbacks would log each QoS override
                qos = data_qos(self.get_parameter('lockstep').value, publisher=True)
                self._parameters_output = self.create_publisher(
                    Float64MultiArray, '~/parameters', qos, qos_overriding_options=OVERRIDES)
                self._prediction_output = self.create_publisher(
                    Float64, '~/prediction_error', qos, qos_overriding_options=OVERRIDES)
            self.start(ticking=False)
            self._configured = True
        else:  # again, after a cleanup: the parameters as they are now, and a fresh start
            self.apply_config(self.build_config(parameter_values(self)))
            # from the initial gains or estimate and covariance of the parameters in force
            # (those set while unconfigured too), as at the first configure; the store, if
            # any, is resumed at the activation
            self._controller.reset()
            if self._tuner is not None:
                self._tuner.reset()
        self._resume_pending = True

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
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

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
        self.get_logger().info('inactive: safe_control published, gains held')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """
        Return to unconfigured: no ticks, the gains back to their initial values.

        :param state: the state transitioned from
        :return: SUCCESS
        """
        self.pause_ticks()
        self._controller.reset()
        if self._tuner is not None:
            self._tuner.reset()
        self._state = 'waiting'
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """
        Save the gains (with a gain store), publish ``safe_control`` and stop ticking.

        Unconfigured there is nothing to stop or save (after a cleanup the gains are the
        initial ones: saving them would overwrite what was learned).

        :param state: the state transitioned from
        :return: SUCCESS
        """
        if state.label in SERVING_STATES:
            self._halt()
            if self._gain_store is not None:
                self._gain_store.save()
        return TransitionCallbackReturn.SUCCESS

    def _halt(self) -> None:
        self.pause_ticks()
        if self._gain_store is not None:
            self._gain_store.stop()
        self._hold(self._controller.config.safe_control)
        self.output_topic('control').publish(self._controller.config.safe_control)

    def _declare_parameters(self) -> None:
        law, limits, excitation = AdaptiveLawConfig(), ControlLimitsConfig(), ExcitationConfig()
        declare = self.declare_parameter
        declare('autostart', True, describe(
            'Configure and activate at start (the lifecycle services change the state '
            'then on); false: stay unconfigured until told.', read_only=True))
        declare('law', 'mrac', describe(
            "The control law: mrac (the lesson's direct adaptive law, u = k_y*y + k_r*r) or "
            'direct_str (the direct self-tuning regulator of Astrom and Wittenmark, Alg. 3.3).',
            read_only=True, constraints=f'one of {list(LAWS)}'))
        declare('trigger', 'timer', describe(
            'What runs a tick: timer (tick k uses the samples of tick k - 1) or input (each '
            'new plant_output sample, at once: the control of tick k from the plant output of '
            'tick k, as the self-tuner of the book; in lockstep the tick waits for the samples '
            'of its own tick; on wall-clock time the timer then acts only when the sample is '
            'overdue, so stale inputs still reach safe_control on time).', read_only=True,
            constraints=f'one of {list(TRIGGERS)}'))
        declare('gamma_y', law.gamma_y, describe(
            'Adaptation gain of the feedback gain k_y.', constraints='gamma_y > 0'))
        declare('gamma_r', law.gamma_r, describe(
            'Adaptation gain of the feedforward gain k_r.', constraints='gamma_r > 0'))
        declare('sign_b', law.sign_b, describe(
            'Known sign of the plant input gain b (the control direction); fixed at start: '
            'reversing the direction of a running adaptive loop is never safe.',
            read_only=True, constraints='+1 or -1', int_range=(-1, 1, 2)))
        declare('initial_gain_y', law.initial_gain_y, describe(
            'k_y at start and after ~/reset.', constraints='finite, within the gain box'))
        declare('initial_gain_r', law.initial_gain_r, describe(
            'k_r at start and after ~/reset.', constraints='finite, within the gain box'))
        declare('safe_control', 0.0, describe(
            'Control published while inputs are missing or stale (adaptation frozen).',
            constraints='finite, within [control_min, control_max]'))
        declare('leakage', law.leakage, describe(
            'Leakage of the gains: none; sigma (dk/dt = ... - leakage_gain*k); '
            'e_modification (dk/dt = ... - leakage_gain*|e|*k).',
            constraints=f'one of {list(LEAKAGES)}'))
        declare('leakage_gain', law.leakage_gain, describe(
            'sigma or mu of the leakage (e_modification WARNs while leakage_gain*|e|/rate_hz '
            '> 2: its explicit Euler step is then unstable).',
            constraints='finite, >= 0; < 2*rate_hz with sigma'))
        declare('dead_zone', law.dead_zone, describe(
            'No adaptation while |e| <= dead_zone; outside, adaptation on the excess '
            '|e| - dead_zone (continuous dead zone).', constraints='finite, >= 0'))
        declare('normalization', law.normalization, describe(
            'The gradient term is divided by 1 + normalization*(y^2 + r^2).',
            constraints='finite, >= 0'))
        for gain in ('gain_y', 'gain_r'):
            declare(f'{gain}_min', getattr(law, f'{gain}_min'), describe(
                f'Lower bound of {gain} (projection); -inf for none.',
                constraints=f'not NaN, < {gain}_max'))
            declare(f'{gain}_max', getattr(law, f'{gain}_max'), describe(
                f'Upper bound of {gain} (projection); inf for none.',
                constraints=f'not NaN, > {gain}_min'))
        declare('anti_windup', law.anti_windup, describe(
            'While the control is limited: conditional (do not adapt in the direction that '
            'deepens the saturation) or none.', constraints=f'one of {list(ANTI_WINDUPS)}'))
        declare('adapt', law.adapt, describe(
            'Adapt the gains; false: run with the gains fixed (from the start: the initial or '
            'resumed gains, for commissioning and for comparing fixed and adaptive control; '
            'at runtime: the held gains). ~/set_adaptation sets it.'))
        declare('control_min', limits.control_min, describe(
            'Lower limit of the published control; -inf for none.',
            constraints='not NaN, < control_max'))
        declare('control_max', limits.control_max, describe(
            'Upper limit of the published control; inf for none.',
            constraints='not NaN, > control_min'))
        declare('control_rate_limit', limits.control_rate_limit, describe(
            'Largest change of the control per second; inf for none.', constraints='> 0'))
        declare('excitation_window', excitation.excitation_window, describe(
            'Seconds over which ~/excitation averages phi*phi^T.', constraints='> 0'))
        declare('excitation_threshold', excitation.excitation_threshold, describe(
            'Excitation below this WARNs (and freezes adaptation with '
            'freeze_on_low_excitation).', constraints='finite, >= 0'))
        declare('freeze_on_low_excitation', excitation.freeze_on_low_excitation, describe(
            'Freeze adaptation while ~/excitation is below excitation_threshold.'))
        declare('magnitude_limit', DIVERGENCE_LIMIT, describe(
            'A gain or control beyond this magnitude (or not finite) reports ERROR: the loop '
            'is diverging.', constraints='0 < magnitude_limit <= 1e12'))
        tuner = DirectStrConfig()
        declare('str_order', tuner.str_order, describe(
            'direct_str: the order n of the plant (R and S of degree n - 1).', read_only=True,
            constraints='whole number, 1..10', int_range=(1, 10, 1)))
        declare('str_delay', tuner.str_delay, describe(
            'direct_str: the pole excess d0 of the sampled plant (1 with trigger input for a '
            'plant of relative degree 1 or 2 sampled with a zero-order hold).',
            read_only=True, constraints='whole number, 1..10', int_range=(1, 10, 1)))
        declare('model_denominator_q', list(tuner.model_denominator_q), describe(
            'direct_str: the desired closed loop A_m = q^n + a_m1 q^(n-1) + ... + a_mn as '
            '[a_m1, ..., a_mn]; fixed at start (the estimate belongs to one A_m).',
            read_only=True, constraints='str_order finite coefficients; every root inside '
            'the unit circle; A_m(1) != 0'))
        # not set by default: ROS 2 has no empty double array, and d0 = 1 needs no observer
        declare('observer_q', Parameter.Type.DOUBLE_ARRAY, describe(
            'direct_str: the observer A_o as [a_o1, ...], degree d0 - 1; not set for d0 = 1.',
            read_only=True, constraints='str_delay - 1 coefficients; roots inside the unit '
            'circle'))
        declare('forgetting', tuner.forgetting, describe(
            'direct_str: the forgetting factor lambda of the recursive least squares.',
            constraints='0 < forgetting <= 1', float_range=(0.0, 1.0)))
        declare('covariance_initial', tuner.covariance_initial, describe(
            'direct_str: P(0) = covariance_initial * I, at start and after ~/reset.',
            constraints='> 0, <= covariance_max'))
        declare('covariance_max', tuner.covariance_max, describe(
            'direct_str: the covariance is scaled down whenever its trace exceeds '
            'covariance_max * 2*str_order (no blow-up under forgetting without excitation).',
            constraints='>= covariance_initial'))
        declare('initial_parameters', list(tuner.initial_parameters), describe(
            'direct_str: the estimate [r0, ..., r(n-1), s0, ..., s(n-1)] at start and after '
            '~/reset.', constraints='2*str_order finite entries; sign_b*r0 >= '
            'leading_coefficient_min'))
        declare('leading_coefficient_min', tuner.leading_coefficient_min, describe(
            'direct_str: |r0| is kept at least this far from zero on the side of sign_b (an '
            'estimate r0 = 0 makes the law non-causal).', constraints='> 0'))
        declare('gain_store', '', describe(
            'File the gains are saved to and resumed from at start; empty: none. A store '
            'this controller did not write is not overwritten but by ~/save_gains.',
            read_only=True, constraints='its directory must exist and be writable; a regular '
            f'file of at most {MAX_STORE_BYTES} bytes, or none yet'))
        declare('gain_store_period', 1.0, describe(
            'Wall-clock seconds between saves of the gain store.', read_only=True,
            constraints='> 0'))
        declare('gain_store_key', '', describe(
            'Stored with the gains; stored gains are resumed only with the same key, law and '
            'sign_b, and the same gammas (mrac) or str_order, str_delay, model_denominator_q '
            'and observer_q (direct_str). Name what the controller cannot know (e.g. the '
            'reference model: "a_m=-1.5 b_m=1.5").', read_only=True))

    def build_config(self, values: dict[str, Any]) -> tuple[ControllerConfig, float]:
        """
        Build the controller's configuration from parameter values.

        :param values: every declared parameter's value
        :return: ``(configuration, magnitude_limit)``
        """
        choice = ControlLawConfig(values['law'], values['trigger'])
        tuner = None
        if choice.law == 'direct_str':
            tuner = DirectStrConfig(**{name: values[name] for name in (
                'str_order', 'str_delay', 'model_denominator_q', 'forgetting',
                'covariance_initial', 'covariance_max', 'initial_parameters',
                'leading_coefficient_min', 'sign_b')}, observer_q=values['observer_q'] or ())
        law = AdaptiveLawConfig(**{name: values[name] for name in (
            'gamma_y', 'gamma_r', 'sign_b', 'initial_gain_y', 'initial_gain_r', 'leakage',
            'leakage_gain', 'dead_zone', 'normalization', 'gain_y_min', 'gain_y_max',
            'gain_r_min', 'gain_r_max', 'anti_windup', 'adapt')})
        limits = ControlLimitsConfig(values['control_min'], values['control_max'],
                                     values['control_rate_limit'])
        excitation = ExcitationConfig(values['excitation_window'],
                                      values['excitation_threshold'],
                                      values['freeze_on_low_excitation'])
        require_stable_leakage(law, values['rate_hz'])
        magnitude = require_positive('magnitude_limit', values['magnitude_limit'])
        if magnitude > MAX_MAGNITUDE_LIMIT:
            raise ParameterError('magnitude_limit', magnitude,
                                 f'must be <= {MAX_MAGNITUDE_LIMIT:g} (a larger one all but '
                                 'switches off the detection of a diverging loop)')
        check_store_parameters(values['gain_store'], values['gain_store_period'])
        return (ControllerConfig(law, limits, excitation, values['safe_control']), magnitude,
                choice, tuner)

    def apply_config(self, config: tuple) -> None:
        """
        Use new settings; the current gains (or the self-tuner's estimate) are kept.

        :param config: the validated configuration (of :meth:`build_config`)
        """
        controller, self._magnitude_limit, self._choice, tuner = config
        period = 1.0 / self.get_parameter('rate_hz').value
        if self._controller is None:
            self._controller = AdaptiveController(controller, period)
        else:
            self._controller.reconfigure(controller, period)
        if tuner is not None:
            limits = controller.limits.limits()
            if self._tuner is None:
                self._tuner = SelfTuningController(tuner, limits, controller.safe_control)
            else:
                self._tuner.reconfigure(tuner, limits)
        store = self.get_parameter('gain_store').value  # read-only: one store for good
        if store and self._gain_store is None:
            self._gain_store = ControllerStore(
                self, Path(store), self.get_parameter('gain_store_period').value,
                self._store_settings, self._learned, self._resume)

    @property
    def gains(self) -> tuple[float, float]:
        """Return the current gains ``(k_y, k_r)``; NaN with the self-tuner (it has none)."""
        if self._tuner is not None:
            return math.nan, math.nan
        return self._controller.gains

    @property
    def tuner(self) -> Optional[SelfTuningController]:
        """Return the self-tuner of law direct_str (None with the lesson's law)."""
        return self._tuner

    @property
    def law_config(self) -> AdaptiveLawConfig:
        """Return the adaptive law's configuration in force."""
        return self._controller.config.law

    @property
    def adapting(self) -> bool:
        """Return the parameter ``adapt``: False while adaptation is frozen by the operator."""
        return self._controller.config.law.adapt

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
        controller, tuner = self._controller, self._tuner
        saturation = 0
        if r is None or y is None or y_m is None:
            state, control, error = 'waiting', controller.config.safe_control, math.nan
            self._hold(control)
        elif self.stale_inputs():
            state, control, error = 'stale', controller.config.safe_control, y - y_m
            self._hold(control)
        else:
            # A held plant sample (no new one since the last tick) must not drive updates.
            plant_output = self.input_topic('plant_output')
            sample_time = plant_output.last_good_time
            fresh = self.lockstep or sample_time != self._last_plant_sample
            self._last_plant_sample = sample_time
            # the self-tuner steps only on a good sample of this tick (a NaN keeps its place
            # in lockstep and the held value stands in: no step then)
            new_sample = plant_output.took_good if self.lockstep else fresh
            dt = clamp_integration_step(period, self.period)
            if tuner is None:
                control, error, saturation, adaptation = controller.update(y, r, y_m, dt, fresh)
            elif new_sample:  # the self-tuner steps once per plant sample, never on a held one
                tick = tuner.update(y, r, dt, self.adapting)
                control, saturation, adaptation = tick.control, tick.saturation, tick.adaptation
                error, self._last_prediction_error = y - y_m, tick.prediction_error
            else:
                control, error, adaptation = tuner.last_control, y - y_m, FROZEN
                self._last_prediction_error = math.nan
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
        excitation = controller.excitation if tuner is None else math.nan  # (not computed)
        return control, error, gain_y, gain_r, excitation, float(saturation)

    def _hold(self, control: float) -> None:
        """Record a control published without the law (safe control)."""
        self._controller.hold(control)
        if self._tuner is not None:
            self._tuner.hold(control)
            self._last_prediction_error = math.nan  # no estimation this tick

    def _publish_estimate(self) -> None:
        """Publish the self-tuner's estimate with t0, and its prediction error (direct_str)."""
        if self._parameters_output is None:
            return
        tuner, message = self._tuner, self._estimate_message
        if message is None:  # the layout is fixed at start (str_order is read-only)
            names = (*tuner.config.parameter_names, 't0')
            message = self._estimate_message = Float64MultiArray()
            message.layout.dim = [MultiArrayDimension(label=','.join(names), size=len(names),
                                                      stride=len(names))]
        message.data = [*map(float, tuner.parameters), tuner.config.t0]
        publish(self._parameters_output, message, self.context)
        self._prediction_message.data = self._last_prediction_error
        publish(self._prediction_output, self._prediction_message, self.context)

    def safe_outputs(self) -> tuple:
        """
        Return what a failed tick publishes: ``safe_control``, and the held gains.

        :return: the outputs
        """
        gain_y, gain_r = self.gains
        self._publish_estimate()
        return (self._controller.config.safe_control, math.nan, gain_y, gain_r,
                self._controller.excitation, 0.0)

    def _log_transition(self, state: str) -> None:
        if state == self._state:
            return
        if state == 'stale':
            self._stale_events += 1
            self.get_logger().error(
                f'inputs stale for more than {self.input_timeout:g} s ({self._stale_text()})'
                f': adaptation frozen, control = safe_control = '
                f'{self._controller.config.safe_control:g}')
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

    def _refuse_when_finalized(self, parameters: list) -> SetParametersResult:
        if self.lifecycle_state == 'finalized':
            return SetParametersResult(successful=False, reason=(
                'the controller is finalized (shut down): its parameters no longer change; '
                'restart the node'))
        return SetParametersResult(successful=True)

    def _reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._refused(response):
            return response
        self._controller.reset()
        self._resume_pending = False  # the operator's reset wins over the stored gains
        response.success = True
        if self._tuner is not None:
            self._tuner.reset()
            response.message = ('estimate reset to initial_parameters '
                                f'{list(self._tuner.config.initial_parameters)}, '
                                f'P = {self._tuner.config.covariance_initial:g} I')
        else:
            gain_y, gain_r = self._controller.gains
            response.message = f'gains reset to k_y = {gain_y:g}, k_r = {gain_r:g}'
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
        gain_y, gain_r = self._controller.gains
        held = f'k_y = {gain_y:g}, k_r = {gain_r:g}' if self._tuner is None else \
            f'the estimate {[round(float(v), 6) for v in self._tuner.parameters]}'
        response.success = True
        response.message = 'adaptation resumed' if self.adapting else \
            f'adaptation frozen at {held}'
        self.get_logger().info(response.message)
        return response

    def _save_gains(self, request: Trigger.Request,
                    response: Trigger.Response) -> Trigger.Response:
        if self._refused(response):
            return response
        if self._gain_store is None:
            response.success, response.message = False, 'no gain_store is set'
            return response
        return self._gain_store.save_on_request(response)

    # what the gain store keeps of either law: settings, what is learned, how it resumes

    def _store_settings(self) -> StoreSettings:
        key = self.get_parameter('gain_store_key').value
        tuner = self._tuner
        if tuner is not None:
            config = tuner.config
            return EstimateSettings(config.sign_b, config.str_order, config.str_delay,
                                    tuple(config.model_denominator_q),
                                    tuple(config.observer_q), key)
        law = self._controller.config.law
        return GainSettings(law.sign_b, law.gamma_y, law.gamma_r, key)

    def _learned(self) -> tuple:
        if self._tuner is not None:
            return self._tuner.parameters, self._tuner.covariance
        return self._controller.gains

    def _resume(self, values: tuple) -> str:
        if self._tuner is not None:
            self._tuner.restore(*values)
            parameters = ', '.join(f'{name} = {value:.9g}' for name, value in zip(
                self._tuner.config.parameter_names, values[0]))
            return (f'the estimate {parameters} and its covariance (trace '
                    f'{float(values[1].trace()):.9g})')
        self._controller.set_gains(*values)
        return f'k_y = {values[0]:.9g}, k_r = {values[1]:.9g}'

    def destroy_node(self) -> None:
        """Save the gains (with a gain store, while inactive or active), then destroy the node."""
        if self._gain_store is not None and self.lifecycle_state in SERVING_STATES:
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
        controller, tuner = self._controller, self._tuner
        gain_y, gain_r = self.gains
        control = controller.last_control if tuner is None else tuner.last_control
        lifecycle = self.lifecycle_state
        active = lifecycle == 'active'
        causes = {}
        if not active:
            causes['lifecycle'] = (WARN, NOT_ACTIVE.get(lifecycle, f'{lifecycle}: not ticking'))
        elif self._state == 'waiting':
            missing = [sampled.name for sampled in self.inputs if sampled.value is None]
            causes['waiting'] = (WARN, f"waiting for inputs: {', '.join(missing)}")
        elif self._state == 'stale':
            causes['stale'] = (ERROR, f'stale inputs ({self._stale_text()}): adaptation frozen')
        elif self._state == 'frozen':
            causes['frozen'] = (OK, 'holding the gains: adaptation frozen (adapt: false, set '
                                'by parameter or ~/set_adaptation)')
        limit = self._magnitude_limit
        watched = [('k_y', gain_y), ('k_r', gain_r)] if tuner is None else \
            list(zip(tuner.config.parameter_names, map(float, tuner.parameters)))
        beyond = [f'{name} = {value:.6g}' for name, value in (*watched, ('u', control))
                  if diverged(value, limit)]
        leakage = self._unstable_leakage() if active and tuner is None else None
        if leakage is not None:
            causes['leakage'] = (WARN, leakage)
        if beyond:
            causes['diverging'] = (ERROR, f"diverging: {', '.join(beyond)} beyond "
                                   f'magnitude_limit {limit:g}' +
                                   ('' if leakage is None else f' ({leakage})'))
        discarded = self.since_report('discarded_updates')
        if discarded:
            causes['discarded'] = (ERROR, f'{discarded} gain updates discarded since the last '
                                   'report (they would have made a gain non-finite)')
        ticks = self.since_report('law_ticks')
        fraction = self.since_report('saturated_ticks') / ticks if ticks else 0.0
        if fraction > SATURATION_WARN_FRACTION:
            causes['saturated'] = (WARN, f'control saturated in {100 * fraction:.0f}% of the '
                                   'ticks of the last report period')
        excitation = controller.excitation
        threshold = controller.config.excitation.excitation_threshold
        if tuner is None and active and self._state in ('adapting', 'frozen') and \
                excitation < threshold:
            causes['excitation'] = (WARN, f'low excitation {excitation:.3g} < '
                                    f'excitation_threshold {threshold:g}: the gains need not '
                                    'converge to the ideal ones')
        if tuner is not None:
            health = covariance_health(tuner)
            if health is not None:
                causes['covariance'] = (WARN, health)
        if self._gain_store is not None and self._gain_store.problem is not None:
            causes['store'] = (WARN, self._gain_store.problem)
        values = [
            ('lifecycle_state', lifecycle),
            ('state', self._state),
            ('trigger', 'each plant_output sample' if self.trigger_input else 'timer'),
            ('adaptation', 'on' if self.adapting else 'frozen (adapt: false)'),
            ('law', self._choice.law),
            *self._estimate_values(),
            ('tracking_error', f'{self._last_error:.6g}'),
            ('control', f'{control:.6g}'),
            ('excitation', f'{excitation:.6g}'),
            ('saturated_fraction', f'{fraction:.3f}'),
            ('stale_events', str(self._stale_events)),
            ('discarded_gain_updates', str(self._discarded_updates)),
            ('max_integration_step_s', f'{MAX_STEP_PERIODS * self.period:g}'),
        ]
        return causes, values

    def _estimate_values(self) -> list[tuple[str, str]]:
        """Return the law's parameters as key-values: the gains, or the estimate and P."""
        tuner = self._tuner
        if tuner is None:
            gain_y, gain_r = self._controller.gains
            return [('gain_y', f'{gain_y:.6g}'), ('gain_r', f'{gain_r:.6g}')]
        trace, smallest = tuner.covariance_summary()
        estimates = [(name, f'{value:.6g}') for name, value in zip(
            tuner.config.parameter_names, tuner.parameters)]
        return [*estimates, ('t0', f'{tuner.config.t0:.6g}'),
                ('prediction_error', f'{self._last_prediction_error:.6g}'),
                ('covariance_trace', f'{trace:.6g}'),
                ('covariance_min_eigenvalue', f'{smallest:.6g}')]

    def _unstable_leakage(self) -> Optional[str]:
        """Say why e-modification's Euler step is unstable at the last error; None if it is not."""
        law = self._controller.config.law
        error = self._last_error
        if law.leakage != 'e_modification' or not math.isfinite(error):
            return None
        step = law.leakage_gain * max(abs(error) - law.dead_zone, 0.0) * self.period
        if step <= EULER_LEAKAGE_LIMIT:
            return None
        return (f'e_modification unstable at |e| = {abs(error):.3g}: leakage_gain*|e|/rate_hz = '
                f'{step:.3g} > {EULER_LEAKAGE_LIMIT:g}, each tick multiplies the gains by '
                f'{1.0 - step:.3g} (explicit Euler); lower leakage_gain or raise rate_hz')


def covariance_health(tuner: SelfTuningController) -> Optional[str]:
    """
    Say what is wrong with the self-tuner's covariance ``P``; None if nothing is.

    ``P`` must stay positive definite (rounding in the update can make its smallest
    eigenvalue 0 or negative after a huge regressor; the estimate then no longer follows the
    least squares), and a trace held at its bound means forgetting without excitation.

    :param tuner: the self-tuner
    :return: the WARN's message, or None
    """
    trace, smallest = tuner.covariance_summary()
    config = tuner.config
    bound = config.covariance_max * 2 * config.str_order
    if not (math.isfinite(trace) and math.isfinite(smallest)):
        return f'covariance not finite (trace {trace:.6g}): ~/reset restores P'
    if smallest <= 0.0:
        return (f'covariance not positive definite: smallest eigenvalue {smallest:.6g} <= 0 '
                '(rounding after a huge regressor): the estimate no longer follows the least '
                'squares; ~/reset restores P = covariance_initial I')
    if trace >= bound * (1.0 - COVARIANCE_BOUND_TOLERANCE):
        return (f'covariance at its bound: trace(P) = {trace:.6g} = covariance_max*2*str_order '
                '(forgetting without excitation: P is scaled down each tick)')
    return None


def main(args: Optional[list[str]] = None) -> int:
    """
    Run the controller node.

    :param args: command-line arguments
    :return: the exit code
    """
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
