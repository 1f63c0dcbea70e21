"""
The ``plant`` node: simulates a linear plant of any order and publishes only its output.

Subscribes ``control`` (u), publishes ``plant_output`` (y). The plant is the lesson's
``dy/dt = a*y + b*u`` (``schedule_a``, ``schedule_b``) or, with ``order`` n, a transfer
function per schedule interval (``schedule_numerators``, ``schedule_denominators``); its
coefficients stay inside this node: nothing it publishes carries them.

Like a drive with a command watchdog, the plant applies ``u = 0`` while its control is stale
(no sample for ``input_timeout``) and reports ERROR. The schedule's arrays
(``schedule_times`` with ``schedule_a``/``schedule_b``, or with the numerators and
denominators) can be changed one at a time (``ros2 param set``, ``ros2 param load``): while
their lengths differ the change is staged, the old schedule stays in force and the node
reports WARN; once they agree the new schedule applies (at start they must agree).
"""

import math
import sys
from typing import Any, Optional, Sequence, Union

from direct_str_ros.core.plant import (
    MAX_ACTUATOR_DAMPING, MAX_ACTUATOR_FREQUENCY, MAX_MEASUREMENT_DELAY, MAX_NOISE_SEED,
    MAX_ORDER, Plant, PlantConfig, require_finite_step, ScheduleLengthError)
from direct_str_ros.core.validation import MAX_ANGULAR_FREQUENCY
from direct_str_ros.nodes.diagnostics import ERROR, WARN
from direct_str_ros.nodes.executors import run_node
from direct_str_ros.nodes.parameter_schema import config_from, load_schema
from direct_str_ros.nodes.sampled_node import SampledNode

#: The plant's parameters (``nodes/schema/plant.yaml``), the defaults those of PlantConfig.
SCHEMA = load_schema('plant', {
    'MAX_ORDER': MAX_ORDER, 'MAX_ACTUATOR_FREQUENCY': MAX_ACTUATOR_FREQUENCY,
    'MAX_ACTUATOR_DAMPING': MAX_ACTUATOR_DAMPING, 'MAX_MEASUREMENT_DELAY': MAX_MEASUREMENT_DELAY,
    'MAX_NOISE_SEED': MAX_NOISE_SEED, 'MAX_ANGULAR_FREQUENCY': MAX_ANGULAR_FREQUENCY})


class PlantNode(SampledNode):
    """
    The simulated uncertain plant of any order with piecewise-constant coefficients.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    ok_message = 'simulating'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('plant', 'plant simulation', inputs=['control'],
                         outputs=['plant_output'], **kwargs)
        SCHEMA.declare(self)
        self._plant: Optional[Plant] = None
        self._time = 0.0
        self._staged: Optional[str] = None
        self._watchdog = False
        self.start()

    def build_config(self, values: dict[str, Any]) -> Union[PlantConfig, ScheduleLengthError]:
        """
        Build the plant's configuration from parameter values.

        :param values: every declared parameter's value
        :return: the validated configuration; at runtime, the length mismatch of a staged
            schedule change instead
        :raises ParameterError: if a value breaks a rule (at start also for the lengths)
        """
        try:
            config = config_from(PlantConfig, values)
        except ScheduleLengthError as error:
            if self._plant is None:
                raise
            return error
        require_finite_step(config, values['rate_hz'])
        return config

    def apply_config(self, config: Union[PlantConfig, ScheduleLengthError]) -> None:
        """
        Use a new schedule (the plant's state is kept), or stage an incomplete one.

        :param config: the validated configuration, or the mismatch of a staged change
        """
        if isinstance(config, ScheduleLengthError):
            self._staged = str(config)
            return
        if self._staged is not None:
            self.get_logger().info('staged schedule complete: in force from now on')
        self._staged = None
        if self._plant is None:
            self._plant = Plant(config)
        else:
            self._plant.reconfigure(config)

    @property
    def schedule(self) -> PlantConfig:
        """Return the plant configuration in force (not a staged change)."""
        return self._plant.config

    def update(self, time: float, period: float,
               inputs: Sequence[Optional[float]]) -> tuple[float]:
        """
        Advance the plant from the previous tick to this one with the held control.

        :param time: this tick's time, seconds since start
        :param period: seconds since the previous tick (the plant keeps that tick's time)
        :param inputs: ``[u]``, None before the first control sample (then u = 0)
        :return: ``(y,)``, as measured (with the output disturbance and noise, if any)
        """
        (control,) = inputs
        self._watchdog = control is not None and bool(self.stale_inputs())
        u = 0.0 if control is None or self._watchdog else control
        self._plant.advance(u, self._time, time)
        self._time = time
        tick = self.ticks + 1
        return (self._plant.channel(self._plant.measured(time, tick), tick),)

    def faults(self) -> tuple[dict[str, tuple[int, str]], list[tuple[str, str]]]:
        """
        Report a diverged plant, a missing or stale control and a staged schedule change.

        :return: faults and key-values
        """
        causes = {}
        output = self._plant.output
        if not math.isfinite(output):  # (a lost measurement is NaN too: that is the channel)
            causes['diverged'] = (ERROR, f'the plant output is {output}: the loop diverged '
                                  'beyond what a float holds')
        if self.input_topic('control').value is None:
            causes['waiting'] = (WARN, 'no control received yet: input held at u = 0')
        elif self._watchdog:
            (age,) = self.input_ages()  # (the one input, control)
            causes['stale'] = (ERROR, f'control stale ({age:.3f} s old, input_timeout '
                               f'{self.input_timeout:g} s): applying u = 0')
        if self._staged is not None:
            causes['staged'] = (WARN, 'schedule change staged until the arrays agree: '
                                f'{self._staged}; the previous schedule stays in force')
        return causes, [('control_watchdog', str(self._watchdog).lower())]


def main(args: Optional[list[str]] = None) -> int:
    """
    Run the plant node.

    :param args: command-line arguments
    :return: the exit code
    """
    return run_node(PlantNode, args)


if __name__ == '__main__':
    sys.exit(main())
