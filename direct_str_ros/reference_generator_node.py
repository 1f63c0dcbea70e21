"""The ``reference_generator`` node: publishes the command ``r`` on ``reference``."""

import sys
from typing import Any, Optional

from direct_str_ros.reference_signal import ReferenceSignal, ReferenceSignalConfig, WAVEFORMS
from direct_str_ros.sampled_node import describe, OK, run_node, SampledNode


class ReferenceGeneratorNode(SampledNode):
    """
    Publishes a sine, square, step or constant command at the sample rate.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('reference_generator', inputs=[], **kwargs)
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
        self._reference_pub = self.output('reference')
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

    def on_tick(self, now_ns: int, previous_ns: int, inputs: list[Optional[float]]) -> float:
        """
        Publish ``r`` at this tick's time.

        :param now_ns: this tick's time
        :param previous_ns: the previous tick's time (unused: the command is memoryless)
        :param inputs: empty
        :return: r
        """
        r = self._signal.value(self.elapsed(now_ns))
        self._reference_pub.publish(r)
        return r

    def status(self) -> tuple[int, str, list[tuple[str, str]]]:
        """
        Report the waveform.

        :return: level, message and key-values
        """
        return OK, 'generating', [('waveform', self._signal.config.waveform)]


def main(args: Optional[list[str]] = None) -> int:
    """
    Run the reference generator node.

    :param args: command-line arguments
    :return: the exit code
    """
    return run_node(ReferenceGeneratorNode, args)


if __name__ == '__main__':
    sys.exit(main())
