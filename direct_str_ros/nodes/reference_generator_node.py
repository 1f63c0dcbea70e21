"""The ``reference_generator`` node: publishes the command ``r`` on ``reference``."""

import sys
from typing import Any, Optional, Sequence

from direct_str_ros.core.reference_signal import (
    ReferenceSignal, ReferenceSignalConfig, WAVEFORMS)
from direct_str_ros.nodes.executors import run_node
from direct_str_ros.nodes.parameters import describe
from direct_str_ros.nodes.sampled_node import SampledNode


class ReferenceGeneratorNode(SampledNode):
    """
    Publishes a sine, square, step or constant command at the sample rate.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    ok_message = 'generating'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('reference_generator', 'reference generation', inputs=[],
                         outputs=['reference'], **kwargs)
        default = ReferenceSignalConfig()
        self.declare_parameter('waveform', default.waveform, describe(
            'Command waveform: sine = offset + amplitude*sin(w*t); square = offset + '
            'amplitude*sgn(sin(w*t)); step = offset, then offset + amplitude from step_time; '
            'constant = offset.', constraints=f'one of {list(WAVEFORMS)}'))
        self.declare_parameter('offset', default.offset, describe(
            'Offset of the command.', constraints='finite'))
        self.declare_parameter('amplitude', default.amplitude, describe(
            'Amplitude of the command (height of the step).', constraints='finite'))
        self.declare_parameter('angular_frequency', default.angular_frequency, describe(
            'Angular frequency w of sine and square, rad/s.',
            constraints='finite, >= 0; > 0 for square'))
        self.declare_parameter('step_time', default.step_time, describe(
            'Time of the step, s since start.', constraints='finite'))
        self._signal: Optional[ReferenceSignal] = None
        self.start()

    def build_config(self, values: dict[str, Any]) -> ReferenceSignalConfig:
        """
        Build the waveform's configuration from parameter values.

        :param values: every declared parameter's value
        :return: the validated configuration
        """
        return ReferenceSignalConfig(
            waveform=values['waveform'], offset=values['offset'],
            amplitude=values['amplitude'], angular_frequency=values['angular_frequency'],
            step_time=values['step_time'])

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
