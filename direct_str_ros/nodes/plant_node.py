"""
The ``plant`` node: simulates ``dy/dt = a*y + b*u`` and publishes only its output.

Subscribes ``control`` (u), publishes ``plant_output`` (y). ``a`` and ``b`` stay inside this
node: nothing it publishes carries them.
"""

import sys
from typing import Any, Optional, Sequence

from direct_str_ros.core.plant import FirstOrderPlant, PlantConfig
from direct_str_ros.nodes.diagnostics import OK, WARN
from direct_str_ros.nodes.executors import run_node
from direct_str_ros.nodes.parameters import describe
from direct_str_ros.nodes.sampled_node import SampledNode


class PlantNode(SampledNode):
    """
    The simulated uncertain plant with piecewise-constant coefficients.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('plant', 'plant simulation', inputs=['control'],
                         outputs=['plant_output'], **kwargs)
        default = PlantConfig()
        self.declare_parameter('initial_output', default.initial_output, describe(
            'Plant output y at start.', read_only=True, constraints='finite'))
        self.declare_parameter('schedule_times', list(default.schedule_times), describe(
            'Times (s since start) from which each (a, b) pair holds.',
            constraints='first entry 0.0, strictly increasing, same length as schedule_a/b'))
        self.declare_parameter('schedule_a', list(default.schedule_a), describe(
            'Plant coefficient a in each interval, 1/s (hidden from the controller).',
            constraints='finite, same length as schedule_times'))
        self.declare_parameter('schedule_b', list(default.schedule_b), describe(
            'Plant input gain b in each interval (hidden from the controller).',
            constraints='finite and nonzero, same length as schedule_times'))
        self._plant: Optional[FirstOrderPlant] = None
        self._time = 0.0
        self.start()

    def build_config(self, values: dict[str, Any]) -> PlantConfig:
        """
        Build the plant's configuration from parameter values.

        :param values: every declared parameter's value
        :return: the validated configuration
        """
        return PlantConfig(
            initial_output=values['initial_output'], schedule_times=values['schedule_times'],
            schedule_a=values['schedule_a'], schedule_b=values['schedule_b'])

    def apply_config(self, config: PlantConfig) -> None:
        """
        Use a new schedule; the plant's state is kept.

        :param config: the validated configuration
        """
        if self._plant is None:
            self._plant = FirstOrderPlant(config)
        else:
            self._plant.reconfigure(config)

    def update(self, time: float, period: float,
               inputs: Sequence[Optional[float]]) -> tuple[float]:
        """
        Advance the plant from the previous tick to this one with the held control.

        :param time: this tick's time, seconds since start
        :param period: seconds since the previous tick (the plant keeps that tick's time)
        :param inputs: ``[u]``, None before the first control sample (then u = 0)
        :return: ``(y,)``
        """
        (control,) = inputs
        y = self._plant.advance(0.0 if control is None else control, self._time, time)
        self._time = time
        return (y,)

    def status(self) -> tuple[int, str, list[tuple[str, str]]]:
        """
        Report whether control has arrived.

        :return: level, message and key-values
        """
        if self.inputs[0].value is None:
            return WARN, 'no control received yet: input held at u = 0', []
        return OK, 'simulating', []


def main(args: Optional[list[str]] = None) -> int:
    """
    Run the plant node.

    :param args: command-line arguments
    :return: the exit code
    """
    return run_node(PlantNode, args)


if __name__ == '__main__':
    sys.exit(main())
