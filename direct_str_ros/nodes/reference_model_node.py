"""
The ``reference_model`` node: ``dy_m/dt = a_m*y_m + b_m*r``.

Subscribes ``reference`` (r), publishes ``model_output`` (y_m).
"""

import sys
from typing import Any, Optional, Sequence

from direct_str_ros.core.reference_model import ReferenceModel, ReferenceModelConfig
from direct_str_ros.nodes.diagnostics import WARN
from direct_str_ros.nodes.executors import run_node
from direct_str_ros.nodes.parameters import describe
from direct_str_ros.nodes.sampled_node import SampledNode


class ReferenceModelNode(SampledNode):
    """
    The stable reference model the closed loop should follow.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    ok_message = 'running'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('reference_model', 'reference model', inputs=['reference'],
                         outputs=['model_output'], **kwargs)
        default = ReferenceModelConfig()
        self.declare_parameter('a_m', default.a_m, describe(
            'Model pole a_m, 1/s.', constraints='a_m < 0 (stable)'))
        self.declare_parameter('b_m', default.b_m, describe(
            'Model input gain b_m.', constraints='finite'))
        self.declare_parameter('initial_output', default.initial_output, describe(
            'Model output y_m at start.', read_only=True, constraints='finite'))
        self._model: Optional[ReferenceModel] = None
        self.start()

    def build_config(self, values: dict[str, Any]) -> ReferenceModelConfig:
        """
        Build the model's configuration from parameter values.

        :param values: every declared parameter's value
        :return: the validated configuration
        """
        return ReferenceModelConfig(
            a_m=values['a_m'], b_m=values['b_m'], initial_output=values['initial_output'])

    def apply_config(self, config: ReferenceModelConfig) -> None:
        """
        Use new coefficients; the model's state is kept.

        :param config: the validated configuration
        """
        if self._model is None:
            self._model = ReferenceModel(config)
        else:
            self._model.reconfigure(config)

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
