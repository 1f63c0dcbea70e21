"""
The ``controller`` node: the direct adaptive controller ``u = k_y*y + k_r*r``.

Subscribes ``reference`` (r), ``plant_output`` (y) and ``model_output`` (y_m); publishes
``control`` (u) and, every tick, ``~/tracking_error``, ``~/gain_y`` and ``~/gain_r``; reports
on ``/diagnostics``. It integrates its gains each tick over the measured tick interval,
clamped to two nominal periods. It never sees the plant's ``a`` or ``b``.

Safe behaviour: while an input has never arrived (waiting, WARN) or has been silent for
``input_timeout`` seconds (stale, ERROR) the controller freezes its gains and publishes
``safe_control``; it resumes adapting by itself at the first tick with fresh inputs.
"""

import math
import sys
from typing import Any, Optional, Sequence

from direct_str_ros.core.adaptive_law import (
    AdaptiveLawConfig, clamp_integration_step, DirectAdaptiveLaw, MAX_STEP_PERIODS)
from direct_str_ros.core.sample_period import period_ns, seconds
from direct_str_ros.core.validation import ParameterError, require_finite
from direct_str_ros.nodes.diagnostics import ERROR, OK, WARN
from direct_str_ros.nodes.executors import run_node
from direct_str_ros.nodes.parameters import describe
from direct_str_ros.nodes.sampled_node import SampledNode
from std_srvs.srv import Trigger

#: Input topics, in the order :meth:`ControllerNode.update` receives them.
INPUTS = ('reference', 'plant_output', 'model_output')
#: Output topics, in the order :meth:`ControllerNode.update` returns them.
OUTPUTS = ('control', '~/tracking_error', '~/gain_y', '~/gain_r')


