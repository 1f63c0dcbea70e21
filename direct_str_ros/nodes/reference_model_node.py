"""
The ``reference_model`` node: the stable model ``y_m = G_m(s) r`` the closed loop should follow.

Subscribes ``reference`` (r), publishes ``model_output`` (y_m).

The model is ``dy_m/dt = a_m*y_m + b_m*r`` (``a_m``, ``b_m``: the first-order shorthand) or a
transfer function of any ``order`` (read-only): ``numerator = [c_1, ..., c_n]`` over
``s^n + d_1 s^(n-1) + ... + d_n``, ``denominator = [d_1, ..., d_n]``. The transfer-function
form is in force as soon as ``numerator`` or ``denominator`` differs from its default, and
``a_m`` and ``b_m`` must then keep theirs. A change that makes the model unstable (a pole
not in the open left half plane) is refused with the poles as the reason; an accepted change
keeps the model's state, so ``y_m`` goes on continuously.

``discrete_denominator`` (not set by default) gives the discrete model instead, the direct
self-tuner's desired response ``y_m(k) = A_m(1) r(k - d0) - a_m1 y_m(k - 1) - ... - a_mn
y_m(k - n)`` with ``d0 = discrete_delay``, one step per tick
(:mod:`~direct_str_ros.core.reference_model`).
"""

import sys
from typing import Any, Optional, Sequence

from direct_str_ros.core.reference_model import (
    MAX_DELAY, MAX_ORDER, ReferenceModel, ReferenceModelConfig)
from direct_str_ros.nodes.diagnostics import WARN
from direct_str_ros.nodes.executors import run_node
from direct_str_ros.nodes.parameters import describe
from direct_str_ros.nodes.sampled_node import SampledNode
from rclpy.parameter import Parameter


class ReferenceModelNode(SampledNode):
    """
    The stable reference model the closed loop should follow, of any order.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    ok_message = 'running'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('reference_model', 'reference model', inputs=['reference'],
                         outputs=['model_output'], **kwargs)
        default = ReferenceModelConfig()
        self.declare_parameter('a_m', default.a_m, describe(
            'Model pole a_m, 1/s (first-order shorthand: numerator = [b_m], denominator = '
            '[-a_m]).', constraints='a_m < 0 (stable); its default when numerator or '
            'denominator is given'))
        self.declare_parameter('b_m', default.b_m, describe(
            'Model input gain b_m (first-order shorthand).',
            constraints='finite, nonzero; its default when numerator or denominator is given'))
        self.declare_parameter('order', default.order, describe(
            'Order n of the model. Above 1 the model is given by numerator and denominator.',
            read_only=True, constraints=f'whole number, 1 <= order <= {MAX_ORDER}',
            int_range=(1, MAX_ORDER, 1)))
        self.declare_parameter('numerator', list(default.numerator), describe(
            'Numerator [c_1, ..., c_n] of the model c_1 s^(n-1) + ... + c_n over the '
            'denominator, highest power of s first (leading zeros for a relative degree above '
            'one). Default and denominator default: a_m and b_m are in force.',
            constraints='order finite coefficients, not all zero'))
        self.declare_parameter('denominator', list(default.denominator), describe(
            'Denominator [d_1, ..., d_n] of the model: the monic s^n + d_1 s^(n-1) + ... + '
            'd_n without its leading 1.',
            constraints='order finite coefficients; stable: every pole in the open left half '
            'plane'))
        # not set by default: ROS 2 has no empty double array, and the continuous model is
        # the default
        self.declare_parameter('discrete_denominator', Parameter.Type.DOUBLE_ARRAY, describe(
            "The discrete model instead of the continuous one: the direct self-tuner's "
            'desired response y_m = A_m(1) q^-d0 / A_m* r (static gain 1), A_m = q^n + '
            'a_m1 q^(n-1) + ... + a_mn given as [a_m1, ..., a_mn]: y_m(k) = A_m(1) r(k - d0) - '
            'a_m1 y_m(k-1) - ... - a_mn y_m(k-n), r(k) the command of tick k (the reference '
            "topic carries one tick of that delay). One step per tick: meant for the node's "
            "own sample period, the self-tuner's (model_denominator_q of the controller at "
            'its rate_hz). Not set: the continuous model is in force.',
            constraints=f'1..{MAX_ORDER} finite coefficients; stable: every root strictly '
            'inside the unit circle (checked at start and at every change); a_m, b_m, order, '
            'numerator, denominator at their defaults; its length fixed at start'))
        self.declare_parameter('discrete_delay', default.discrete_delay, describe(
            'd0 of the discrete model, ticks from a command to the first response to it: the '
            "controller's str_delay, with either trigger.", read_only=True,
            constraints=f'whole number, 1 <= discrete_delay <= {MAX_DELAY}; 1 unless '
            'discrete_denominator is set', int_range=(1, MAX_DELAY, 1)))
        self.declare_parameter('initial_output', default.initial_output, describe(
            'Model output y_m at start.', read_only=True, constraints='finite'))
        self._model: Optional[ReferenceModel] = None
        self.start()

    def build_config(self, values: dict[str, Any]) -> ReferenceModelConfig:
        """
        Build the model's configuration from parameter values.

        :param values: every declared parameter's value
        :return: the validated configuration
        :raises ParameterError: if a value breaks a rule, or changes what is fixed at start
        """
        config = ReferenceModelConfig(**{name: values[name] for name in (
            'a_m', 'b_m', 'initial_output', 'order', 'numerator', 'denominator',
            'discrete_delay')}, discrete_denominator=values['discrete_denominator'] or ())
        if self._model is not None:
            self._model.check_change(config)
        return config

    def apply_config(self, config: ReferenceModelConfig) -> None:
        """
        Use new coefficients; the model's state is kept.

        :param config: the validated configuration
        """
        if self._model is None:
            self._model = ReferenceModel(config)
        else:
            self._model.reconfigure(config)

    @property
    def model(self) -> ReferenceModel:
        """Return the model: its configuration in force and its state."""
        return self._model

    def update(self, time: float, period: float,
               inputs: Sequence[Optional[float]]) -> tuple[float]:
        """
        Advance the model over the last period with the held command.

        :param time: this tick's time (unused: the model is time-invariant)
        :param period: seconds since the previous tick
        :param inputs: ``[r]``, None before the first command (then r = 0)
        :return: ``(y_m,)``
        """
        (reference,) = inputs
        return (self._model.advance(0.0 if reference is None else reference, period),)

    def faults(self) -> tuple[dict[str, tuple[int, str]], list[tuple[str, str]]]:
        """
        Report a missing or stale command.

        :return: faults and key-values
        """
        if self.inputs[0].value is None:
            return {'waiting': (WARN, 'no reference received yet: command held at r = 0')}, []
        stale = self.stale_inputs()
        if stale:
            return {'stale': (WARN, f'reference stale ({stale[0][1]:.3f} s old): the model '
                              f'holds r = {self.inputs[0].value:g}')}, []
        return {}, []


def main(args: Optional[list[str]] = None) -> int:
    """
    Run the reference model node.

    :param args: command-line arguments
    :return: the exit code
    """
    return run_node(ReferenceModelNode, args)


if __name__ == '__main__':
    sys.exit(main())
