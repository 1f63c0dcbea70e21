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
from direct_str_ros.nodes.parameter_schema import config_from, load_schema
from direct_str_ros.nodes.sampled_node import SampledNode

#: The model's parameters (``nodes/schema/reference_model.yaml``), the defaults those of
#: ReferenceModelConfig.
SCHEMA = load_schema('reference_model', {'MAX_ORDER': MAX_ORDER, 'MAX_DELAY': MAX_DELAY})


class ReferenceModelNode(SampledNode):
    """
    The stable reference model the closed loop should follow, of any order.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    ok_message = 'running'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('reference_model', 'reference model', inputs=['reference'],
                         outputs=['model_output'], **kwargs)
        SCHEMA.declare(self)
        self._model: Optional[ReferenceModel] = None
        self.start()

    def build_config(self, values: dict[str, Any]) -> ReferenceModelConfig:
        """
        Build the model's configuration from parameter values.

        :param values: every declared parameter's value
        :return: the validated configuration
        :raises ParameterError: if a value breaks a rule, or changes what is fixed at start
        """
        config = config_from(ReferenceModelConfig, values)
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
        reference = self.input_topic('reference').value
        if reference is None:
            return {'waiting': (WARN, 'no reference received yet: command held at r = 0')}, []
        stale = self.stale_inputs()
        if stale:
            return {'stale': (WARN, f'reference stale ({stale[0][1]:.3f} s old): the model '
                              f'holds r = {reference:g}')}, []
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