class ControllerNode(SampledNode):
    """
    The direct adaptive controller with its safety and diagnostics shell.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('controller', 'adaptive control', inputs=INPUTS, outputs=OUTPUTS,
                         **kwargs)
        default = AdaptiveLawConfig()
        self.declare_parameter('gamma_y', default.gamma_y, describe(
            'Adaptation gain of the feedback gain k_y.', constraints='gamma_y > 0'))
        self.declare_parameter('gamma_r', default.gamma_r, describe(
            'Adaptation gain of the feedforward gain k_r.', constraints='gamma_r > 0'))
        self.declare_parameter('sign_b', default.sign_b, describe(
            'Known sign of the plant input gain b (the control direction).',
            constraints='+1 or -1', int_range=(-1, 1, 2)))
        self.declare_parameter('initial_gain_y', default.initial_gain_y, describe(
            'k_y at start and after ~/reset.', constraints='finite'))
        self.declare_parameter('initial_gain_r', default.initial_gain_r, describe(
            'k_r at start and after ~/reset.', constraints='finite'))
        self.declare_parameter('input_timeout', 0.5, describe(
            'Seconds without a good sample on an input before inputs count as stale.',
            constraints='longer than two sample periods (2/rate_hz)'))
        self.declare_parameter('safe_control', 0.0, describe(
            'Control published while inputs are missing or stale (adaptation frozen).',
            constraints='finite'))
        self._law: Optional[DirectAdaptiveLaw] = None
        self._state = 'waiting'
        self._stale_events = 0
        self._discarded_updates = 0
        self._last_error = math.nan
        self._last_control = 0.0
        self.create_service(Trigger, '~/reset', self._reset)
        self.start()

    def build_config(self, values: dict[str, Any]) -> tuple[AdaptiveLawConfig, float, float]:
        """
        Build the adaptive law's configuration and the safety settings.

        :param values: every declared parameter's value
        :return: ``(law configuration, input_timeout, safe_control)``
        """
        law = AdaptiveLawConfig(
            gamma_y=values['gamma_y'], gamma_r=values['gamma_r'], sign_b=values['sign_b'],
            initial_gain_y=values['initial_gain_y'], initial_gain_r=values['initial_gain_r'])
        timeout = require_finite('input_timeout', values['input_timeout'])
        shortest = 2.0 * seconds(period_ns(values['rate_hz']))
        if timeout <= shortest:
            raise ParameterError(
                'input_timeout', values['input_timeout'],
                f'must be longer than two sample periods (> {shortest:g} s at '
                f"rate_hz = {values['rate_hz']:g})")
        return law, timeout, require_finite('safe_control', values['safe_control'])

    def apply_config(self, config: tuple[AdaptiveLawConfig, float, float]) -> None:
        """
        Use new settings; the current gains are kept.

        :param config: the result of :meth:`build_config`
        """
        law, self._input_timeout, self._safe_control = config
        if self._law is None:
            self._law = DirectAdaptiveLaw(law)
        else:
            self._law.reconfigure(law)

    @property
    def gains(self) -> tuple[float, float]:
        """Return the current gains ``(k_y, k_r)``."""
        return self._law.gains

    @property
    def state(self) -> str:
        """Return ``'waiting'``, ``'stale'`` or ``'adapting'``, as of the last tick."""
        return self._state

    @property
    def law_config(self) -> AdaptiveLawConfig:
        """Return the adaptive law's configuration in force."""
        return self._law.config

    def update(self, time: float, period: float,
               inputs: Sequence[Optional[float]]) -> tuple[float, float, float, float]:
        """
        Compute the control, then adapt the gains if every input is fresh.

        :param time: this tick's time (unused: staleness is judged by the inputs' ages)
        :param period: seconds since the previous tick: the gains integrate over it, clamped
        :param inputs: ``[r, y, y_m]``, None for an input that has not arrived yet
        :return: ``(u, e, k_y, k_r)`` for the output topics
        """
        r, y, y_m = inputs
        if r is None or y is None or y_m is None:
            state, control, error = 'waiting', self._safe_control, math.nan
        elif any(age > self._input_timeout for age in self.input_ages()):
            state, control, error = 'stale', self._safe_control, y - y_m
        else:
            step = self._law.step(y, r, y_m, clamp_integration_step(period, self.period))
            state, control, error = 'adapting', step.control, step.tracking_error
            if not step.adapted:
                self._discarded_updates += 1
        self._log_transition(state)
        self._state = state
        self._last_error = error
        self._last_control = control
        gain_y, gain_r = self._law.gains
        return control, error, gain_y, gain_r

    def _log_transition(self, state: str) -> None:
        if state == self._state:
            return
        if state == 'stale':
            self._stale_events += 1
            self.get_logger().error(
                f'inputs stale for more than {self._input_timeout:g} s ({self._stale_inputs()})'
                f': adaptation frozen, control = safe_control = {self._safe_control:g}')
        elif state == 'adapting':
            self.get_logger().info('inputs fresh: adapting')

    def _stale_inputs(self) -> str:
        return ', '.join(
            f'{sampled.name} {age:.3f} s old' for sampled, age in zip(
                self.inputs, self.input_ages()) if age > self._input_timeout)

    def _reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._law.reset()
        gain_y, gain_r = self._law.gains
        response.success = True
        response.message = f'gains reset to k_y = {gain_y:g}, k_r = {gain_r:g}'
        self.get_logger().info(response.message)
        return response

    def status(self) -> tuple[int, str, list[tuple[str, str]]]:
        """
        Report the adaptation state, the gains and the safety counters.

        :return: level, message and key-values
        """
        gain_y, gain_r = self._law.gains
        values = [
            ('state', self._state),
            ('gain_y', f'{gain_y:.6g}'),
            ('gain_r', f'{gain_r:.6g}'),
            ('tracking_error', f'{self._last_error:.6g}'),
            ('control', f'{self._last_control:.6g}'),
            ('stale_events', str(self._stale_events)),
            ('discarded_gain_updates', str(self._discarded_updates)),
            ('max_integration_step_s', f'{MAX_STEP_PERIODS * self.period:g}'),
        ]
        if self._state == 'stale':
            return ERROR, f'stale inputs ({self._stale_inputs()}): adaptation frozen', values
        if self._state == 'waiting':
            missing = [sampled.name for sampled in self.inputs if sampled.value is None]
            return WARN, f"waiting for inputs: {', '.join(missing)}", values
        return OK, 'adapting', values


def main(args: Optional[list[str]] = None) -> int:
    """
    Run the controller node.

    :param args: command-line arguments
    :return: the exit code
    """
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
