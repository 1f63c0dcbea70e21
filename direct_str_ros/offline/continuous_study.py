"""
The lesson's continuous-time study: plant, model and gains integrated together with RK4.

This is the lesson's own numerical method (fourth-order Runge-Kutta on the state
``[y, y_m, k_y, k_r]`` with NumPy arrays, a fixed step), written for any
:class:`~direct_str_ros.offline.sampled_loop.Scenario`. It is an independent oracle for the
tests, so it deliberately writes the closed loop's differential equations out again instead
of calling the core's sampled-data functions: a mistake in those shows up as a difference
here. The sampled-data loop of the nodes converges to it as the sample rate grows; the
benchmark times it as the stand-in for the lesson's program.
"""

from direct_str_ros.core.reference_signal import ReferenceSignal
from direct_str_ros.offline.sampled_loop import Scenario
import numpy as np


def simulate_continuous(scenario: Scenario, step: float = 0.002) -> dict[str, np.ndarray]:
    """
    Integrate the continuous-time closed loop with RK4 from t = 0 to the scenario's duration.

    :param scenario: the plant schedule, model, command and adaptive law (its rate is unused)
    :param step: the RK4 step, seconds
    :return: arrays ``time``, ``plant_output``, ``model_output``, ``gain_y``, ``gain_r``
    """
    signal = ReferenceSignal(scenario.reference)
    law, model, plant = scenario.law, scenario.model, scenario.plant

    def derivative(t: float, state: np.ndarray) -> np.ndarray:
        y, y_m, gain_y, gain_r = state
        a, b = plant.coefficients_at(t)
        r = signal.value(t)
        e = y - y_m
        return np.array([a * y + b * (gain_y * y + gain_r * r),
                         model.a_m * y_m + model.b_m * r,
                         -law.sign_b * law.gamma_y * y * e,
                         -law.sign_b * law.gamma_r * r * e])

    time = np.arange(0.0, scenario.duration + step, step)
    state = np.zeros((time.size, 4))
    state[0] = (plant.initial_output, model.initial_output, law.initial_gain_y,
                law.initial_gain_r)
    for k in range(time.size - 1):
        t, s = time[k], state[k]
        k1 = derivative(t, s)
        k2 = derivative(t + 0.5 * step, s + 0.5 * step * k1)
        k3 = derivative(t + 0.5 * step, s + 0.5 * step * k2)
        k4 = derivative(t + step, s + step * k3)
        state[k + 1] = s + (step / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return {'time': time, 'plant_output': state[:, 0], 'model_output': state[:, 1],
            'gain_y': state[:, 2], 'gain_r': state[:, 3]}
