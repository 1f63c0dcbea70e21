"""
The ``plant`` node: simulates a linear plant of any order and publishes only its output.

Subscribes ``control`` (u), publishes ``plant_output`` (y). The plant is the lesson's
``dy/dt = a*y + b*u`` (``schedule_a``, ``schedule_b``) or, with ``order`` n, a transfer
function per schedule interval (``schedule_numerators``, ``schedule_denominators``); its
coefficients stay inside this node: nothing it publishes carries them.

Like a drive with a command watchdog, the plant applies ``u = 0`` while its control is stale
(no sample for ``input_timeout``) and reports ERROR. The schedule's three arrays can be
arrays (``schedule_times`` with ``schedule_a``/``schedule_b``, or with the numerators and
denominators) can be
changed one at a time (``ros2 param set``, ``ros2 param load``): while their lengths differ
the change is staged, the old schedule stays in force and the node reports WARN; once they
agree the new schedule applies (at start they must agree).
"""

from dataclasses import fields
import sys
from typing import Any, Optional, Sequence, Union

from direct_str_ros.core.plant import (
    MAX_ACTUATOR_DAMPING, MAX_ACTUATOR_FREQUENCY, MAX_ORDER, Plant, PlantConfig,
    ScheduleLengthError)
from direct_str_ros.nodes.diagnostics import ERROR, WARN
from direct_str_ros.nodes.executors import run_node
from direct_str_ros.nodes.parameters import describe
from direct_str_ros.nodes.sampled_node import SampledNode


class PlantNode(SampledNode):
    """
    The simulated uncertain plant of any order with piecewise-constant coefficients.

    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    ok_message = 'simulating'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('plant', 'plant simulation', inputs=['control'],
                         outputs=['plant_output'], **kwargs)
        default = PlantConfig()
        self.declare_parameter('initial_output', default.initial_output, describe(
            'Plant output y at start.', read_only=True, constraints='finite'))
        self.declare_parameter('schedule_times', list(default.schedule_times), describe(
            "Times (s since start) from which each interval's plant holds.",
            constraints='first entry 0.0, strictly increasing; one entry per interval of '
            'schedule_a/b or of the numerators and denominators'))
        self.declare_parameter('order', default.order, describe(
            'Plant order n; above 1 the plant is given by schedule_numerators and '
            'schedule_denominators.', read_only=True,
            constraints=f'whole number, 1 <= it <= {MAX_ORDER}', int_range=(1, MAX_ORDER, 1)))
        self.declare_parameter('schedule_a', list(default.schedule_a), describe(
            'First-order shorthand b/(s - a): the coefficient a in each interval, 1/s '
            '(hidden from the controller).',
            constraints='finite, same length as schedule_times; keep the default when the '
            'numerators/denominators are given'))
        self.declare_parameter('schedule_b', list(default.schedule_b), describe(
            'First-order shorthand: the input gain b in each interval (hidden from the '
            'controller).',
            constraints='finite and nonzero, same length as schedule_times; keep the default '
            'when the numerators/denominators are given'))
        self.declare_parameter('schedule_numerators', list(default.schedule_numerators), describe(
            'Numerator coefficients c_1..c_n of each interval (highest power of s first), '
            'one interval after the other; in force when they or the denominators differ '
            "from the default (the lesson's plant as transfer functions).",
            constraints='finite, order x len(schedule_times) entries, not all zero in an '
            'interval'))
        denominators = list(default.schedule_denominators)
        self.declare_parameter('schedule_denominators', denominators, describe(
            'Denominator coefficients d_1..d_n of s^n + d_1 s^(n-1) + ... + d_n in each '
            'interval, one interval after the other.',
            constraints='finite, order x len(schedule_times) entries'))
        self.declare_parameter('actuator_natural_frequency', 0.0, describe(
            'Unmodelled second-order actuator between u and the plant (unit DC gain), '
            'natural frequency in rad/s; 0: none.',
            constraints=f'finite, 0 <= it <= {MAX_ACTUATOR_FREQUENCY:g}'))
        self.declare_parameter('actuator_damping_ratio', 1.0, describe(
            "The actuator's damping ratio.",
            constraints=f'finite, 0 < it <= {MAX_ACTUATOR_DAMPING:g}'))
        self.declare_parameter('output_disturbance_amplitude', 0.0, describe(
            'Amplitude of a sinusoidal disturbance added to the published output.',
            constraints='finite'))
        self.declare_parameter('output_disturbance_frequency', 0.0, describe(
            'Its angular frequency, rad/s.', constraints='finite, >= 0'))
        self.declare_parameter('output_noise_stddev', 0.0, describe(
            'Standard deviation of Gaussian noise added to the published output (a function '
            'of noise_seed and the tick: reproducible).', constraints='finite, >= 0'))
        self.declare_parameter('noise_seed', 0, describe(
            'Seed of the output noise.', constraints='>= 0'))
        self.declare_parameter('input_disturbance', 0.0, describe(
            'A constant added to the control u before the plant.', constraints='finite'))
        self.declare_parameter('measurement_delay', 0, describe(
            'Simulated channel: the output published at tick k is the measurement of tick '
            'k - measurement_delay (the initial output before that); a change at runtime '
            'keeps the history (a longer delay repeats past measurements, a shorter one '
            'skips some).',
            constraints='whole number, 0 <= it <= 100000'))
        self.declare_parameter('measurement_dropout', 0.0, describe(
            "Simulated channel: the probability that a tick's measurement is lost, published "
            'as NaN (seeded by noise_seed, reproducible).', constraints='0 <= it < 1'))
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
            return PlantConfig(**{field.name: values[field.name] for field in fields(PlantConfig)})
        except ScheduleLengthError as error:
            if self._plant is None:
                raise
            return error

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
        Report a missing or stale control and a staged schedule change.

        :return: faults and key-values
        """
        causes = {}
        if self.inputs[0].value is None:
            causes['waiting'] = (WARN, 'no control received yet: input held at u = 0')
        elif self._watchdog:
            age = self.input_ages()[0]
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
