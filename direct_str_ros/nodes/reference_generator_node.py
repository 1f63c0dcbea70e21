"""The ``reference_generator`` node: publishes the command ``r`` on ``reference``."""

import sys
from typing import Any, Optional, Sequence

from direct_str_ros.core.reference_signal import (
    ReferenceSignal, ReferenceSignalConfig, WAVEFORMS)
from direct_str_ros.core.validation import MAX_ANGULAR_FREQUENCY
from direct_str_ros.nodes.executors import run_node
from direct_str_ros.nodes.parameter_schema import config_from, load_schema
from direct_str_ros.nodes.sampled_node import SampledNode

#: The generator's parameters (``nodes/schema/reference_generator.yaml``), the defaults
#: those of ReferenceSignalConfig.
SCHEMA = load_schema('reference_generator', {
    'WAVEFORMS': list(WAVEFORMS), 'MAX_ANGULAR_FREQUENCY': MAX_ANGULAR_FREQUENCY})


class ReferenceGeneratorNode(SampledNode):
    """
    Publishes a sine, square, step or constant command at the sample rate.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    ok_message = 'generating'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('reference_generator', 'reference generation', inputs=[],
                         outputs=['reference'], **kwargs)
        SCHEMA.declare(self)
        self._signal: Optional[ReferenceSignal] = None
        self.start()

    def build_config(self, values: dict[str, Any]) -> ReferenceSignalConfig:
        """
        Build the waveform's configuration from parameter values.

        :param values: every declared parameter's value
        :return: the validated configuration
        """
        return config_from(ReferenceSignalConfig, values)

    def apply_config(self, config: ReferenceSignalConfig) -> None:
        """
        Use a new waveform from the next tick on.

        :param config: the validated configuration
        """
        self._signal = ReferenceSignal(config)

    def update(self, time: float, period: float,
               inputs: Sequence[Optional[float]]) -> tuple[float]:
        """
        Return ``r`` at this tick's time.

        :param time: this tick's time, seconds since start
        :param period: unused: the command is memoryless
        :param inputs: empty
        :return: ``(r,)``
        """
        return (self._signal.value(time),)

    def faults(self) -> tuple[dict[str, tuple[int, str]], list[tuple[str, str]]]:
        """
        Report the waveform (the generator has no faults of its own).

        :return: no faults, and the waveform
        """
        return {}, [('waveform', self._signal.config.waveform)]


def main(args: Optional[list[str]] = None) -> int:
    """
    Run the reference generator node.

    :param args: command-line arguments
    :return: the exit code
    """
    return run_node(ReferenceGeneratorNode, args)


if __name__ == '__main__':
    sys.exit(main())
